//! `modelDescription.xml` for FMI 2.0 and FMI 3.0 Co-Simulation, generated from the one
//! variable table ([`crate::variables`]), and the instantiation token (FMI 3) / GUID
//! (FMI 2) derived from that table, so an FMU whose binary and description come from
//! different builds of the table refuses to instantiate.

use std::fmt::Write;
use std::sync::OnceLock;

use crate::variables::{Causality, G, Type, UNITS, Var, base_vr, variables};

/// `modelName` and `modelIdentifier`: the shared library inside the FMU is
/// `binaries/<platform>/rcdpr_plant.so`.
pub const MODEL_IDENTIFIER: &str = "rcdpr_plant";

/// Which FMI standard.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0 Co-Simulation.
    V2,
    /// FMI 3.0 Co-Simulation.
    V3,
}

impl FmiVersion {
    /// The platform directory of the binary inside the `.fmu` (Linux x86-64).
    pub fn platform_dir(self) -> &'static str {
        match self {
            FmiVersion::V2 => "linux64",
            FmiVersion::V3 => "x86_64-linux",
        }
    }
}

/// The GUID / instantiation token: a 128-bit FNV-1a digest of the crate version and every
/// field of every variable, in GUID form `{8-4-4-4-12}`.
pub fn token() -> &'static str {
    static TOKEN: OnceLock<String> = OnceLock::new();
    TOKEN.get_or_init(|| {
        let mut canon = format!("rcdpr-fmu {}\n", env!("CARGO_PKG_VERSION"));
        for v in variables() {
            let _ = writeln!(
                canon,
                "{}|{}|{:?}|{:?}|{}|{:?}|{}",
                v.vr, v.name, v.causality, v.ty, v.unit, v.start, v.description
            );
        }
        let fnv = |basis: u64| canon.bytes().fold(basis, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3));
        let (a, b) = (fnv(0xcbf2_9ce4_8422_2325), fnv(0x6c62_272e_07bb_0142));
        let x = format!("{a:016x}{b:016x}");
        format!("{{{}-{}-{}-{}-{}}}", &x[0..8], &x[8..12], &x[12..16], &x[16..20], &x[20..32])
    })
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn unit_definitions(out: &mut String) {
    out.push_str("  <UnitDefinitions>\n");
    for (name, [kg, m, s, rad]) in UNITS {
        let mut base = String::new();
        for (k, e) in [("kg", kg), ("m", m), ("s", s), ("rad", rad)] {
            if *e != 0 {
                let _ = write!(base, " {k}=\"{e}\"");
            }
        }
        let _ = writeln!(out, "    <Unit name=\"{}\"><BaseUnit{base}/></Unit>", esc(name));
    }
    out.push_str("  </UnitDefinitions>\n");
}

const LOG_CATEGORIES: &str = "  <LogCategories>\n    <Category name=\"logStatusError\" description=\"Refused calls and failed steps\"/>\n    <Category name=\"logStatusWarning\" description=\"Warnings\"/>\n  </LogCategories>\n";

/// The model's `description`.
const DESCRIPTION: &str = "The planar reconfigurable cable-driven parallel robot of Raman et al. (2023): the rcdpr-plant simulation (RK4 at dt, actuator dynamics, failures, seeded noise)";

fn header(out: &mut String, version: FmiVersion) {
    let (fmi, id) = match version {
        FmiVersion::V2 => ("2.0", "guid"),
        FmiVersion::V3 => ("3.0", "instantiationToken"),
    };
    let _ = writeln!(out, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        out,
        "<fmiModelDescription fmiVersion=\"{fmi}\" modelName=\"{MODEL_IDENTIFIER}\" {id}=\"{}\" description=\"{DESCRIPTION}\" generationTool=\"rcdpr-fmu {}\" variableNamingConvention=\"flat\"{}>",
        token(),
        env!("CARGO_PKG_VERSION"),
        if version == FmiVersion::V2 { " numberOfEventIndicators=\"0\"" } else { "" },
    );
}

fn dt_default() -> f64 {
    variables()[base_vr(G::Dt) as usize].start.expect("dt has a start value")
}

fn attrs(v: &Var) -> String {
    let mut a = format!("name=\"{}\" valueReference=\"{}\"", esc(&v.name), v.vr);
    let _ = write!(a, " description=\"{}\" causality=\"{}\"", esc(&v.description), v.causality.as_str());
    let _ = write!(a, " variability=\"{}\"", v.causality.variability());
    a
}

fn outputs() -> impl Iterator<Item = &'static Var> {
    variables().iter().filter(|v| v.causality == Causality::Output)
}

/// The FMI 2.0 Co-Simulation model description.
pub fn model_description_v2() -> String {
    let mut out = String::new();
    header(&mut out, FmiVersion::V2);
    let _ = writeln!(
        out,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" canGetAndSetFMUstate=\"true\" canNotUseMemoryManagementFunctions=\"true\"/>"
    );
    unit_definitions(&mut out);
    out.push_str(LOG_CATEGORIES);
    let _ = writeln!(out, "  <DefaultExperiment startTime=\"0\" stopTime=\"10\" stepSize=\"{:?}\"/>", dt_default());
    out.push_str("  <ModelVariables>\n");
    for v in variables() {
        let initial = if v.causality == Causality::Parameter { " initial=\"exact\"" } else { "" };
        let _ = writeln!(out, "    <!-- index {} -->", v.vr + 1);
        let _ = writeln!(out, "    <ScalarVariable {}{initial}>", attrs(v));
        let start = v.start.map(|s| format!(" start=\"{}\"", fmt_start(v, s))).unwrap_or_default();
        let unit = if v.unit.is_empty() { String::new() } else { format!(" unit=\"{}\"", esc(v.unit)) };
        match v.ty {
            Type::Float64 => {
                let _ = writeln!(out, "      <Real{start}{unit}/>");
            }
            Type::Seed => {
                let _ = writeln!(out, "      <Integer{start} min=\"0\"/>");
            }
        }
        out.push_str("    </ScalarVariable>\n");
    }
    out.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    // FMI 2 refers to variables by their 1-based index in ModelVariables (vr + 1 here).
    for v in outputs() {
        let _ = writeln!(out, "      <Unknown index=\"{}\" dependencies=\"\"/>", v.vr + 1);
    }
    out.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for v in outputs() {
        let _ = writeln!(out, "      <Unknown index=\"{}\"/>", v.vr + 1);
    }
    out.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    out
}

fn fmt_start(v: &Var, s: f64) -> String {
    match v.ty {
        Type::Float64 => format!("{s:?}"),
        Type::Seed => format!("{}", s as u64),
    }
}

/// The FMI 3.0 Co-Simulation model description.
pub fn model_description_v3() -> String {
    let mut out = String::new();
    header(&mut out, FmiVersion::V3);
    let _ = writeln!(
        out,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" canGetAndSetFMUState=\"true\" fixedInternalStepSize=\"{:?}\" hasEventMode=\"false\"/>",
        dt_default()
    );
    unit_definitions(&mut out);
    out.push_str(LOG_CATEGORIES);
    let _ = writeln!(out, "  <DefaultExperiment startTime=\"0\" stopTime=\"10\" stepSize=\"{:?}\"/>", dt_default());
    out.push_str("  <ModelVariables>\n");
    for v in variables() {
        let start = v.start.map(|s| format!(" start=\"{}\"", fmt_start(v, s))).unwrap_or_default();
        let unit = if v.unit.is_empty() { String::new() } else { format!(" unit=\"{}\"", esc(v.unit)) };
        let tag = match v.ty {
            Type::Float64 => "Float64",
            Type::Seed => "UInt64",
        };
        let _ = writeln!(out, "    <{tag} {}{start}{unit}/>", attrs(v));
    }
    out.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    for v in outputs() {
        let _ = writeln!(out, "    <Output valueReference=\"{}\" dependencies=\"\"/>", v.vr);
    }
    for v in outputs() {
        let _ = writeln!(out, "    <InitialUnknown valueReference=\"{}\"/>", v.vr);
    }
    out.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    out
}

/// The model description of `version`.
pub fn model_description(version: FmiVersion) -> String {
    match version {
        FmiVersion::V2 => model_description_v2(),
        FmiVersion::V3 => model_description_v3(),
    }
}

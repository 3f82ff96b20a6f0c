//! Builds the test FMUs at test time: `tests/fmus/springs.c` compiled by the system C
//! compiler (`$CC`, else `cc`) into a shared library, zipped with a `modelDescription.xml`
//! written here into a `.fmu`, FMI 2.0 or FMI 3.0.

#![allow(dead_code)] // each test binary uses part of it

pub mod names;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The FMI major version of a test FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum V {
    /// FMI 2.0.
    Two,
    /// FMI 3.0.
    Three,
}

impl V {
    pub fn id(self) -> &'static str {
        match self {
            V::Two => "springs2",
            V::Three => "springs3",
        }
    }
    pub fn token(self) -> &'static str {
        match self {
            V::Two => "{springs-2}",
            V::Three => "{springs-3}",
        }
    }
    pub fn platform(self) -> &'static str {
        match self {
            V::Two => "linux64",
            V::Three => "x86_64-linux",
        }
    }
}

/// `(name, value reference, causality, variability, start)` of every variable.
pub fn variables() -> Vec<(String, u32, &'static str, &'static str, Option<f64>)> {
    let mut v = Vec::new();
    let params = [
        ("m", 2.0),
        ("k", 25.0),
        ("c", 3.0),
        ("x0", 0.0),
        ("y0", 0.0),
        ("phi0", 0.0),
        ("k_phi", 4.0),
        ("c_phi", 0.5),
        ("J", 0.1),
        ("fail_at_step", 0.0),
        ("fail_status", 3.0),
        ("warn_at_step", 0.0),
        ("hang_at_step", 0.0),
        ("crash_at_step", 0.0),
    ];
    for (i, (n, s)) in params.iter().enumerate() {
        v.push((n.to_string(), i as u32, "parameter", "fixed", Some(*s)));
    }
    // The names of the host's default map (those of our exported plant FMU).
    let cable = ["A", "B", "C", "D"];
    for (i, c) in cable.iter().enumerate() {
        v.push((format!("q_ls_{c}"), 20 + i as u32, "input", "continuous", Some(0.0)));
        v.push((format!("q_lc_{c}"), 24 + i as u32, "input", "continuous", Some(0.0)));
        v.push((format!("health_in_{c}"), 28 + i as u32, "input", "continuous", Some(1.0)));
    }
    for (i, n) in ["pose_x", "pose_y", "pose_phi", "vel_x", "vel_y", "vel_phi"].iter().enumerate() {
        v.push((n.to_string(), 40 + i as u32, "output", "continuous", None));
    }
    for (i, c) in cable.iter().enumerate() {
        v.push((format!("tension_{c}"), 50 + i as u32, "output", "continuous", None));
        v.push((format!("stiffness_{c}"), 54 + i as u32, "output", "continuous", None));
    }
    v
}

/// The typed parameters `(name, value reference, FMI 2 type, FMI 3 type, start)`: the
/// substep count (`Integer` / `UInt64`) and the rotation lock (`Boolean`).
pub fn typed_parameters() -> [(&'static str, u32, &'static str, &'static str, &'static str); 2] {
    [("substeps", 60, "Integer", "UInt64", "10"), ("lock_rotation", 61, "Boolean", "Boolean", "false")]
}

/// The model description of the test FMU.
pub fn model_description(v: V) -> String {
    let mut s = String::new();
    let vars = variables();
    match v {
        V::Two => {
            s.push_str(&format!(
                "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"springs\" \
                 guid=\"{}\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">\n  \
                 <CoSimulation modelIdentifier=\"{}\" canHandleVariableCommunicationStepSize=\"true\"/>\n  \
                 <DefaultExperiment startTime=\"0\" stopTime=\"2\" stepSize=\"0.001\"/>\n  <ModelVariables>\n",
                v.token(),
                v.id()
            ));
            let mut outputs = Vec::new();
            for (i, (name, vr, causality, variability, start)) in vars.iter().enumerate() {
                let initial = if *causality == "parameter" { " initial=\"exact\"" } else { "" };
                let start = start.map(|x| format!(" start=\"{x}\"")).unwrap_or_default();
                s.push_str(&format!(
                    "    <ScalarVariable name=\"{name}\" valueReference=\"{vr}\" causality=\"{causality}\" \
                     variability=\"{variability}\"{initial}><Real{start}/></ScalarVariable>\n"
                ));
                if *causality == "output" {
                    outputs.push(i + 1);
                }
            }
            for (name, vr, t, _, start) in typed_parameters() {
                s.push_str(&format!(
                    "    <ScalarVariable name=\"{name}\" valueReference=\"{vr}\" causality=\"parameter\" \
                     variability=\"fixed\" initial=\"exact\"><{t} start=\"{start}\"/></ScalarVariable>\n"
                ));
            }
            s.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
            for i in outputs {
                s.push_str(&format!("      <Unknown index=\"{i}\"/>\n"));
            }
            s.push_str("    </Outputs>\n  </ModelStructure>\n</fmiModelDescription>\n");
        }
        V::Three => {
            s.push_str(&format!(
                "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"3.0\" modelName=\"springs\" \
                 instantiationToken=\"{}\" variableNamingConvention=\"structured\">\n  \
                 <CoSimulation modelIdentifier=\"{}\" canHandleVariableCommunicationStepSize=\"true\"/>\n  \
                 <DefaultExperiment startTime=\"0\" stopTime=\"2\" stepSize=\"0.001\"/>\n  <ModelVariables>\n    \
                 <Float64 name=\"time\" valueReference=\"100\" causality=\"independent\" variability=\"continuous\"/>\n",
                v.token(),
                v.id()
            ));
            let mut outputs = Vec::new();
            for (name, vr, causality, variability, start) in &vars {
                let start = start.map(|x| format!(" start=\"{x}\"")).unwrap_or_default();
                s.push_str(&format!(
                    "    <Float64 name=\"{name}\" valueReference=\"{vr}\" causality=\"{causality}\" \
                     variability=\"{variability}\"{start}/>\n"
                ));
                if *causality == "output" {
                    outputs.push(*vr);
                }
            }
            for (name, vr, _, t, start) in typed_parameters() {
                s.push_str(&format!(
                    "    <{t} name=\"{name}\" valueReference=\"{vr}\" causality=\"parameter\" \
                     variability=\"fixed\" start=\"{start}\"/>\n"
                ));
            }
            s.push_str("  </ModelVariables>\n  <ModelStructure>\n");
            for vr in outputs {
                s.push_str(&format!("    <Output valueReference=\"{vr}\"/>\n"));
            }
            s.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
        }
    }
    s
}

/// Compiles the test FMU's binary into `out`.
pub fn compile(v: V, out: &Path) {
    compile_with(v, out, &[]);
}

/// [`compile`] with extra compiler arguments (e.g. `-DfmiXxx=renamed` to leave a function out).
pub fn compile_with(v: V, out: &Path, extra: &[&str]) {
    // This file is also included by the root package's tests (`#[path]`), whose manifest
    // directory is the workspace root.
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = [here.join("tests/fmus/springs.c"), here.join("fmi-host/tests/fmus/springs.c")]
        .into_iter()
        .find(|p| p.is_file())
        .expect("fmi-host/tests/fmus/springs.c");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let major = match v {
        V::Two => "-DFMI_MAJOR=2",
        V::Three => "-DFMI_MAJOR=3",
    };
    let status = Command::new(&cc)
        // No -Werror: another compiler's new warnings must not fail the host's tests.
        .args(["-shared", "-fPIC", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra"])
        .arg("-fvisibility=hidden")
        .arg(major)
        .args(extra)
        .arg("-o")
        .arg(out)
        .arg(&src)
        .arg("-lm")
        .status()
        .unwrap_or_else(|e| panic!("cannot run the C compiler {cc}: {e}"));
    assert!(status.success(), "{cc} failed on {}", src.display());
}

/// Writes a zip archive at `out` with `entries` (path inside, contents), deflated.
pub fn zip(out: &Path, entries: &[(String, Vec<u8>)]) {
    let file = std::fs::File::create(out).unwrap();
    let mut z = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, data) in entries {
        z.start_file(name.as_str(), options).unwrap();
        z.write_all(data).unwrap();
    }
    z.finish().unwrap();
}

/// Builds the test FMU in `dir`: `dir/<id>.fmu`. `edit` may change the model description.
pub fn build_with(v: V, dir: &Path, edit: impl FnOnce(String) -> String) -> PathBuf {
    build_full(v, dir, edit, &[])
}

/// [`build_with`], the binary compiled with extra compiler arguments.
pub fn build_full(v: V, dir: &Path, edit: impl FnOnce(String) -> String, cflags: &[&str]) -> PathBuf {
    let so = dir.join(format!("{}.so", v.id()));
    compile_with(v, &so, cflags);
    let fmu = dir.join(format!("{}.fmu", v.id()));
    zip(
        &fmu,
        &[
            ("modelDescription.xml".to_owned(), edit(model_description(v)).into_bytes()),
            (format!("binaries/{}/{}.so", v.platform(), v.id()), std::fs::read(&so).unwrap()),
            ("resources/readme.txt".to_owned(), b"test FMU\n".to_vec()),
        ],
    );
    fmu
}

/// Builds the test FMU in `dir`.
pub fn build(v: V, dir: &Path) -> PathBuf {
    build_with(v, dir, |s| s)
}

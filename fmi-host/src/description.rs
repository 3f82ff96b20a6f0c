//! `modelDescription.xml`, read into what the host needs: the FMI version, the
//! Co-Simulation model identifier, the GUID (FMI 2) or instantiation token (FMI 3), the
//! default experiment and the variables with their value references.
//!
//! A pull parser over `quick-xml` rather than serde: FMI 2 wraps each variable in a
//! `<ScalarVariable>` whose child element names the type, FMI 3 names the type in the
//! variable's own element, and both have many elements the host ignores. Walking the
//! events keeps that in one small loop where unknown elements cost nothing.

use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

/// The FMI major version of an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0.
    V2,
    /// FMI 3.0.
    V3,
}

impl std::fmt::Display for FmiVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FmiVersion::V2 => "FMI 2.0",
            FmiVersion::V3 => "FMI 3.0",
        })
    }
}

/// A variable's type: FMI 2 `Real` and FMI 3 `Float64` are both [`VarType::Float64`], the
/// only type the host reads and writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VarType {
    /// FMI 2 `Real`, FMI 3 `Float64`.
    Float64,
    /// Any other type, by its element name (`Integer`, `Boolean`, `Float32`, `Int32`, …).
    Other(String),
}

/// A variable's causality (FMI 2 and 3 share the names; FMI 3 adds `structuralParameter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// `parameter`: set before initialisation.
    Parameter,
    /// `calculatedParameter`: computed by the FMU.
    CalculatedParameter,
    /// `structuralParameter` (FMI 3).
    StructuralParameter,
    /// `input`: set by the host at communication points.
    Input,
    /// `output`.
    Output,
    /// `local` (the default).
    Local,
    /// `independent`: the time.
    Independent,
}

/// A variable's variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// `constant`.
    Constant,
    /// `fixed`.
    Fixed,
    /// `tunable`.
    Tunable,
    /// `discrete`.
    Discrete,
    /// `continuous` (the default of FMI 2 and of FMI 3 float variables).
    Continuous,
}

/// A value reference of a real (FMI 2 `Real`, FMI 3 `Float64`) scalar variable: the
/// number the FMU's getters and setters know it by (`Variable::value_reference`, typed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(transparent)]
pub struct ValueRef(pub u32);

/// One model variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name, unique in the FMU.
    pub name: String,
    /// Its value reference (FMI 2: unique per type; FMI 3: unique).
    pub value_reference: u32,
    /// Its type.
    pub var_type: VarType,
    /// Its causality.
    pub causality: Causality,
    /// Its variability.
    pub variability: Variability,
    /// Its start value as written (`None` when the description gives none).
    pub start: Option<String>,
    /// Its unit, if declared.
    pub unit: Option<String>,
    /// Its description, if any.
    pub description: Option<String>,
    /// FMI 3 arrays (`<Dimension>` children): the host handles scalars only.
    pub is_array: bool,
}

/// The `<DefaultExperiment>` element.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DefaultExperiment {
    /// `startTime`.
    pub start_time: Option<f64>,
    /// `stopTime`.
    pub stop_time: Option<f64>,
    /// `tolerance`.
    pub tolerance: Option<f64>,
    /// `stepSize`.
    pub step_size: Option<f64>,
}

/// What the host reads of `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// FMI version (from `fmiVersion`).
    pub fmi_version: FmiVersion,
    /// `modelName`.
    pub model_name: String,
    /// FMI 2 `guid` or FMI 3 `instantiationToken`, passed back to instantiate.
    pub token: String,
    /// The `<CoSimulation>` element's `modelIdentifier` (`None`: no Co-Simulation interface).
    pub cs_model_identifier: Option<String>,
    /// `<CoSimulation canHandleVariableCommunicationStepSize>`.
    pub can_handle_variable_step: bool,
    /// `<DefaultExperiment>`.
    pub default_experiment: DefaultExperiment,
    /// The model variables, in document order.
    pub variables: Vec<Variable>,
}

impl ModelDescription {
    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// Parses the text of a `modelDescription.xml`. The error is a sentence saying what is
    /// wrong.
    pub fn parse(xml: &str) -> Result<ModelDescription, String> {
        Parser::default().run(xml)
    }
}

#[derive(Default)]
struct Parser {
    version: Option<FmiVersion>,
    model_name: String,
    token: String,
    cs_id: Option<String>,
    variable_step: bool,
    experiment: DefaultExperiment,
    variables: Vec<Variable>,
    /// Element names from the root to the current element.
    path: Vec<String>,
    /// The FMI 2 `<ScalarVariable>` being read (its type comes with its child element).
    open_variable: Option<Variable>,
}

fn attrs(e: &BytesStart<'_>) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|err| format!("bad attribute: {err}"))?;
        let key = a.key.as_ref().to_owned();
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| format!("bad value of attribute {key}: {err}"))?;
        out.push((key, value.into_owned()));
    }
    Ok(out)
}

fn get<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
}

fn number(attrs: &[(String, String)], key: &str) -> Result<Option<f64>, String> {
    get(attrs, key)
        .map(|v| v.trim().parse::<f64>().map_err(|_| format!("attribute {key}=\"{v}\" is not a number")))
        .transpose()
}

fn causality(s: Option<&str>) -> Result<Causality, String> {
    Ok(match s.unwrap_or("local") {
        "parameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "structuralParameter" => Causality::StructuralParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        other => return Err(format!("unknown causality \"{other}\"")),
    })
}

fn variability(s: Option<&str>, default: Variability) -> Result<Variability, String> {
    Ok(match s {
        None => default,
        Some("constant") => Variability::Constant,
        Some("fixed") => Variability::Fixed,
        Some("tunable") => Variability::Tunable,
        Some("discrete") => Variability::Discrete,
        Some("continuous") => Variability::Continuous,
        Some(other) => return Err(format!("unknown variability \"{other}\"")),
    })
}

/// A variable from its element's attributes, the type given.
fn variable(a: &[(String, String)], var_type: VarType, default_variability: Variability) -> Result<Variable, String> {
    let name = get(a, "name").ok_or("a variable without a name")?.to_owned();
    let vr = get(a, "valueReference").ok_or_else(|| format!("variable {name} has no valueReference"))?;
    let value_reference =
        vr.trim().parse::<u32>().map_err(|_| format!("variable {name}: valueReference \"{vr}\" is not a u32"))?;
    Ok(Variable {
        value_reference,
        var_type,
        causality: causality(get(a, "causality")).map_err(|e| format!("variable {name}: {e}"))?,
        variability: variability(get(a, "variability"), default_variability)
            .map_err(|e| format!("variable {name}: {e}"))?,
        start: get(a, "start").map(str::to_owned),
        unit: get(a, "unit").map(str::to_owned),
        description: get(a, "description").map(str::to_owned),
        is_array: false,
        name,
    })
}

impl Parser {
    fn run(mut self, xml: &str) -> Result<ModelDescription, String> {
        let mut reader = Reader::from_str(xml);
        loop {
            match reader.read_event().map_err(|e| format!("XML error at byte {}: {e}", reader.buffer_position()))? {
                Event::Start(e) => {
                    self.element(&e)?;
                    self.path.push(e.name().as_ref().to_owned());
                }
                Event::Empty(e) => {
                    self.element(&e)?;
                    self.path.push(e.name().as_ref().to_owned());
                    self.end()?;
                }
                Event::End(_) => self.end()?,
                Event::Eof => break,
                _ => {}
            }
        }
        let fmi_version = self.version.ok_or("no <fmiModelDescription> root element")?;
        Ok(ModelDescription {
            fmi_version,
            model_name: self.model_name,
            token: self.token,
            cs_model_identifier: self.cs_id,
            can_handle_variable_step: self.variable_step,
            default_experiment: self.experiment,
            variables: self.variables,
        })
    }

    fn parent(&self) -> Option<&str> {
        self.path.last().map(String::as_str)
    }

    fn element(&mut self, e: &BytesStart<'_>) -> Result<(), String> {
        let name = e.name().as_ref().to_owned();
        match (self.path.len(), name.as_str()) {
            (0, "fmiModelDescription") => {
                let a = attrs(e)?;
                let v = get(&a, "fmiVersion").ok_or("<fmiModelDescription> has no fmiVersion")?;
                self.version = Some(if v.starts_with("2.") {
                    FmiVersion::V2
                } else if v.starts_with("3.") {
                    FmiVersion::V3
                } else {
                    return Err(format!("fmiVersion \"{v}\" is neither 2.x nor 3.x"));
                });
                self.model_name = get(&a, "modelName").unwrap_or_default().to_owned();
                let token_key = if self.version == Some(FmiVersion::V2) { "guid" } else { "instantiationToken" };
                self.token =
                    get(&a, token_key).ok_or_else(|| format!("<fmiModelDescription> has no {token_key}"))?.to_owned();
            }
            (0, other) => return Err(format!("root element is <{other}>, not <fmiModelDescription>")),
            (1, "CoSimulation") => {
                let a = attrs(e)?;
                self.cs_id =
                    Some(get(&a, "modelIdentifier").ok_or("<CoSimulation> has no modelIdentifier")?.to_owned());
                self.variable_step = get(&a, "canHandleVariableCommunicationStepSize") == Some("true");
            }
            (1, "DefaultExperiment") => {
                let a = attrs(e)?;
                self.experiment = DefaultExperiment {
                    start_time: number(&a, "startTime")?,
                    stop_time: number(&a, "stopTime")?,
                    tolerance: number(&a, "tolerance")?,
                    step_size: number(&a, "stepSize")?,
                };
            }
            (2, _) if self.parent() == Some("ModelVariables") => match self.version {
                Some(FmiVersion::V2) if name == "ScalarVariable" => {
                    // The type comes with the child element; until then a placeholder.
                    let a = attrs(e)?;
                    self.open_variable = Some(variable(&a, VarType::Other(String::new()), Variability::Continuous)?);
                }
                Some(FmiVersion::V3) => {
                    let a = attrs(e)?;
                    let (t, default_var) = match name.as_str() {
                        "Float64" => (VarType::Float64, Variability::Continuous),
                        "Float32" => (VarType::Other(name.clone()), Variability::Continuous),
                        _ => (VarType::Other(name.clone()), Variability::Discrete),
                    };
                    self.variables.push(variable(&a, t, default_var)?);
                }
                _ => {}
            },
            (3, _) if self.parent() == Some("ScalarVariable") => {
                if let Some(v) = self.open_variable.as_mut() {
                    let a = attrs(e)?;
                    v.var_type = if name == "Real" { VarType::Float64 } else { VarType::Other(name.clone()) };
                    if name != "Real" && v.variability == Variability::Continuous {
                        // FMI 2: only Real variables may be continuous; the default of the others is discrete.
                        v.variability = variability(None, Variability::Discrete)?;
                    }
                    v.start = get(&a, "start").map(str::to_owned);
                    v.unit = get(&a, "unit").map(str::to_owned);
                }
            }
            (3, "Dimension") if self.path.get(1).map(String::as_str) == Some("ModelVariables") => {
                if let Some(v) = self.variables.last_mut() {
                    v.is_array = true;
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn end(&mut self) -> Result<(), String> {
        let closed = self.path.pop().ok_or("unbalanced end tag")?;
        if closed == "ScalarVariable"
            && let Some(v) = self.open_variable.take()
        {
            if v.var_type == VarType::Other(String::new()) {
                return Err(format!("variable {} has no type element", v.name));
            }
            self.variables.push(v);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FMI2: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{abc}" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="m_id" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="1e-3"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed">
      <Real start="25" unit="N/m"/>
    </ScalarVariable>
    <ScalarVariable name="q[1]" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="4"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    const FMI3: &str = r#"<fmiModelDescription fmiVersion="3.0" modelName="m3" instantiationToken="tok">
  <CoSimulation modelIdentifier="m3_id"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="25" unit="N/m"/>
    <Int32 name="n" valueReference="2" causality="parameter" variability="fixed" start="3"/>
    <Float64 name="a" valueReference="3" causality="output"><Dimension start="3"/></Float64>
    <Float64 name="x" valueReference="4" causality="output"/>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn fmi2_variables_types_and_defaults() {
        let d = ModelDescription::parse(FMI2).unwrap();
        assert_eq!(d.fmi_version, FmiVersion::V2);
        assert_eq!(d.token, "{abc}");
        assert_eq!(d.cs_model_identifier.as_deref(), Some("m_id"));
        assert!(d.can_handle_variable_step);
        assert_eq!(d.default_experiment.stop_time, Some(10.0));
        assert_eq!(d.variables.len(), 4);
        let k = d.variable("k").unwrap();
        assert_eq!(
            (k.var_type.clone(), k.causality, k.start.as_deref()),
            (VarType::Float64, Causality::Parameter, Some("25"))
        );
        assert_eq!(k.unit.as_deref(), Some("N/m"));
        let n = d.variable("n").unwrap();
        assert_eq!(n.var_type, VarType::Other("Integer".into()));
        let x = d.variable("x").unwrap();
        assert_eq!((x.causality, x.variability, x.value_reference), (Causality::Output, Variability::Continuous, 2));
    }

    #[test]
    fn fmi3_variables_and_arrays() {
        let d = ModelDescription::parse(FMI3).unwrap();
        assert_eq!(d.fmi_version, FmiVersion::V3);
        assert_eq!(d.token, "tok");
        assert_eq!(d.variables.len(), 5);
        assert!(d.variable("a").unwrap().is_array);
        assert!(!d.variable("x").unwrap().is_array);
        assert_eq!(d.variable("n").unwrap().variability, Variability::Fixed);
        assert_eq!(d.variable("time").unwrap().causality, Causality::Independent);
    }

    #[test]
    fn errors_say_what_is_wrong() {
        assert!(ModelDescription::parse("<foo/>").unwrap_err().contains("<foo>"));
        assert!(
            ModelDescription::parse(r#"<fmiModelDescription fmiVersion="1.0" guid="g"/>"#).unwrap_err().contains("1.0")
        );
        let e = ModelDescription::parse(
            r#"<fmiModelDescription fmiVersion="2.0" guid="g"><ModelVariables><ScalarVariable name="x" valueReference="-1"><Real/></ScalarVariable></ModelVariables></fmiModelDescription>"#,
        )
        .unwrap_err();
        assert!(e.contains("valueReference"), "{e}");
    }
}

//! The generated `modelDescription.xml` of both FMI versions, read back with an
//! independent XML parser: well-formed, every variable of the table exactly once with its
//! value reference, causality and unit, every unit declared, every output once in the
//! model structure, the token of the binary.

use std::collections::{BTreeMap, BTreeSet};

use quick_xml::events::Event;
use quick_xml::{Reader, XmlVersion};
use rcdpr_fmu::variables::{Causality, variables};
use rcdpr_fmu::{FmiVersion, model_description, token};

/// `(element name, attributes)` of every start/empty element, in document order.
fn elements(xml: &str) -> Vec<(String, BTreeMap<String, String>)> {
    let mut r = Reader::from_str(xml);
    let mut out = Vec::new();
    loop {
        match r.read_event().expect("well-formed XML") {
            Event::Start(e) | Event::Empty(e) => {
                let name = e.local_name().as_ref().to_string();
                let attrs = e
                    .attributes()
                    .map(|a| {
                        let a = a.expect("valid attribute");
                        let k = a.key.local_name().as_ref().to_string();
                        (k, a.normalized_value(XmlVersion::Explicit1_0).unwrap().into_owned())
                    })
                    .collect();
                out.push((name, attrs));
            }
            Event::Eof => break,
            _ => {}
        }
    }
    out
}

fn check(version: FmiVersion) {
    let xml = model_description(version);
    let els = elements(&xml);
    let root = &els[0];
    assert_eq!(root.0, "fmiModelDescription");
    let (fmi, id) = match version {
        FmiVersion::V2 => ("2.0", "guid"),
        FmiVersion::V3 => ("3.0", "instantiationToken"),
    };
    assert_eq!(root.1["fmiVersion"], fmi);
    assert_eq!(root.1[id], token());

    let units: BTreeSet<&str> = els.iter().filter(|(n, _)| n == "Unit").map(|(_, a)| a["name"].as_str()).collect();
    // Variables: FMI 2 wraps the type element in <ScalarVariable>; FMI 3 names it by type.
    let mut vars = Vec::new();
    for (i, (n, a)) in els.iter().enumerate() {
        let is_var = match version {
            FmiVersion::V2 => n == "ScalarVariable",
            FmiVersion::V3 => matches!(n.as_str(), "Float64" | "UInt64") && a.contains_key("valueReference"),
        };
        if is_var {
            let ty = if version == FmiVersion::V2 { &els[i + 1].1 } else { a };
            vars.push((a.clone(), ty.clone()));
        }
    }
    let table = variables();
    assert_eq!(vars.len(), table.len(), "every variable once");
    let names: BTreeSet<&str> = vars.iter().map(|(a, _)| a["name"].as_str()).collect();
    assert_eq!(names.len(), table.len(), "names unique");
    for ((a, ty), v) in vars.iter().zip(table) {
        assert_eq!(a["name"], v.name);
        assert_eq!(a["valueReference"], v.vr.to_string());
        assert_eq!(a["causality"], v.causality.as_str());
        assert_eq!(ty.get("unit").map(String::as_str).unwrap_or(""), v.unit, "{}", v.name);
        if !v.unit.is_empty() {
            assert!(units.contains(v.unit), "unit {} of {} declared", v.unit, v.name);
        }
        match v.start {
            Some(s) => assert_eq!(ty["start"].parse::<f64>().unwrap(), s, "start of {}", v.name),
            None => assert!(!ty.contains_key("start"), "{} has no start", v.name),
        }
    }

    let outputs: Vec<u32> = table.iter().filter(|v| v.causality == Causality::Output).map(|v| v.vr).collect();
    let listed: Vec<u32> = match version {
        // FMI 2: 1-based index into ModelVariables, inside <Outputs>.
        FmiVersion::V2 => {
            let start = els.iter().position(|(n, _)| n == "Outputs").unwrap();
            let end = els.iter().position(|(n, _)| n == "InitialUnknowns").unwrap();
            els[start + 1..end].iter().map(|(_, a)| a["index"].parse::<u32>().unwrap() - 1).collect()
        }
        FmiVersion::V3 => {
            els.iter().filter(|(n, _)| n == "Output").map(|(_, a)| a["valueReference"].parse().unwrap()).collect()
        }
    };
    assert_eq!(listed, outputs, "every output once in the model structure");
}

#[test]
fn fmi2_model_description_lists_every_variable_once() {
    check(FmiVersion::V2);
}

#[test]
fn fmi3_model_description_lists_every_variable_once() {
    check(FmiVersion::V3);
}

#[test]
fn token_is_a_guid() {
    let t = token();
    assert_eq!(t.len(), 38);
    assert!(t.starts_with('{') && t.ends_with('}'));
}

//! Run ids and service names: validation (with the error text the command line prints for a
//! bad `--run-id`), every service namespaced under `rcdpr/<run>/`.

use rcdpr_wire::services::{self, names};
use rcdpr_wire::{Role, RunId, WireError};

#[test]
fn run_ids_are_validated_and_names_namespaced() {
    assert!(RunId::new("abc-DEF_09").is_ok());
    for bad in ["", "a/b", "a b", "ü", &"x".repeat(65)] {
        assert!(matches!(RunId::new(bad), Err(WireError::InvalidRunId(_))), "{bad:?}");
    }
    let r = RunId::new("r1").unwrap();
    assert_eq!(names::measurement(&r), "rcdpr/r1/plant/measurement");
    assert_eq!(names::truth(&r), "rcdpr/r1/plant/truth");
    assert_eq!(names::estimate(&r), "rcdpr/r1/estimator/estimate");
    assert_eq!(names::command(&r), "rcdpr/r1/controller/command");
    assert_eq!(names::plan(&r), "rcdpr/r1/controller/plan");
    assert_eq!(names::hello(&r), "rcdpr/r1/control/hello");
    assert_eq!(names::status(&r, Role::Estimator), "rcdpr/r1/estimator/status");
    assert_eq!(services::COMMAND.service_name(&r), names::command(&r));
}

#[test]
fn an_invalid_run_id_says_what_is_allowed() {
    let err = RunId::new("a/b").unwrap_err();
    assert_eq!(err.to_string(), r#"invalid run id "a/b": use 1 to 64 characters from A-Z a-z 0-9 - _"#);
}

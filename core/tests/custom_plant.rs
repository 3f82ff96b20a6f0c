//! The library example (`examples/custom_plant.rs`) runs: a plant model of its own, a
//! `RunConfig` built in code, the paper's estimator and controller through `rcdpr-core`,
//! and the failure it schedules is detected and recovered from.

#[allow(dead_code)] // its `main` is the example's
#[path = "../examples/custom_plant.rs"]
mod example;

#[test]
fn the_custom_plant_example_detects_and_recovers_from_its_failure() {
    let m = example::run(40.0).expect("the example runs");
    let a = &m["failures"][0];
    assert_eq!(a["cable"], "A", "{m:#}");
    let detection = a["detection_delay_s"].as_f64().expect("cable A detected");
    assert!(detection < 0.5, "detected after {detection} s");
    assert!(a["recovery_time_s"].as_f64().is_some_and(|r| r < 10.0), "recovered: {a}");
    assert!(m["wrong_mode_fraction"].as_f64().is_some_and(|w| w < 0.01), "{m:#}");
    assert_eq!(m["path_completed"], true, "{m:#}");
}

//! The Rust-level instance behind the C functions against `rcdpr-plant` directly: the same
//! plant, bit for bit — integration, failure ramp, health inputs and the noise stream for
//! the same seed, whether a `doStep` is one plant step or ten — and the committed oracle
//! reference (`tests/reference/native_reference.csv`) regenerated exactly.

use rcdpr_fmu::variables::{G, base_vr, variables};
use rcdpr_fmu::{FmuError, Instance, Phase, reference};
use rcdpr_plant::{Joints, Plant, PlantMeasurement, PlantTruth};

fn vr(name: &str) -> u32 {
    variables().iter().find(|v| v.name == name).unwrap_or_else(|| panic!("no variable {name}")).vr
}

fn group(inst: &mut Instance, g: G, n: usize) -> Vec<f64> {
    (0..n as u32).map(|i| inst.get_f64(base_vr(g) + i).unwrap()).collect()
}

/// Every output of the instance against the plant's measurement and truth.
fn assert_same(inst: &mut Instance, m: &PlantMeasurement, tr: &PlantTruth) {
    let x = tr.state.x;
    assert_eq!(group(inst, G::Pose, 3), x[0..3], "pose at {}", tr.t);
    assert_eq!(group(inst, G::Vel, 3), x[3..6], "velocity at {}", tr.t);
    assert_eq!(group(inst, G::MeasPose, 3), m.pose, "measured pose at {}", tr.t);
    assert_eq!(group(inst, G::MeasLs, 4), m.joints.ls);
    assert_eq!(group(inst, G::MeasLc, 4), m.joints.lc);
    assert_eq!(group(inst, G::Ls, 4), tr.state.joints.ls);
    assert_eq!(group(inst, G::Lc, 4), tr.state.joints.lc);
    assert_eq!(group(inst, G::SliderVel, 4), tr.state.slider_vel);
    assert_eq!(group(inst, G::Tension, 4), tr.tension);
    assert_eq!(group(inst, G::Stiffness, 4), tr.stiffness);
    assert_eq!(group(inst, G::Health, 4), tr.health);
    assert_eq!(inst.get_f64(0).unwrap(), tr.t);
}

/// Run the instance and the plant (built from the instance's own parameters) side by side
/// for `steps` communication steps of `per` plant steps, holding `q` and `health`.
fn compare(noise_scale: f64, seed: u64, per: u64, steps: u64, health: [f64; 4], failure_b: Option<f64>) {
    let mut inst = Instance::new();
    inst.set_f64(vr("noise_scale"), noise_scale).unwrap();
    inst.set_seed(vr("seed"), seed).unwrap();
    if let Some(at) = failure_b {
        inst.set_f64(vr("failure_at_B"), at).unwrap();
    }
    for (name, v) in reference::INPUTS {
        inst.set_f64(vr(name), v).unwrap();
    }
    for (i, h) in health.iter().enumerate() {
        inst.set_f64(base_vr(G::HealthIn) + i as u32, *h).unwrap();
    }
    let (robot, params, initial) = inst.plant_config().unwrap();
    assert_eq!(params.noise_scale, noise_scale);
    let mut plant = Plant::new(robot, params, initial, seed);
    inst.enter_initialization(0.0).unwrap();
    inst.exit_initialization().unwrap();
    assert_eq!(inst.phase(), Phase::Step);

    let q: Vec<f64> = reference::INPUTS.iter().map(|(_, v)| *v).collect();
    let cmd = Joints::from_array(q.as_slice().try_into().unwrap());
    let dt = 0.001;
    // The native plant stage: observe(t) = measure then truth; advance = integrate.
    let m = plant.measure(0.0);
    assert_same(&mut inst, &m, &plant.truth_with_health(0.0, &health));
    let mut k = 0u64;
    for _ in 0..steps {
        let t = k as f64 * dt;
        inst.do_step(t, per as f64 * dt).unwrap();
        let mut m = None;
        for _ in 0..per {
            plant.integrate_with_health(k as f64 * dt, dt, &cmd, &health);
            k += 1;
            m = Some(plant.measure(k as f64 * dt));
        }
        let t1 = k as f64 * dt;
        assert_same(&mut inst, &m.unwrap(), &plant.truth_with_health(t1, &health));
    }
}

#[test]
fn noise_off_one_plant_step_per_do_step_is_bit_identical() {
    compare(0.0, 1, 1, 2000, [1.0; 4], None);
}

#[test]
fn noise_on_same_seed_is_the_same_noise_stream() {
    compare(1.0, 7, 1, 2000, [1.0; 4], None);
}

#[test]
fn ten_plant_steps_per_do_step_keep_the_native_noise_stream() {
    compare(1.0, 3, 10, 300, [1.0; 4], None);
}

#[test]
fn own_failure_ramp_matches_the_native_schedule() {
    compare(1.0, 5, 1, 1500, [1.0; 4], Some(0.5));
}

#[test]
fn health_inputs_scale_the_stiffness() {
    compare(1.0, 9, 5, 200, [1.0, 0.5, 1.0, 0.0], None);
}

#[test]
fn default_start_values_are_the_native_plant_defaults() {
    let (robot, params, _) = Instance::new().plant_config().unwrap();
    assert_eq!(robot, rcdpr_plant::Robot::default());
    let native = rcdpr_plant::PlantParams { noise_scale: 1.0, ..Default::default() };
    assert_eq!(params, native);
}

#[test]
fn committed_reference_is_the_native_plant_and_the_instance_reproduces_it() {
    let rows = reference::native();
    let committed = include_str!("reference/native_reference.csv");
    assert_eq!(reference::to_csv(&rows), committed, "regenerate with the native_reference example");

    let mut inst = Instance::new();
    for (name, v) in reference::PARAMETERS.iter().chain(reference::INPUTS.iter()) {
        inst.set_f64(vr(name), *v).unwrap();
    }
    inst.enter_initialization(0.0).unwrap();
    inst.exit_initialization().unwrap();
    let cols: Vec<u32> = reference::COLUMNS.iter().map(|c| vr(c)).collect();
    for (i, row) in rows.iter().enumerate() {
        if i > 0 {
            inst.do_step(rows[i - 1][0], reference::STEP_S).unwrap();
        }
        let got: Vec<f64> =
            std::iter::once(inst.time()).chain(cols.iter().map(|c| inst.get_f64(*c).unwrap())).collect();
        assert_eq!(got, row, "row {i}");
    }
}

#[test]
fn a_step_that_is_not_a_multiple_of_dt_is_refused() {
    let mut inst = Instance::new();
    inst.enter_initialization(0.0).unwrap();
    inst.exit_initialization().unwrap();
    assert!(matches!(inst.do_step(0.0, 0.0015), Err(FmuError::NotMultiple { .. })));
    assert!(matches!(inst.do_step(0.0, 0.0), Err(FmuError::NotMultiple { .. })));
    assert!(matches!(inst.do_step(0.5, 0.001), Err(FmuError::TimeMismatch { .. })));
    assert!(matches!(inst.do_step(f64::NAN, 0.001), Err(FmuError::TimeMismatch { .. })));
    assert!(matches!(inst.do_step(0.0, f64::NAN), Err(FmuError::NotMultiple { .. })));
    inst.do_step(0.0, 0.002).unwrap();
    assert_eq!(inst.time(), 0.002);
}

#[test]
fn a_host_that_accumulates_its_time_is_not_refused() {
    // FMPy and others step `t += h`: after 150 s at 1 ms that drifts by ulps of t from
    // the FMU's own count k·dt, which the standard allows.
    let mut inst = Instance::new();
    inst.set_f64(vr("noise_scale"), 0.0).unwrap();
    inst.enter_initialization(0.0).unwrap();
    inst.exit_initialization().unwrap();
    let (mut t, h) = (0.0f64, 0.001);
    for _ in 0..150_000 {
        inst.do_step(t, h).unwrap();
        t += h;
    }
    assert!((inst.time() - 150.0).abs() < 1e-9, "{}", inst.time());
    // Far off is still refused.
    assert!(matches!(inst.do_step(t + 1e-6, h), Err(FmuError::TimeMismatch { .. })));
}

#[test]
fn parameters_are_fixed_after_initialisation_and_outputs_never_settable() {
    let mut inst = Instance::new();
    assert!(matches!(inst.set_f64(vr("pose_x"), 1.0), Err(FmuError::NotSettable { .. })));
    assert!(matches!(inst.set_f64(vr("mass"), f64::NAN), Err(FmuError::BadValue { .. })));
    assert!(matches!(inst.set_f64(9999, 1.0), Err(FmuError::UnknownVr(9999))));
    assert!(matches!(inst.set_f64(vr("seed"), 1.0), Err(FmuError::WrongType { .. })));
    inst.enter_initialization(0.0).unwrap();
    inst.set_f64(vr("mass"), 0.6).unwrap();
    inst.exit_initialization().unwrap();
    assert!(matches!(inst.set_f64(vr("mass"), 0.7), Err(FmuError::NotSettable { .. })));
    inst.set_f64(vr("q_lc_A"), 0.3).unwrap();
}

#[test]
fn invalid_parameters_are_refused_at_initialisation() {
    let mut inst = Instance::new();
    inst.set_f64(vr("dt"), -1.0).unwrap();
    inst.enter_initialization(0.0).unwrap();
    assert!(matches!(inst.exit_initialization(), Err(FmuError::BadParams(m)) if m.contains("dt")));
}

#[test]
fn outputs_in_initialization_mode_are_those_after_it() {
    let mut inst = Instance::new();
    inst.enter_initialization(0.0).unwrap();
    inst.set_f64(vr("pose0_x"), 0.3).unwrap();
    let preview: Vec<f64> = (0..variables().len() as u32).filter_map(|r| inst.get_f64(r).ok()).collect();
    inst.exit_initialization().unwrap();
    let after: Vec<f64> = (0..variables().len() as u32).filter_map(|r| inst.get_f64(r).ok()).collect();
    assert_eq!(preview, after);
    assert_eq!(inst.get_f64(vr("pose_x")).unwrap(), 0.3);
}

#[test]
fn configure_is_the_inverse_of_plant_config() {
    let robot =
        rcdpr_plant::Robot { body: rcdpr_plant::Body { mass_kg: 0.7, ..Default::default() }, ..Default::default() };
    let params = rcdpr_plant::PlantParams {
        noise_scale: 0.5,
        failures: vec![
            rcdpr_plant::CableFailure { cable: rcdpr_plant::Cable::A, at_s: 40.0, ramp_s: 0.2 },
            rcdpr_plant::CableFailure { cable: rcdpr_plant::Cable::C, at_s: 80.0, ramp_s: 0.2 },
        ],
        ..Default::default()
    };
    let initial = rcdpr_plant::PlantState::at_rest([0.3, 0.4, 0.5], Joints::from_array(&[0.1; 8]));
    let mut inst = Instance::new();
    inst.configure(&robot, &params, &initial, 42, 0.002).unwrap();
    assert_eq!(inst.plant_config().unwrap(), (robot.clone(), params, initial));
    assert_eq!(inst.get_seed(vr("seed")).unwrap(), 42);
    assert_eq!(inst.get_f64(vr("dt")).unwrap(), 0.002);

    let twice = rcdpr_plant::PlantParams {
        failures: vec![
            rcdpr_plant::CableFailure { cable: rcdpr_plant::Cable::A, at_s: 1.0, ramp_s: 0.1 },
            rcdpr_plant::CableFailure { cable: rcdpr_plant::Cable::C, at_s: 2.0, ramp_s: 0.3 },
        ],
        ..Default::default()
    };
    assert!(matches!(inst.configure(&robot, &twice, &initial, 1, 0.001), Err(FmuError::BadParams(_))));
}

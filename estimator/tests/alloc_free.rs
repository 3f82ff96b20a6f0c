//! Issue 3: the estimator step is allocation-free. A counting global allocator wraps the
//! system one; 1000 steps of the seven-mode IMM must not allocate once.

#![allow(unsafe_code)] // the GlobalAlloc impl below only forwards to `System`.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use rcdpr_estimator::{EstimatorConfig, RobotImm};
use rcdpr_plant::{Plant, PlantParams, Robot};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn imm_step_does_not_allocate() {
    let rest = common::rest();
    let q = common::joints();
    let mut plant = Plant::new(Robot::default(), PlantParams { noise_scale: 1.0, ..Default::default() }, rest, 1);
    let meas: Vec<_> = (0..1000).map(|k| plant.step(k as f64 * common::DT, common::DT, &q).0).collect();
    let mut imm = RobotImm::new(Robot::default(), &EstimatorConfig::default(), rest.x).unwrap();
    let before = ALLOCS.load(Ordering::SeqCst);
    let mut acc = 0.0;
    for m in &meas {
        acc += imm.step(common::DT, &m.pose, &m.joints).unwrap().weights[0];
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert!(acc > 0.0);
    assert_eq!(after - before, 0, "the step allocated {} times", after - before);
}

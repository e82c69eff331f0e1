//! `Controller::tick` does not allocate (counting global allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use hybrid_ctrl::{spec_joint_limits, Controller, ControllerConfig, RobotMode, TickInput};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn tick_does_not_allocate() {
    let (lo, hi) = spec_joint_limits();
    let mut ctrl = Controller::new(ControllerConfig::default(), lo, hi).unwrap();
    let mut input = TickInput::default();
    let before = ALLOCS.load(Ordering::SeqCst);
    for k in 0..500 {
        let s = (k as f64 * 0.05).sin();
        input.theta_net.iter_mut().for_each(|v| *v = 0.3 * s);
        input.tau_hat[9] = if k % 100 < 50 { 2.0 } else { 0.0 };
        input.theta_hat[3] = if k == 200 { f64::NAN } else { 0.1 };
        if k == 300 {
            ctrl.set_robot_mode(RobotMode::Teach);
        }
        let out = ctrl.tick(&input);
        input.theta_hat[9] = out.theta_star[9];
    }
    assert_eq!(
        ALLOCS.load(Ordering::SeqCst) - before,
        0,
        "allocations inside tick"
    );
}

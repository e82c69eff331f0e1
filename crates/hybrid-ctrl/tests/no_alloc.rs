//! `Controller::tick` does not allocate (counting global allocator).

mod common;

use hybrid_ctrl::RobotMode;
use test_support::{count_allocs, CountingAlloc};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn tick_does_not_allocate() {
    let mut ctrl = common::controller(common::torobo_cfg());
    let mut input = common::input();
    let ((), n) = count_allocs(|| {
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
    });
    assert_eq!(n, 0, "allocations inside tick");
}

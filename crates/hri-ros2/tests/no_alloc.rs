//! The controller core sizes its buffers once: after the first period, a `/joint_states`
//! sample, a `/theta_net` and a tick allocate nothing (counted by this test binary's global
//! allocator), on the Torobo and on a robot of another joint count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use hri_ros2::config::Robot;
use hri_ros2::joints::{joint_names, learned_joint_names};
use hri_ros2::msg::{Header, JointState, Time};
use hri_ros2::{ControllerCore, ControllerNodeConfig};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` above, i.e. from the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as `alloc` and `dealloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn msg(names: &[String], stamp_ns: i64, q: &[f64]) -> JointState {
    JointState {
        header: Header {
            stamp: Time::from_signed_nanos(stamp_ns),
            frame_id: String::new(),
        },
        name: names.to_vec(),
        position: q.to_vec(),
        velocity: vec![0.01; q.len()],
        effort: vec![0.1; q.len()],
    }
}

/// Allocations while feeding `robot`'s core 1 ms samples from `from` to `to` ms with a
/// `/theta_net` every 250 ms (the messages are built before counting).
fn allocations(c: &mut ControllerCore, robot: &Robot, q: &[f64], from: i64, to: i64) -> u64 {
    let names = joint_names(robot);
    let arm = learned_joint_names(robot);
    let mut net = vec![0.0; robot.n_learned()];
    robot.gather_learned(q, &mut net);
    let samples: Vec<JointState> = (from..=to).map(|k| msg(&names, k * 1_000_000, q)).collect();
    let nets: Vec<JointState> = (from..=to)
        .map(|k| msg(&arm, k * 1_000_000, &net))
        .collect();
    ALLOCS.store(0, Ordering::Relaxed);
    COUNTING.store(true, Ordering::Relaxed);
    let mut ticks = 0;
    for (k, (s, n)) in (from..=to).zip(samples.iter().zip(&nets)) {
        if k % 250 == 0 {
            assert!(c.on_theta_net(n));
        }
        let stamp = c.parse_joint_state(s).expect("a valid sample");
        if c.due_before(stamp) {
            ticks += c.tick().command.as_ref().map_or(0, |_| 1);
        }
        c.add();
        if c.due() {
            ticks += c.tick().command.as_ref().map_or(0, |_| 1);
        }
    }
    COUNTING.store(false, Ordering::Relaxed);
    assert_eq!(ticks, (to - from + 1) / 10, "every period ticked");
    ALLOCS.load(Ordering::Relaxed)
}

fn check(robot: Robot, q: Vec<f64>) {
    let mut c =
        ControllerCore::new(ControllerNodeConfig::for_robot(robot.clone()).unwrap()).unwrap();
    // The first sample and period set up the name permutation and the outputs (which shows
    // that the counter counts).
    assert!(allocations(&mut c, &robot, &q, 0, 20) > 0);
    assert_eq!(
        allocations(&mut c, &robot, &q, 21, 2020),
        0,
        "{}",
        robot.name()
    );
}

#[test]
fn samples_theta_nets_and_ticks_do_not_allocate() {
    let torobo = Robot::default();
    let mut q = vec![0.0; torobo.n_joints()];
    q[1] = 1.2;
    q[3] = 0.8;
    check(torobo, q);
    let ur5 = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../torobo-model/robots/ur5/ur5_robot.urdf"
    );
    let model = torobo_model::Model::from_urdf_file(ur5).unwrap();
    let text = "name = \"ur5\"\nurdf = \"ur5_robot.urdf\"\n\
                learned = [\"shoulder_lift_joint\", \"elbow_joint\", \"wrist_1_joint\"]\n\
                hands = [\"tool0\"]\n[plant]\nviscous = 0.5\ncoulomb = 0.2\n\
                torque_noise_std = 0.05\n[controller]\nheld_reference = 0.0\n";
    let robot: Robot = torobo_model::RobotDescription::with_model(text, model, "ur5.toml")
        .unwrap()
        .into();
    let n = robot.n_joints();
    assert_ne!(
        n,
        Robot::default().n_joints(),
        "another joint count than the Torobo's"
    );
    check(robot, vec![0.1; n]);
}

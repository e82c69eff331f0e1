//! The nodes' QoS against ROS 2's conventions (docs/ros2.md, "QoS"): a subscription of the
//! nodes hears a publisher with ROS 2's default QoS and a latched one, and a publisher it cannot
//! match is logged and counted, not ignored. Each test has its own DDS domain.

use std::time::{Duration, Instant};

use hri_ros2::msg::{Clock, StringMsg, Time};
use hri_ros2::transport::{Qos, RosClock, RosNode, CLOCK, STRING};

/// Publishes on `publisher` until `sub` has heard `want` messages or `secs` have passed;
/// returns how many it heard.
fn exchange(
    publisher: &hri_ros2::transport::Pub<StringMsg>,
    sub: &hri_ros2::transport::Sub<StringMsg>,
    node: &mut RosNode,
    want: usize,
    secs: u64,
) -> usize {
    let until = Instant::now() + Duration::from_secs(secs);
    let mut heard = 0;
    while heard < want && Instant::now() < until {
        publisher
            .publish(StringMsg {
                data: "ping".into(),
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
        while let Some(m) = sub.take().unwrap() {
            assert_eq!(m.data, "ping");
            heard += 1;
        }
        node.check_qos();
    }
    heard
}

#[test]
fn a_subscription_hears_default_and_latched_publishers() {
    let domain = 65;
    let mut a = RosNode::new("qos_pub", domain).unwrap();
    let mut b = RosNode::new("qos_sub", domain).unwrap();
    for (topic, qos) in [
        ("/qos_default", Qos::Default(10)),
        ("/qos_latched", Qos::Latched(10)),
    ] {
        let p = a.publisher::<StringMsg>(topic, STRING, qos).unwrap();
        let s = b
            .subscription::<StringMsg>(topic, STRING, Qos::Default(10))
            .unwrap();
        assert!(
            exchange(&p, &s, &mut b, 3, 20) >= 3,
            "{topic}: a default subscription did not hear a {qos:?} publisher"
        );
    }
    assert_eq!(b.check_qos(), 0, "no mismatch is expected");
}

#[test]
fn a_publisher_the_subscription_cannot_match_is_logged() {
    let domain = 66;
    let mut a = RosNode::new("qos_pub", domain).unwrap();
    let mut b = RosNode::new("qos_sub", domain).unwrap();
    // A reliable subscription cannot take a best-effort publisher.
    let p = a
        .publisher::<StringMsg>("/qos_mismatch", STRING, Qos::BestEffort(10))
        .unwrap();
    let s = b
        .subscription::<StringMsg>("/qos_mismatch", STRING, Qos::Default(10))
        .unwrap();
    let until = Instant::now() + Duration::from_secs(20);
    while b.check_qos() == 0 && Instant::now() < until {
        p.publish(StringMsg { data: "x".into() }).unwrap();
        std::thread::sleep(Duration::from_millis(60));
    }
    assert!(b.check_qos() >= 1, "the mismatch was never reported");
    assert!(
        s.take().unwrap().is_none(),
        "an unmatched publisher delivered"
    );
}

#[test]
fn the_clock_follows_a_best_effort_clock_publisher() {
    // `ros2 bag play --clock` publishes /clock best effort (rclcpp's ClockQoS).
    let domain = 67;
    let mut a = RosNode::new("qos_clock_pub", domain).unwrap();
    let mut b = RosNode::new("qos_clock_sub", domain).unwrap();
    let p = a
        .publisher::<Clock>("/clock", CLOCK, Qos::BestEffort(1))
        .unwrap();
    let mut clock = RosClock::new(&mut b, true).unwrap();
    let until = Instant::now() + Duration::from_secs(20);
    let t = Time::from_signed_nanos(1_500_000_000);
    while clock.now().is_none() && Instant::now() < until {
        p.publish(Clock { clock: t }).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        clock.update().unwrap();
    }
    assert_eq!(
        clock.now(),
        Some(t),
        "the simulated clock never heard /clock"
    );
    assert_eq!(b.check_qos(), 0);
}

//! The thin layer over ros2-client: one DDS participant and node per ROS node, topics by their
//! ROS names and types, the QoS of ROS 2's conventions, and the ROS clock (`/clock` when `use_sim_time`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{
    self, DomainParticipantStatusEvent, DomainParticipantStatusListener, StatusEvented, GUID,
};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::msg::{Clock, Time};
use crate::Ros2Error;

/// A ROS 2 interface type: package and type name (`sensor_msgs`, `JointState`).
pub type TypeName = (&'static str, &'static str);

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: TypeName = ("sensor_msgs", "JointState");
/// `std_msgs/msg/Float64MultiArray`.
pub const FLOAT64_MULTI_ARRAY: TypeName = ("std_msgs", "Float64MultiArray");
/// `std_msgs/msg/String`.
pub const STRING: TypeName = ("std_msgs", "String");
/// `rosgraph_msgs/msg/Clock`.
pub const CLOCK: TypeName = ("rosgraph_msgs", "Clock");

/// The QoS profiles of the nodes' topics, after the ROS 2 conventions (docs/ros2.md, "QoS").
///
/// DDS matches a subscription only to publishers that offer at least what it requests:
/// a volatile subscription matches volatile and transient-local publishers, a best-effort one
/// matches reliable and best-effort publishers. So every subscription here requests no more
/// than ROS 2's default publisher offers (reliable, volatile), and `/clock`'s requests no more
/// than the sensor-data profile (best effort).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// ROS 2's default (`rmw_qos_profile_default`): reliable, volatile, keep last `depth`.
    /// Every subscription but `/clock`'s, and the publishers of streams (`/joint_states`,
    /// `tau_ext`, `/clock`), as `joint_state_broadcaster` publishes.
    Default(usize),
    /// Reliable, transient local, keep last `depth` (a latched topic, like
    /// `/robot_description`): commands, `/theta_net`, the status and latent topics, so a
    /// transient-local subscriber that joins late gets the newest samples; a default
    /// (volatile) subscriber matches it too.
    Latched(usize),
    /// Best effort, volatile, keep last `depth` (rclcpp's `ClockQoS`): the `/clock`
    /// subscription, which matches every publisher of `/clock` (`ros2 bag play --clock`
    /// publishes best effort).
    BestEffort(usize),
}

impl Qos {
    /// The ros2-client profile.
    pub fn profile(self) -> QosProfile {
        let base = QosProfile::publisher_default();
        let (p, depth) = match self {
            Qos::Default(d) => (
                base.reliability_reliable(WhenFull::DEFAULT)
                    .durability(Durability::Volatile),
                d,
            ),
            Qos::Latched(d) => (
                base.reliability_reliable(WhenFull::DEFAULT)
                    .durability(Durability::TransientLocal),
                d,
            ),
            Qos::BestEffort(d) => (
                base.reliability_best_effort()
                    .durability(Durability::Volatile),
                d,
            ),
        };
        p.history(History::KeepLast { depth })
    }
}

/// One ROS node on its own DDS participant in domain `domain_id`.
pub struct RosNode {
    node: Node,
    name: String,
    events: DomainParticipantStatusListener,
    /// The node's publishers and subscriptions: GUID, topic, whether a subscription.
    endpoints: Vec<(GUID, String, bool)>,
    incompatible: usize,
    last_poll: Instant,
    // Dropped after the node: the participant announces its departure.
    _context: Context,
}

impl RosNode {
    /// A node `/<name>` in DDS domain `domain_id` (0..=232). Rosout and the parameter
    /// services are off: the nodes take their parameters at construction.
    pub fn new(name: &str, domain_id: u16) -> Result<Self, Ros2Error> {
        if domain_id > 232 {
            return Err(Ros2Error::config(
                "domain_id",
                format!("{domain_id} is above 232, the largest DDS domain id on UDP"),
            ));
        }
        let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
            .map_err(|e| Ros2Error::dds(format!("context (domain {domain_id})"), e))?;
        let node_name = NodeName::new("/", name)
            .map_err(|e| Ros2Error::config("node name", format!("{e:?}")))?;
        let node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| Ros2Error::dds(format!("node {name}"), e))?;
        Ok(Self {
            node,
            name: name.to_string(),
            events: context.domain_participant().status_listener(),
            endpoints: Vec::new(),
            incompatible: 0,
            last_poll: Instant::now(),
            _context: context,
        })
    }

    /// The node's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    fn topic(
        &mut self,
        topic: &str,
        ty: TypeName,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, Ros2Error> {
        let name = Name::parse(topic).map_err(|e| Ros2Error::config(topic, format!("{e:?}")))?;
        self.node
            .create_topic(&name, MessageTypeName::new(ty.0, ty.1), qos)
            .map_err(|e| Ros2Error::dds(format!("topic {topic}"), e))
    }

    /// A publisher of `M` on `topic` of ROS type `ty`.
    pub fn publisher<M: Serialize>(
        &mut self,
        topic: &str,
        ty: TypeName,
        qos: Qos,
    ) -> Result<Pub<M>, Ros2Error> {
        let qos = qos.profile();
        let t = self.topic(topic, ty, &qos)?;
        let p = self
            .node
            .create_publisher::<M>(&t, Some(qos))
            .map_err(|e| Ros2Error::dds(format!("publisher {topic}"), e))?;
        self.endpoints.push((p.guid(), topic.to_string(), false));
        Ok(Pub {
            inner: p,
            topic: topic.to_string(),
        })
    }

    /// A subscription to `M` on `topic` of ROS type `ty`.
    pub fn subscription<M: DeserializeOwned + 'static>(
        &mut self,
        topic: &str,
        ty: TypeName,
        qos: Qos,
    ) -> Result<Sub<M>, Ros2Error> {
        let qos = qos.profile();
        let t = self.topic(topic, ty, &qos)?;
        let s = self
            .node
            .create_subscription::<M>(&t, Some(qos))
            .map_err(|e| Ros2Error::dds(format!("subscription {topic}"), e))?;
        self.endpoints.push((s.guid(), topic.to_string(), true));
        Ok(Sub {
            inner: s,
            topic: topic.to_string(),
        })
    }
}

impl RosNode {
    /// Logs every QoS mismatch the participant reported since the last call: a remote
    /// publisher whose QoS one of this node's subscriptions cannot accept, or a remote
    /// subscription this node's publisher cannot serve (DDS does not match them, so nothing
    /// flows). Polls the participant at most every 50 ms; returns the number of mismatches
    /// found so far.
    pub fn check_qos(&mut self) -> usize {
        if self.last_poll.elapsed() < Duration::from_millis(50) {
            return self.incompatible;
        }
        self.last_poll = Instant::now();
        while let Some(e) = self.events.try_recv_status() {
            let (local, remote, requested, offered) = match e {
                DomainParticipantStatusEvent::RemoteWriterQosIncompatible {
                    local_reader,
                    remote_writer,
                    requested_qos,
                    offered_qos,
                } => (local_reader, remote_writer, requested_qos, offered_qos),
                DomainParticipantStatusEvent::RemoteReaderQosIncompatible {
                    local_writer,
                    remote_reader,
                    requested_qos,
                    offered_qos,
                } => (local_writer, remote_reader, requested_qos, offered_qos),
                _ => continue,
            };
            let Some((_, topic, is_sub)) = self.endpoints.iter().find(|(g, ..)| *g == local) else {
                continue;
            };
            self.incompatible += 1;
            let (mine, theirs) = if *is_sub {
                ("subscription", "publisher")
            } else {
                ("publisher", "subscription")
            };
            eprintln!(
                "[WARN] {}: {mine} {topic}: a {theirs} ({:?}) has incompatible QoS and is not \
                 matched: requested {}, offered {}",
                self.name,
                remote.prefix,
                describe(&requested, false),
                describe(&offered, true),
            );
        }
        self.incompatible
    }
}

/// Reliability and durability of a writer's (offered) or a reader's (requested) QoS, in
/// ROS 2's words; an absent policy is the DDS default (a writer's reliable, a reader's best
/// effort, volatile).
fn describe(q: &rustdds::QosPolicies, writer: bool) -> String {
    use rustdds::policy::{Durability as D, Reliability as R};
    let r = match q.reliability() {
        Some(R::Reliable { .. }) => "reliable",
        Some(R::BestEffort) => "best effort",
        None if writer => "reliable",
        None => "best effort",
    };
    let d = match q.durability() {
        Some(D::TransientLocal) => "transient local",
        Some(D::Transient) => "transient",
        Some(D::Persistent) => "persistent",
        Some(D::Volatile) | None => "volatile",
    };
    format!("{r}, {d}")
}

/// A publisher that names its topic in errors.
pub struct Pub<M: Serialize> {
    inner: Publisher<M>,
    topic: String,
}

impl<M: Serialize + std::fmt::Debug> Pub<M> {
    /// Publishes one message.
    pub fn publish(&self, m: M) -> Result<(), Ros2Error> {
        self.inner
            .publish(m)
            .map_err(|e| Ros2Error::dds(format!("publish {}", self.topic), e))
    }
}

/// A subscription that names its topic in errors.
pub struct Sub<M> {
    inner: Subscription<M>,
    topic: String,
}

impl<M: DeserializeOwned + 'static> Sub<M> {
    /// The next received message, if any (does not block). A sample that does not
    /// deserialize is an error naming the topic.
    pub fn take(&self) -> Result<Option<M>, Ros2Error> {
        self.inner
            .take()
            .map(|o| o.map(|(m, _)| m))
            .map_err(|e| Ros2Error::dds(format!("take {}", self.topic), e))
    }

    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// Which clock a node reads: the system clock, or the simulated time of `/clock`.
pub struct RosClock {
    sub: Option<Sub<Clock>>,
    sim_now: Option<Time>,
}

impl RosClock {
    /// With `use_sim_time`, subscribes `/clock` on `node`; otherwise the system clock.
    pub fn new(node: &mut RosNode, use_sim_time: bool) -> Result<Self, Ros2Error> {
        let sub = if use_sim_time {
            Some(node.subscription::<Clock>("/clock", CLOCK, Qos::BestEffort(10))?)
        } else {
            None
        };
        Ok(Self { sub, sim_now: None })
    }

    /// Reads the `/clock` messages received so far (simulated time only).
    pub fn update(&mut self) -> Result<(), Ros2Error> {
        if let Some(s) = &self.sub {
            while let Some(c) = s.take()? {
                if self.sim_now.is_none_or(|t| c.clock > t) {
                    self.sim_now = Some(c.clock);
                }
            }
        }
        Ok(())
    }

    /// Whether this is the simulated clock.
    pub fn is_sim(&self) -> bool {
        self.sub.is_some()
    }

    /// The current ROS time: the latest `/clock` (None before the first one), or the system
    /// time.
    pub fn now(&self) -> Option<Time> {
        if self.sub.is_some() {
            self.sim_now
        } else {
            Some(system_time())
        }
    }
}

/// The system clock as a ROS time.
pub fn system_time() -> Time {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_signed_nanos(d.as_nanos().min(i64::MAX as u128) as i64)
}

/// Sleeps briefly between polls of the subscriptions (the nodes poll; no executor).
pub fn idle() {
    std::thread::sleep(Duration::from_micros(100));
}

/// A stop flag shared with the thread or signal handler that ends a node's loop.
pub type StopFlag = std::sync::Arc<AtomicBool>;

/// True once `stop` is set.
pub fn stopped(stop: &AtomicBool) -> bool {
    stop.load(Ordering::Relaxed)
}

/// Wall-clock deadline helper.
pub fn deadline(secs: f64) -> Instant {
    Instant::now() + Duration::from_secs_f64(secs.max(0.0))
}

//! The thin layer over ros2-client: one DDS participant and node per ROS node, topics by their
//! ROS names and types, reliable QoS, and the ROS clock (`/clock` when `use_sim_time`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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

/// Durability of a topic's QoS.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Keep {
    /// Volatile: a late subscriber sees only what is published after it matched (sensor
    /// streams: `/joint_states`, `/clock`).
    Volatile,
    /// Transient-local: a late subscriber gets the last `depth` samples (commands, theta_net,
    /// status), so nothing published during discovery is lost.
    TransientLocal,
}

/// Reliable QoS with keep-last `depth` history.
pub fn reliable_qos(depth: usize, keep: Keep) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(match keep {
            Keep::Volatile => Durability::Volatile,
            Keep::TransientLocal => Durability::TransientLocal,
        })
        .history(History::KeepLast { depth })
}

/// One ROS node on its own DDS participant in domain `domain_id`.
pub struct RosNode {
    node: Node,
    name: String,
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
        qos: QosProfile,
    ) -> Result<Pub<M>, Ros2Error> {
        let t = self.topic(topic, ty, &qos)?;
        let p = self
            .node
            .create_publisher::<M>(&t, Some(qos))
            .map_err(|e| Ros2Error::dds(format!("publisher {topic}"), e))?;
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
        qos: QosProfile,
    ) -> Result<Sub<M>, Ros2Error> {
        let t = self.topic(topic, ty, &qos)?;
        let s = self
            .node
            .create_subscription::<M>(&t, Some(qos))
            .map_err(|e| Ros2Error::dds(format!("subscription {topic}"), e))?;
        Ok(Sub {
            inner: s,
            topic: topic.to_string(),
        })
    }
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
            Some(node.subscription::<Clock>("/clock", CLOCK, reliable_qos(10, Keep::Volatile))?)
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
    Time::from_nanos(d.as_nanos().min(i64::MAX as u128) as i64)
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

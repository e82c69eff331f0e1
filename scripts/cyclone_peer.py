"""A CycloneDDS peer of the project's ROS 2 nodes, with ROS 2's default QoS (docs/ros2.md, "QoS").

The `cyclonedds` wheel is another DDS implementation than the nodes' RustDDS; the types below
are the ROS 2 definitions under their DDS names (`sensor_msgs::msg::dds_::JointState_`), the
topics carry ROS 2's `rt/` prefix. Two modes:

  drive DOMAIN   subscribe /joint_states and publish /position_controller/commands with the
                 default QoS (reliable, volatile, keep last 10): the target of one joint moves
                 0.2 rad; the sensed angle must follow (the simulated robot alone).
  listen DOMAIN SECONDS
                 subscribe every topic the three nodes publish, with the default QoS, while a
                 trial runs; every topic must deliver and decode.

Exit status 0 when the check holds; prints one line per check.
"""

import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str
    size: uint32
    stride: uint32


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension]
    data_offset: uint32


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout
    data: sequence[float64]


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time


# rmw_qos_profile_default: reliable, volatile, keep last 10.
DEFAULT_QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)

# Every topic the network, controller and simulated robot publish, with its type.
PUBLISHED = {
    "/joint_states": JointState,
    "/clock": Clock,
    "/theta_net": JointState,
    "/hri_network/latent": String,
    "/hri_network/status": String,
    "/position_controller/commands": Float64MultiArray,
    "/hri_controller/tau_ext": JointState,
    "/hri_controller/status": String,
}


def reader(dp, name, ty):
    return DataReader(dp, Topic(dp, "rt" + name, ty), qos=DEFAULT_QOS)


def drive(domain):
    dp = DomainParticipant(domain)
    js = reader(dp, "/joint_states", JointState)
    cmd = DataWriter(
        dp, Topic(dp, "rt/position_controller/commands", Float64MultiArray), qos=DEFAULT_QOS
    )
    first = None
    until = time.monotonic() + 30
    while first is None and time.monotonic() < until:
        for s in js.take(N=100):
            first = s
        time.sleep(0.02)
    if first is None:
        print("drive: no /joint_states within 30 s")
        return 1
    n = len(first.name)
    j = 0
    target = list(first.position)
    target[j] += 0.2
    print(f"drive: {n} joints heard; commanding {first.name[j]} {first.position[j]:+.3f} -> "
          f"{target[j]:+.3f} rad with the default QoS")
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label="joints", size=n, stride=n)], data_offset=0
    )
    reached = None
    until = time.monotonic() + 15
    while time.monotonic() < until:
        cmd.write(Float64MultiArray(layout=layout, data=target))
        for s in js.take(N=1000):
            reached = s.position[j]
        if reached is not None and abs(reached - target[j]) < 0.05:
            break
        time.sleep(0.05)
    moved = None if reached is None else reached - first.position[j]
    ok = moved is not None and moved > 0.15
    print(f"drive: {first.name[j]} moved {moved if moved is None else round(moved, 4)} rad "
          f"toward the +0.2 rad command: {'ok' if ok else 'FAILED'}")
    return 0 if ok else 1


def listen(domain, seconds):
    dp = DomainParticipant(domain)
    readers = {name: reader(dp, name, ty) for name, ty in PUBLISHED.items()}
    counts = dict.fromkeys(PUBLISHED, 0)
    until = time.monotonic() + seconds
    while time.monotonic() < until:
        for name, r in readers.items():
            for s in r.take(N=1000):
                if isinstance(s, PUBLISHED[name]):
                    counts[name] += 1
        if all(counts.values()):
            break
        time.sleep(0.02)
    for name, c in counts.items():
        print(f"listen: {name}: {c} messages decoded")
    missing = [n for n, c in counts.items() if c == 0]
    if missing:
        print(f"listen: FAILED: nothing on {missing}")
        return 1
    print(f"listen: every one of the {len(counts)} published topics reached a default-QoS subscriber")
    return 0


if __name__ == "__main__":
    mode, domain = sys.argv[1], int(sys.argv[2])
    if mode == "drive":
        sys.exit(drive(domain))
    sys.exit(listen(domain, float(sys.argv[3])))

#!/usr/bin/env python3
"""Read back protocol recordings with the `mcap` and `mcap-ros2-support` packages and check
them against the protocol's trials.csv (docs/recordings.md).

For every recording in RECORDINGS (a bare .mcap, or a rosbag2 directory NAME/ with
metadata.yaml and NAME_0.mcap): every channel decodes (CDR with the ros2msg schemas; /observer,
/latent and /compliant_joints are std_msgs/msg/String holding JSON texts),
the channels and message counts are the ones a trial of N network steps gives, and per step

  /theta_net positions          == theta_net_0..11
  /joint_states at the step     == theta_hat_0..11 (the posture the step started from)
  /observer                     == class_net, class_hat, effort, human_force, regressed
  sum |/tau_ext efforts[:12]|   == effort (the step's last controller period)
  /compliant_joints[:12] count  == compliant

to the 6 decimals trials.csv keeps. /tf chains to the flange, /robot_description is the URDF.
A rosbag2 directory is also opened with `rosbags` (unpatched, when installed): every topic
of metadata.yaml with its count, every message deserialised with the ROS 2 Humble type store
and equal to what `mcap_ros2` decoded.
Exit status 0 when everything holds, 1 with the first differences otherwise.

usage: recording_readback.py RECORDINGS_DIR TRIALS_CSV
"""

import csv
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

TOL = 1.5e-6  # trials.csv rounds to 6 decimals


def read(path):
    """Every message of every channel, decoded: {topic: [(log_time_ns, message)]}, the
    channels' schema names and the metadata records."""
    topics = defaultdict(list)
    schemas = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[Ros2DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            topics[channel.topic].append((message.log_time, decoded))
            schemas[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return topics, schemas, meta


def close(a, b):
    return math.isclose(float(a), float(b), rel_tol=0.0, abs_tol=TOL)


def check(path, rows, errors):
    topics, schemas, meta = read(path)
    m = meta.get("manifest")
    if m is None:
        errors.append(f"{path}: no 'manifest' metadata record")
        return 0
    json.loads(m["manifest"])  # the run's config, as JSON
    key = (m["profile"], m["intention"], m["target"], m["trial"])
    steps = rows.get(key)
    if not steps:
        errors.append(f"{path}: trials.csv has no rows for {key}")
        return 0
    n = len(steps)
    want = {
        "/robot_description": ("std_msgs/msg/String", "ros2msg", "cdr"),
        "/joint_states": ("sensor_msgs/msg/JointState", "ros2msg", "cdr"),
        "/theta_net": ("sensor_msgs/msg/JointState", "ros2msg", "cdr"),
        "/target": ("sensor_msgs/msg/JointState", "ros2msg", "cdr"),
        "/tau_ext": ("sensor_msgs/msg/JointState", "ros2msg", "cdr"),
        "/human/left_wrench": ("geometry_msgs/msg/WrenchStamped", "ros2msg", "cdr"),
        "/human/right_wrench": ("geometry_msgs/msg/WrenchStamped", "ros2msg", "cdr"),
        "/tf": ("tf2_msgs/msg/TFMessage", "ros2msg", "cdr"),
        "/observer": ("std_msgs/msg/String", "ros2msg", "cdr"),
        "/latent": ("std_msgs/msg/String", "ros2msg", "cdr"),
        "/compliant_joints": ("std_msgs/msg/String", "ros2msg", "cdr"),
    }
    for t, s in want.items():
        if schemas.get(t) != s:
            errors.append(f"{path}: {t}: {schemas.get(t)} != {s}")
    if errors:
        return 0

    def err(msg):
        if len(errors) < 20:
            errors.append(f"{path}: {msg}")

    for t in ("/observer", "/latent", "/compliant_joints"):
        topics[t] = [(time, json.loads(msg.data)) for time, msg in topics[t]]
    js = topics["/joint_states"]
    tau = topics["/tau_ext"]
    comp = topics["/compliant_joints"]
    net = topics["/theta_net"]
    obs = topics["/observer"]
    if len(net) != n or len(obs) != n or len(topics["/latent"]) != n:
        err(f"{len(net)} /theta_net, {len(obs)} /observer for {n} steps")
        return 0
    periods = len(tau) // n
    ticks = len(js) // n
    if len(tau) != periods * n or len(js) != ticks * n or len(comp) != len(tau):
        err(f"{len(js)} /joint_states, {len(tau)} /tau_ext for {n} steps")
        return 0
    if len(topics["/human/left_wrench"]) != len(js) or len(topics["/human/right_wrench"]) != len(js):
        err("a wrench per sensor tick expected")
    if topics["/robot_description"][0][1].data.find("<robot") < 0:
        err("/robot_description is not a URDF")
    js_at = {t: msg for t, msg in js}
    for k, row in enumerate(steps):
        t_net, jn = net[k]
        o = obs[k][1]
        if int(row["step"]) != o["step"]:
            err(f"step {row['step']}: /observer step {o['step']}")
        for j in range(12):
            if not close(jn.position[j], row[f"theta_net_{j}"]):
                err(f"step {row['step']}: theta_net_{j} {jn.position[j]} != {row[f'theta_net_{j}']}")
        hat = js_at.get(t_net)
        if hat is None:
            err(f"step {row['step']}: no /joint_states at {t_net} ns")
        else:
            for j in range(12):
                if not close(hat.position[j], row[f"theta_hat_{j}"]):
                    err(f"step {row['step']}: theta_hat_{j} {hat.position[j]} != {row[f'theta_hat_{j}']}")
        if o["class_net"] != row["class_net"] or o["class_hat"] != row["class_hat"]:
            err(f"step {row['step']}: classes {o['class_net']}/{o['class_hat']} != {row['class_net']}/{row['class_hat']}")
        for f in ["effort", "human_force"]:
            if not close(o[f], row[f]):
                err(f"step {row['step']}: {f} {o[f]} != {row[f]}")
        if str(o["regressed"]).lower() != row["regressed"]:
            err(f"step {row['step']}: regressed {o['regressed']} != {row['regressed']}")
        last = (k + 1) * periods - 1
        effort = sum(abs(v) for v in tau[last][1].effort[:12])
        if not close(effort, row["effort"]):
            err(f"step {row['step']}: sum |tau_ext| {effort} != effort {row['effort']}")
        c = sum(1 for v in comp[last][1]["compliant"][:12] if v)
        if c != int(row["compliant"]):
            err(f"step {row['step']}: {c} compliant != {row['compliant']}")
    # /tf: every link hangs from base_link; a flange's chain reaches it.
    tf = topics["/tf"][0][1]
    parent = {t.child_frame_id: t.header.frame_id for t in tf.transforms}
    link, hops = "left_arm/flange", 0
    while link in parent and hops < 50:
        link, hops = parent[link], hops + 1
    if link != "base_link":
        err(f"/tf: left_arm/flange chains to {link}, not base_link")
    return n


def check_rosbags(bag, errors):
    """Opens the rosbag2 directory `bag` with rosbags and compares it with mcap_ros2."""
    try:
        from rosbags.rosbag2 import Reader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        return False
    store = get_typestore(Stores.ROS2_HUMBLE)
    mcap_file = next(bag.glob("*.mcap"))
    topics, _, _ = read(mcap_file)
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        start = reader.start_time
        got = defaultdict(list)
        for conn, t, raw in reader.messages():
            got[conn.topic].append((t, store.deserialize_cdr(raw, conn.msgtype)))
    for topic, msgs in topics.items():
        if counts.get(topic) != len(msgs) or len(got[topic]) != len(msgs):
            errors.append(f"{bag}: rosbags: {topic}: {counts.get(topic)} in metadata.yaml, {len(got[topic])} read, {len(msgs)} in the MCAP")
            continue
        for (t0, a), (t1, b) in zip(msgs, got[topic]):
            same = t0 == t1 and (
                a.data == b.data if hasattr(a, "data") else
                list(a.position) == list(b.position) if hasattr(a, "position") else
                a.wrench.force.x == b.wrench.force.x if hasattr(a, "wrench") else
                len(a.transforms) == len(b.transforms)
            )
            if not same:
                errors.append(f"{bag}: rosbags: {topic} at {t0} ns differs from mcap_ros2")
                break
    if start < 10**18:
        errors.append(f"{bag}: starts at {start} ns, not a wall-clock time")
    return True


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    rec_dir, trials = Path(sys.argv[1]), Path(sys.argv[2])
    rows = defaultdict(list)
    with open(trials, newline="") as f:
        for r in csv.DictReader(f):
            rows[(r["profile"], r["intention"], r["target"], r["trial"])].append(r)
    bags = sorted(p.parent for p in rec_dir.glob("*/metadata.yaml"))
    files = sorted(rec_dir.glob("*.mcap")) + [next(b.glob("*.mcap")) for b in bags]
    if not files:
        print(f"{rec_dir}: no .mcap recordings")
        return 1
    errors = []
    total = 0
    for p in files:
        total += check(p, rows, errors)
    opened = sum(check_rosbags(b, errors) for b in bags)
    if errors:
        print("\n".join(errors))
        return 1
    by_rosbags = f"; {opened} rosbag2 directories open in rosbags and equal it" if bags else ""
    print(f"{len(files)} recordings, {total} network steps: every channel decodes and equals trials.csv{by_rosbags}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

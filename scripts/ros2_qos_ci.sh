#!/usr/bin/env bash
# CI step: the ROS 2 nodes against another DDS implementation with ROS 2's default QoS
# (docs/ros2.md, "QoS"; issue 26, section 2). A CycloneDDS peer (the `cyclonedds` wheel, in a
# venv of its own) first drives the simulated robot alone with default-QoS commands, which must
# move it, then subscribes with the default QoS to every topic of a lock-step trial over DDS,
# each of which must deliver. Fails too when a node logs an incompatible QoS. Builds xtask with
# the test profile, whose dependencies `cargo test --workspace` has already built.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$tmp"' EXIT
start=$(date +%s)

if ! python3 -m venv "$tmp/venv" 2>/dev/null; then
    apt-get install -y -qq python3-venv >/dev/null
    python3 -m venv "$tmp/venv"
fi
"$tmp/venv/bin/pip" install -q --disable-pip-version-check cyclonedds
py="$tmp/venv/bin/python"

cargo build -q --profile test -p xtask
target_dir=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
xtask="$target_dir/debug/xtask"

# 1. Default-QoS commands drive the simulated robot.
"$xtask" ros sim-robot --domain 74 --duration 25 --rtf 1 > "$tmp/sim.out" 2> "$tmp/sim.err" &
sim=$!
"$py" scripts/cyclone_peer.py drive 74
wait "$sim"
commands=$(sed -n 's/^ *commands: \([0-9]*\),/\1/p' "$tmp/sim.out")
echo "ros2_qos: the simulated robot applied ${commands:-0} default-QoS commands"
[ "${commands:-0}" -gt 0 ]

# 2. A default-QoS subscriber hears every topic of the three nodes.
"$py" scripts/cyclone_peer.py listen 75 600 > "$tmp/listen.out" &
peer=$!
sleep 2
"$xtask" ros trial --domain 75 --steps 40 > "$tmp/trial.out" 2> "$tmp/trial.err"
wait "$peer" || { cat "$tmp/listen.out"; exit 1; }
cat "$tmp/listen.out"
if grep -h 'incompatible QoS' "$tmp/sim.err" "$tmp/trial.err"; then
    echo "ros2_qos: a node logged an incompatible QoS"
    exit 1
fi
echo "ros2_qos: ok ($(( $(date +%s) - start )) s)"

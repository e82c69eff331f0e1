#!/usr/bin/env bash
# CI step: protocol recordings read back in Python (docs/recordings.md, "Checks").
#
# Trains the three profiles briefly, runs a short protocol (30 steps, trial 1 and the playback
# simulation of each pairing) recording two trials, then decodes every channel of the
# recordings with the `mcap` and `mcap-ros2-support` packages (in a venv of its own), runs it
# again writing rosbag2 directories (`--record-bag`, wall-clock start) that `rosbags` must open, and
# checks the values against the run's trials.csv. The models are barely trained: the check is
# of the recordings, not of the study. Builds xtask with the test profile, whose dependencies
# `cargo test --workspace` has already built. Leaves nothing behind (a temporary folder).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

if ! python3 -m venv "$tmp/venv" 2>/dev/null; then
    apt-get install -y -qq python3-venv >/dev/null
    python3 -m venv "$tmp/venv"
fi
"$tmp/venv/bin/pip" install -q mcap mcap-ros2-support rosbags

cargo build -q --profile test -p xtask
target_dir=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
xtask="$target_dir/debug/xtask"

"$xtask" train --all --epochs 200 --runs "$tmp/runs" > "$tmp/train.log"
printf 'trials = 1\nthreads = 2\n' > "$tmp/protocol.toml"
"$xtask" protocol --runs "$tmp/runs" --out "$tmp/protocol" --figures "$tmp/figures" \
    --config "$tmp/protocol.toml" --steps 30 \
    --record "$tmp/rec" --record-trials mod/BC:1,flex/CA:0 > "$tmp/protocol.log"
# The same trials as rosbag2 directories (issue 26), read with rosbags as well.
"$xtask" protocol --runs "$tmp/runs" --out "$tmp/protocol-bag" --figures "$tmp/figures" \
    --config "$tmp/protocol.toml" --steps 30 \
    --record "$tmp/rec" --record-bag --record-trials mod/BC:1,flex/CA:0 > "$tmp/protocol-bag.log"
cmp "$tmp/protocol/trials.csv" "$tmp/protocol-bag/trials.csv"
ls "$tmp/rec"
"$tmp/venv/bin/python" scripts/recording_readback.py "$tmp/rec" "$tmp/protocol/trials.csv"

#!/usr/bin/env bash
# CI step: the second robot end to end (issue 22 section 5, docs/robots.md): the Franka Panda
# (crates/torobo-model/robots/panda/panda.toml) through the command line on a small
# configuration: the data set checked against the description, training of the three profiles
# (200 epochs), generation, error regression (the simulation study, one seed, recorded), and
# the protocol on the Panda's plant and controller (one trial per pairing, 30 steps) with the
# simulated human holding panda_hand, trial mod/BC:1 recorded as MCAP. Checks that every output
# exists, that the protocol's recording reads back as the Panda's (`draw --robot` reads its
# /joint_states by the Panda's joint names and draws it from the Panda's /tf tree), runs the
# ROS 2 trial on the Panda (the three nodes over DDS, which must equal the trial in process) and
# kinesthetic teaching of the Panda's designed primitives, then prints one summary line. Builds xtask with the test profile, whose dependencies
# `cargo test --workspace` has already built. Leaves nothing behind (a temporary folder).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
t0=$(date +%s)

cargo build -q --profile test -p xtask
target_dir=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
xtask="$target_dir/debug/xtask"
robot=crates/torobo-model/robots/panda/panda.toml
data=datasets/panda-primitives
t1=$(date +%s)

# The committed data set is the generator's (make-primitives rewrites it identically).
"$xtask" make-primitives --robot "$robot" --out "$tmp/data" > /dev/null
diff -r "$data" "$tmp/data"

"$xtask" train --all --epochs 200 --robot "$robot" --dataset "$data" --runs "$tmp/runs" > "$tmp/train.log"
"$xtask" generate --model "$tmp/runs/train-mod/model.bin" --intention B --steps 20 --out "$tmp/gen.csv" > /dev/null
head -1 "$tmp/gen.csv" | grep -q '^panda_joint1,.*panda_joint7$'
test "$(wc -l < "$tmp/gen.csv")" -eq 21

"$xtask" simulate --robot "$robot" --runs "$tmp/runs" --dataset "$data" --out "$tmp/sim" \
    --seeds 1 --steps 20 --preroll 5 --record "$tmp/sim_rec" --record-trials mod/BA:0 > "$tmp/sim.log"
test -s "$tmp/sim/simulation.csv"

# The human's joint-space skill gains for the Panda's 7-joint arm are its description's
# ([human] in panda.toml).
cat > "$tmp/protocol.toml" <<'TOML'
trials = 1
threads = 2
TOML
"$xtask" protocol --robot "$robot" --runs "$tmp/runs" --dataset "$data" --out "$tmp/protocol" \
    --figures "$tmp/figures" --config "$tmp/protocol.toml" --steps 30 \
    --record "$tmp/rec" --record-trials mod/BC:1 > "$tmp/protocol.log"
grep -q 'over the 7 arm joints' "$tmp/protocol.log"
test -s "$tmp/protocol/trials.csv"
rec="$tmp/rec/mod_BC_1.mcap"
test -s "$rec"

# The recording is the Panda's: drawn on the Panda's tree (its /joint_states by the Panda's names).
"$xtask" draw --robot "$robot" --input "$rec" --no-gif --out "$tmp/draw" > "$tmp/draw.log"
test -s "$tmp/draw.png"
# Without --robot, draw takes the robot from the recording's /robot_description.
"$xtask" draw --input "$rec" --no-gif --out "$tmp/draw_own" > "$tmp/draw_own.log"
test -s "$tmp/draw_own.png"

# The ROS 2 trial on the Panda: the three nodes over DDS equal the same trial in process.
"$xtask" ros trial --robot "$robot" --config "$tmp/protocol.toml" --dataset "$data" \
    --model "$tmp/runs/train-mod/model.bin" --steps 20 --domain 78 > "$tmp/ros.log"
grep -q 'classes equal: theta_net 20/20, theta_hat 20/20' "$tmp/ros.log"
grep -q 'max |d theta_net| 0e0 rad, max |d E_t| 0e0 N m' "$tmp/ros.log"

# Kinesthetic teaching on the Panda (the demonstrator's joint gains for the 7-joint arm: the
# description's [demonstrator]).
cat > "$tmp/teach.toml" <<'TOML'
steps = 8
lead_in_s = 0.5
TOML
"$xtask" teach --robot "$robot" --designed "$data" --config "$tmp/teach.toml" --out "$tmp/taught" > "$tmp/teach.log"
head -1 "$tmp/taught/A.csv" | grep -q '^panda_joint1,.*panda_joint7$'

# Fig. 7's control demo on the Panda's elbow (joint 4), from its home posture.
"$xtask" control-demo --robot "$robot" --joint panda_joint4 --out "$tmp/demo" > "$tmp/demo.log"
test -s "$tmp/demo/fig7_incongruent.csv"
grep -q 'panda_joint4 angle' "$tmp/demo/fig7_congruent.svg"
t2=$(date +%s)

trials=$(tail -n +2 "$tmp/protocol/trials.csv" | cut -d, -f1-4 | sort -u | wc -l)
loss=$(sed -n 's/^mod: .*loss \([^,]*\),.*/\1/p' "$tmp/train.log")
effort=$(sed -n 's/^| grand mean | | \([0-9.]*\) .*| \([0-9.]*\) .*| \([0-9.]*\) .*/\1 \2 \3/p' "$tmp/protocol.log")
echo "panda e2e ok: train 3x200 epochs (mod loss $loss), generate 20 steps, simulate 1 seed," \
    "protocol $trials trials incl. playback (E_t rigid/mod/flex $effort N m), $(du -k "$rec" | cut -f1) KiB MCAP" \
    "drawn, a ROS 2 trial equal to the in-process one, 3 taught primitives; $((t2 - t1)) s run, $((t1 - t0)) s build"

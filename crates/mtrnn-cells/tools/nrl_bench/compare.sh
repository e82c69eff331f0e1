#!/usr/bin/env bash
# NRL and this project side by side, alternated, two rounds (README.md here). Needs $WORK from
# build.sh (NRL's builds and the driver) and data.py's output in $WORK/data; builds the
# project's thread-CPU examples (profile bench-quick) and prints every run's line.
set -euo pipefail
WORK=${WORK:?set WORK to the directory of build.sh}
root=$(cd "$(dirname "$0")/../../../.." && pwd)
cd "$root"
cargo build -q --profile bench-quick -p mtrnn-cells --example epoch_cpu --example er_cpu
ex=target/bench-quick/examples
props=$WORK/data/props.d
[ -f "$WORK/data/model/epoch.d" ] || (cd "$WORK" && "$WORK/build_o3/NRL_SA" "$props" train >/dev/null)
obs=$WORK/data/dataset/primitive_1_0.csv
for round in 1 2; do
  echo "== round $round"
  for b in o3 nat; do
    "$WORK/driver/nrl_time_$b" train "$props" 300 | grep 'thread-cpu' | sed "s/^/NRL $b /"
  done
  "$ex/epoch_cpu" 1500 nrl | sed 's/^/project nrl: /'
  "$ex/epoch_cpu" 1500 paper | sed 's/^/project paper: /'
  for b in o3 nat; do
    "$WORK/driver/nrl_time_$b" er "$props" 20 28 300 1 1e-5 1e-5 "$obs" | grep 'thread-cpu' | sed "s/^/NRL $b /"
  done
  "$ex/er_cpu" 1000 model nrl | sed 's/^/project nrl model pass: /'
  "$ex/er_cpu" 1000 spec paper | sed 's/^/project paper spec pass: /'
done

#!/usr/bin/env bash
# CI step (issue 12): a real Slurm run of a tiny grid. Installs slurm-wlm and munge when missing,
# starts a single-node cluster on loopback (local-cluster.sh), submits a 4-task array of
# docs/configs/sweep-tiny.toml through submit.sh with its dependent merge job, waits, checks that
# every job finished and that the merged tables equal, byte for byte, those of the same grid run
# unsharded with `sweep run` in one process. The daemons are stopped on every exit (trap).
# Needs root. Run from anywhere; uses the test profile's build (shared with `cargo test`).
set -euo pipefail
cd "$(dirname "$0")/../.."
t0=$(date +%s)
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq slurm-wlm munge >/dev/null 2>&1 ||
        { apt-get update -qq && apt-get install -y -qq slurm-wlm munge >/dev/null; }
fi
work=$(mktemp -d /tmp/pvrnn-slurm-ci.XXXXXX)
export SLURM_LOCAL_DIR=$work/cluster
cleanup() {
    scripts/slurm/local-cluster.sh stop || true
    rm -rf "$work"
}
trap cleanup EXIT
scripts/slurm/local-cluster.sh start
export SLURM_CONF=$SLURM_LOCAL_DIR/slurm.conf
grid=docs/configs/sweep-tiny.toml

# the array: 4 tasks of 1 CPU each (2 run at a time on 2 cores), then the merge job
# (SWEEP_CI_XTASK=BIN tests a prebuilt binary instead of building with the test profile)
build=(--profile test)
[[ -n ${SWEEP_CI_XTASK:-} ]] && build=(--xtask "$SWEEP_CI_XTASK")
scripts/slurm/submit.sh --grid "$grid" --out "$work/sharded" --tasks 4 "${build[@]}" --wait \
    -- --cpus-per-task=1 --mem-per-cpu=400M --time=00:10:00
tail -n 3 "$work"/sharded/slurm/*.out
for f in "$work"/sharded/slurm/pvrnn-sweep-merge-*.out; do
    grep -q "8 of 8 jobs merged" "$f" || { cat "$f"; echo "ci.sh: the merge did not see 8 of 8 jobs" >&2; exit 1; }
done
"$work/sharded/bin/xtask" sweep status "$work/sharded"
"$work/sharded/bin/xtask" sweep merge "$work/sharded" --strict >/dev/null

# the same grid unsharded, in one process
"$work/sharded/bin/xtask" sweep run --grid "$grid" --out "$work/single" --no-summary >/dev/null
"$work/sharded/bin/xtask" sweep merge "$work/single" --strict >/dev/null
for f in results.csv summary.csv summary.md missing.csv; do
    cmp "$work/sharded/merged/$f" "$work/single/merged/$f" ||
        { echo "ci.sh: merged/$f differs between the Slurm array and the unsharded run" >&2; exit 1; }
done
rows=$(($(wc -l <"$work/single/merged/results.csv") - 1))
echo "slurm CI: 4-task array + merge of $grid: 8 of 8 jobs, $rows result rows, identical to the unsharded run; $(($(date +%s) - t0)) s"

#!/usr/bin/env bash
# Submit a sweep to Slurm: build xtask once, submit a job array of N tasks (each one shard of
# the grid, scripts/slurm/sweep.sbatch) and a merge job that runs after the array, whatever its
# outcome (--dependency=afterany).
#
#   scripts/slurm/submit.sh --grid GRID --out DIR --tasks N [--wait] [--profile P] [-- SBATCH_ARGS...]
#
#   --grid GRID   the grid file (docs/sweeps.md)
#   --out DIR     the sweep's output directory, on a file system every node sees
#   --tasks N     array tasks = shards (a task runs about (trainings / N) trainings)
#   --wait        return when the merge job has finished, with its exit code (tests, CI)
#   --profile P   cargo profile to build and run (default release; `test` reuses the build of
#                 `cargo test`, faster to build, slower to run)
#   --xtask BIN   use this xtask binary instead of building one (e.g. built elsewhere)
#   -- ARGS       passed to both sbatch calls, e.g. -- --partition=short --cpus-per-task=4
#
# Run from the repository root (the grid's relative paths, e.g. the data set, are relative to
# the working directory, which Slurm keeps). The binary is copied to DIR/bin/xtask so a later
# rebuild does not change a running sweep. Prints the array and merge job ids.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
grid= out= tasks= wait=0 profile=release bin= extra=()
while (($#)); do
    case $1 in
        --grid) grid=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --tasks) tasks=$2; shift 2 ;;
        --wait) wait=1; shift ;;
        --profile) profile=$2; shift 2 ;;
        --xtask) bin=$2; shift 2 ;;
        --) shift; extra=("$@"); break ;;
        *) echo "submit.sh: unknown argument '$1' (see the header of $0)" >&2; exit 2 ;;
    esac
done
[[ -n $grid && -n $out && -n $tasks ]] || { echo "submit.sh: --grid, --out and --tasks are required" >&2; exit 2; }
[[ -f $grid ]] || { echo "submit.sh: $grid: no such grid file" >&2; exit 2; }
[[ $tasks =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: --tasks $tasks: expected a positive integer" >&2; exit 2; }
command -v sbatch >/dev/null || { echo "submit.sh: sbatch not found (no Slurm client here)" >&2; exit 2; }

if [[ -z $bin ]]; then
    cargo build --profile "$profile" -p xtask
    case $profile in dev | test) dir=debug ;; bench) dir=release ;; *) dir=$profile ;; esac
    bin=${CARGO_TARGET_DIR:-target}/$dir/xtask
fi
[[ -x $bin ]] || { echo "submit.sh: $bin: not an executable" >&2; exit 2; }
mkdir -p "$out/bin" "$out/slurm"
cp "$bin" "$out/bin/xtask.tmp" && mv "$out/bin/xtask.tmp" "$out/bin/xtask"
grid_abs=$(cd "$(dirname "$grid")" && pwd)/$(basename "$grid")
out_abs=$(cd "$out" && pwd)
# check the grid before anything is queued (errors name the file and key)
"$out_abs/bin/xtask" sweep run --grid "$grid_abs" --out "$out_abs" --shard "0/$tasks" --dry-run >/dev/null

export SWEEP_XTASK=$out_abs/bin/xtask SWEEP_GRID=$grid_abs SWEEP_OUT=$out_abs
array=$(sbatch --parsable --array="0-$((tasks - 1))" --export=ALL \
    --output="$out_abs/slurm/%x-%A_%a.out" "${extra[@]}" "$here/sweep.sbatch")
array=${array%%;*}
merge_args=(--parsable --job-name=pvrnn-sweep-merge --dependency="afterany:$array" --export=ALL
    --cpus-per-task=1 --output="$out_abs/slurm/%x-%j.out" "${extra[@]}")
((wait)) && merge_args+=(--wait)
echo "array job $array: $tasks tasks of $grid -> $out_abs"
merge=$(sbatch "${merge_args[@]}" --wrap "\"$SWEEP_XTASK\" sweep merge \"$SWEEP_OUT\"") || {
    rc=$?; echo "merge job failed (exit $rc); see $out_abs/slurm/" >&2; exit $rc; }
echo "merge job ${merge%%;*} (after the array, afterany)"

#!/usr/bin/env bash
# One task of a sweep's Slurm job array: task I of N runs shard I/N of the grid
# (`cargo xtask sweep run --shard I/N`). Submitted by scripts/slurm/submit.sh, which sets
#   SWEEP_XTASK  the xtask binary (built once, copied into the output directory)
#   SWEEP_GRID   the grid file
#   SWEEP_OUT    the sweep's output directory (shared by all tasks)
# and --array=0-(N-1). Resources below are defaults; submit.sh's extra arguments override them
# (docs/sweeps.md: measured memory and time per job). --requeue is safe: jobs are idempotent,
# a requeued task skips what is done and resumes interrupted trainings from their checkpoints.
#SBATCH --job-name=pvrnn-sweep
#SBATCH --cpus-per-task=2
#SBATCH --mem-per-cpu=512M
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
: "${SWEEP_XTASK:?set by submit.sh}" "${SWEEP_GRID:?set by submit.sh}" "${SWEEP_OUT:?set by submit.sh}"
: "${SLURM_ARRAY_TASK_ID:?not an array task (submit with --array=0-(N-1))}"
N=${SLURM_ARRAY_TASK_COUNT:?}
echo "task $SLURM_ARRAY_TASK_ID/$N of array job ${SLURM_ARRAY_JOB_ID:-?} on $(hostname), ${SLURM_CPUS_PER_TASK:-?} CPUs, restart ${SLURM_RESTART_COUNT:-0}"
# --jobs defaults to SLURM_CPUS_PER_TASK; the dependent merge job summarises once
exec "$SWEEP_XTASK" sweep run --grid "$SWEEP_GRID" --out "$SWEEP_OUT" \
    --shard "$SLURM_ARRAY_TASK_ID/$N" --no-summary

#!/usr/bin/env bash
# One shard of a `monitor sweep` campaign per Slurm array task.
#
#   sbatch --array=0-7 deploy/slurm/sweep-array.sbatch OUT_ROOT [monitor sweep options...]
#   sbatch --dependency=afterok:<job id> deploy/slurm/merge.sbatch OUT_ROOT
#
# Task k of an array of N runs `monitor sweep --shard k/N --out OUT_ROOT/shard-k --resume`
# with the options given: every task must get the same options (the campaign), and the
# array's size is the number of shards. `--resume` makes a requeued or restarted task carry
# on from its last finished run (its rows.jsonl) instead of starting over. Each task uses the
# CPUs Slurm gives it (--cpus-per-task) for its in-process runs, and re-runs its part of the
# lockstep check sample through plant-proc and controller-proc, which must sit next to
# `monitor` (a built workspace: target/release/). Set MONITOR to its path if it is not on PATH.
#
#SBATCH --job-name=pendulum-sweep
#SBATCH --cpus-per-task=2
#SBATCH --output=pendulum-sweep-%A_%a.out
#SBATCH --requeue
set -euo pipefail

if [ $# -lt 1 ]; then
  echo "usage: sbatch --array=0-(N-1) $0 OUT_ROOT [monitor sweep options...]" >&2
  exit 2
fi
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ] || [ -z "${SLURM_ARRAY_TASK_COUNT:-}" ]; then
  echo "$0: not an array task: submit it with sbatch --array=0-(N-1)" >&2
  exit 2
fi
out_root=$1
shift
monitor=${MONITOR:-monitor}
# Shards count from 0 whatever the array's first index is.
shard=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
shards=$SLURM_ARRAY_TASK_COUNT
mkdir -p "$out_root"
echo "pendulum-sweep: shard $shard/$shards on $(hostname) with ${SLURM_CPUS_PER_TASK:-all} CPUs"
exec "$monitor" sweep --shard "$shard/$shards" --out "$out_root/shard-$shard" --resume \
  --jobs "${SLURM_CPUS_PER_TASK:-0}" --quiet "$@"

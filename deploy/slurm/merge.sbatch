#!/usr/bin/env bash
# Merges the shards of deploy/slurm/sweep-array.sbatch into OUT_ROOT/merged: the files one
# unsharded `monitor sweep` would write, byte for byte.
#
#   jid=$(sbatch --parsable --array=0-7 deploy/slurm/sweep-array.sbatch OUT_ROOT <options>)
#   sbatch --dependency=afterok:$jid deploy/slurm/merge.sbatch OUT_ROOT
#
#SBATCH --job-name=pendulum-sweep-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=pendulum-sweep-merge-%j.out
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "usage: sbatch $0 OUT_ROOT" >&2
  exit 2
fi
out_root=$1
monitor=${MONITOR:-monitor}
exec "$monitor" merge "$out_root"/shard-* --out "$out_root/merged"

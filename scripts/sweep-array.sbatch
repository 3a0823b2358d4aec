#!/bin/bash
# One shard of a `tuner sweep` per Slurm array task; docs/SWEEPS.md shows the whole job.
#
#   jid=$(sbatch --parsable --array=1-16 scripts/sweep-array.sbatch \
#           --runs 100000 --compare --uncertainty 20 --delay-ms 3)
#   sbatch --dependency=afterok:$jid --job-name=clmr-merge \
#          --wrap "tuner sweep merge sweep-$jid/shard-* --out sweep-$jid/merged"
#
# Every argument goes to `tuner sweep` unchanged. Task K of an array of N writes
# $SWEEP_DIR/shard-K (default sweep-<array job id>); the array must be numbered 1..N.
# TUNER names the binary (default: `tuner` on PATH).
#SBATCH --job-name=clmr-sweep
#SBATCH --cpus-per-task=8
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=sweep-%A_%a.log
set -euo pipefail

: "${SLURM_ARRAY_TASK_ID:?run this as an array job: sbatch --array=1-N $0 ...}"
: "${SLURM_ARRAY_TASK_COUNT:?run this as an array job: sbatch --array=1-N $0 ...}"
k=$SLURM_ARRAY_TASK_ID
n=$SLURM_ARRAY_TASK_COUNT
if [ "${SLURM_ARRAY_TASK_MIN:-1}" != 1 ] || [ "${SLURM_ARRAY_TASK_MAX:-$n}" != "$n" ]; then
    echo "the array must be numbered 1..N (got ${SLURM_ARRAY_TASK_MIN:-?}..${SLURM_ARRAY_TASK_MAX:-?})" >&2
    exit 2
fi
dir=${SWEEP_DIR:-sweep-${SLURM_ARRAY_JOB_ID:-local}}
mkdir -p "$dir"
exec "${TUNER:-tuner}" sweep "$@" \
    --shard "$k/$n" \
    --threads "${SLURM_CPUS_PER_TASK:-0}" \
    --no-plots \
    --out "$dir/shard-$k"

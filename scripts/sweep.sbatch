#!/bin/bash
# A scene folder too big for one machine, on Slurm: one array task per shard. drape reads the shard from
# SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT (and SLURM_ARRAY_TASK_MIN), so no --shard is needed.
#
#   jobid=$(sbatch --parsable --array=1-8 scripts/sweep.sbatch scenes)
#   sbatch --dependency=afterany:$jobid --wrap "drape report sweep"     # one report over all shards
#   drape serve sweep                                                   # then open the printed address
#
#SBATCH --job-name=drape-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=02:00:00
#SBATCH --output=sweep-%A_%a.log
set -euo pipefail
scenes=${1:-scenes}
# Each task writes its own folder; the exit code is the shard's (3 if one of its scenes diverged, ...).
drape run --all "$scenes" --out-dir "sweep/shard-$SLURM_ARRAY_TASK_ID" --threads "${SLURM_CPUS_PER_TASK:-2}" --quiet

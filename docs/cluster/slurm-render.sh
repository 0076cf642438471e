#!/bin/bash
# A render in 8 shards as a Slurm job array, merged when all are done:
#
#     job=$(sbatch --parsable docs/cluster/slurm-render.sh scene.xml 4096)
#     sbatch --dependency=afterok:$job --wrap "roulette merge parts/part-*.rpart -o image.exr"
#
# Each task renders its shard of the sample indices to parts/part-I.rpart, which is also its
# checkpoint: every 5 minutes, and when Slurm signals the end of the time limit
# (--signal=B:TERM@120 sends SIGTERM to this script, which `exec` made roulette). A task that
# is requeued (--requeue, or resubmitted by hand) continues its part with --resume.
#SBATCH --job-name=roulette
#SBATCH --array=0-7
#SBATCH --cpus-per-task=8
#SBATCH --time=04:00:00
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
set -euo pipefail
scene=${1:?scene file}
spp=${2:-1024}
shards=${SLURM_ARRAY_TASK_COUNT:-8}
mkdir -p parts
part=parts/part-${SLURM_ARRAY_TASK_ID}.rpart
if [ -f "$part" ]; then
    exec roulette render --resume "$part" --threads "${SLURM_CPUS_PER_TASK:-1}" --checkpoint-every 300 --quiet
fi
exec roulette render "$scene" --spp "$spp" --shard "${SLURM_ARRAY_TASK_ID}/${shards}" -o "$part" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --checkpoint-every 300 --quiet

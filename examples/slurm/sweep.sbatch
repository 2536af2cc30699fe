#!/bin/bash
# A design sweep as a Slurm job array: task i runs shard i+1 of N into a
# folder of its own; a preempted or failed task can simply be resubmitted
# (finished designs are skipped). Then merge the folders:
#
#   sbatch --array=0-9 examples/slurm/sweep.sbatch sweeps/pt_length_mass.toml sweep-pt
#   # when all tasks are done:
#   quadtail sweep-merge sweep-pt/shard-* --out sweep-pt/all
#   # → sweep-pt/all/results.csv, one row per design, sorted by id
#
# The shard contract: shard K/N runs the designs whose index in the space's
# canonical order is ≡ K−1 (mod N); the rows of the N shards together are
# exactly the unsharded sweep's, byte for byte after sorting by id.
#SBATCH --job-name=quadtail-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=%x-%A_%a.out
#SBATCH --requeue
set -euo pipefail

SPACE=${1:?usage: sbatch --array=0-(N-1) sweep.sbatch SPACE.toml OUTDIR}
OUT=${2:?usage: sbatch --array=0-(N-1) sweep.sbatch SPACE.toml OUTDIR}
K=$((SLURM_ARRAY_TASK_ID + 1))
N=$SLURM_ARRAY_TASK_COUNT

# one shard per task, its designs in parallel on the task's cores
quadtail sweep "$SPACE" --out "$OUT/shard-$K-of-$N" \
    --shard "$K/$N" --jobs "${SLURM_CPUS_PER_TASK:-1}"

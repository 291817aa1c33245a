#!/usr/bin/env bash
# A fleet batch as a Slurm array: task K of N runs the manifest's drives at positions i with
# i mod N = K (`birdseye batch --shard auto`), each into $OUT/<id>/. Resubmitting is safe:
# complete drives are skipped, cut-short ones redone from scratch.
#
#   sbatch --array=0-15%4 --export=ALL,MANIFEST=/data/drives.jsonl,OUT=/data/out,SHARDS=16 \
#          deploy/slurm/birdseye-batch.sbatch [run's options, e.g. --frames 900 --overlays]
#   birdseye merge /data/out --manifest /data/drives.jsonl -o fleet.json
#
# SHARDS is the total number of shards (the N of --array=0-(N-1)); it is given explicitly so a
# resubmission of only some of them (`--array=3,7` as `birdseye merge` lists them) keeps the
# same split.
#
# CPU-only clusters: as is (the pixel stages run on the CPU twins, one task a core or more).
# GPU clusters: one GPU per task, make the two lines below #SBATCH lines (drop one #):
##SBATCH --gres=gpu:1
##SBATCH --export=ALL,BIRDSEYE_BACKEND=gpu
#
#SBATCH --job-name=birdseye-batch
#SBATCH --array=0-15%4
#SBATCH --cpus-per-task=1
#SBATCH --mem-per-cpu=2G
#SBATCH --time=04:00:00
#SBATCH --output=birdseye-batch-%A_%a.out
#SBATCH --requeue
set -euo pipefail
: "${MANIFEST:?set MANIFEST (sbatch --export=ALL,MANIFEST=drives.jsonl,OUT=out/,SHARDS=N)}"
: "${OUT:?set OUT, the output folder shared by every task}"
: "${SHARDS:?set SHARDS, the total number of shards (N of --array=0-(N-1))}"
BIRDSEYE="${BIRDSEYE:-birdseye}"
echo "birdseye batch: array task ${SLURM_ARRAY_TASK_ID:-?} of job ${SLURM_ARRAY_JOB_ID:-?} on $(hostname)"
exec "$BIRDSEYE" batch --manifest "$MANIFEST" --out "$OUT" --shard auto --shard-count "$SHARDS" "$@"

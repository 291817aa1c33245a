#!/usr/bin/env bash
# CI on a real Slurm (issue 13): starts a single-node cluster (.ci/slurm/start.sh), runs
# deploy/slurm/birdseye-batch.sbatch as an array of 1, 2 and 4 tasks over a manifest of short
# drives (three synthetic drives from `birdseye synth`, the Udacity test images as a folder,
# the real dash-cam clip, one corrupt video) and checks:
#   - every good drive's results.jsonl equals, byte for byte, a plain `birdseye run` of it;
#   - the corrupt drive, and only it, is failed (in the merged summary and in Slurm's task
#     states), nothing is missing;
#   - one task cancelled half-way (scancel) and the array resubmitted: the same outputs as the
#     uninterrupted run, complete drives not redone, no partial folder left.
# Prints the time from submit to merged summary for each array size. Tears the cluster down on
# exit. A missing Slurm is a failure. Uses the debug binary `cargo test` built.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo="$(pwd)"
B="${BIRDSEYE:-$repo/target/debug/birdseye}"
[ -x "$B" ] || { echo "slurm check: $B missing (run cargo test --all-targets first)" >&2; exit 1; }
data="$repo/../shared/data"
[ -d "$data/udacity_advanced_lane_lines/test_images" ] && [ -f "$data/udacity_lane_lines_p1/solidWhiteRight.mp4" ] ||
  { echo "slurm check: ../shared/data (udacity test images, solidWhiteRight.mp4) missing" >&2; exit 1; }
data="$(cd "$data" && pwd)"
TIMEOUT_S="${SLURM_CHECK_TIMEOUT_S:-240}"

work="$(mktemp -d /tmp/birdseye-slurm-check.XXXXXX)"
chmod 755 "$work"
cleanup() {
  local rc=$?
  "$repo/.ci/slurm/stop.sh" || true
  if [ $rc -eq 0 ]; then rm -rf "$work"; else echo "slurm check: FAILED, files kept in $work" >&2; fi
  exit $rc
}
trap cleanup EXIT
fail() { echo "slurm check: FAIL: $*" >&2; exit 1; }

"$repo/.ci/slurm/start.sh"

# The drives: short, small, so the whole check stays within a few minutes on two cores.
cd "$work"
synth=(--width 320 --height 180 --focal 250 --frames 4 --supersample 1)
"$B" synth --out syn-straight "${synth[@]}" --noise 2 >/dev/null
"$B" synth --out syn-curve "${synth[@]}" --curvature 0.003 --noise 4 >/dev/null
"$B" synth --out syn-pan "${synth[@]}" --pan-deg 2 --roll-deg 1 --vehicle-distance 15 >/dev/null
"$B" homography --src 585,455 705,455 1130,720 190,720 --dst 40,0 120,0 120,400 40,400 -o udacity_H.json >/dev/null
"$B" homography --src 430,340 551,340 855,530 170,530 --dst 40,0 120,0 120,400 40,400 -o p1_H.json >/dev/null
# Corrupt: an .mp4 that is not a video (ffmpeg finds no stream in it).
head -c 65536 /dev/zero | tr '\0' x > corrupt.mp4
cat > drives.jsonl <<JSONL
{"id": "syn-straight", "input": "syn-straight", "camera": "syn-straight/camera.json"}
{"id": "udacity-test-images", "input": "$data/udacity_advanced_lane_lines/test_images", "homography": "udacity_H.json"}
{"id": "syn-curve", "input": ["syn-curve"], "camera": "syn-curve/camera.json"}
{"id": "corrupt-video", "input": "corrupt.mp4", "homography": "p1_H.json"}
{"id": "solid-white-right", "input": "$data/udacity_lane_lines_p1/solidWhiteRight.mp4", "homography": "p1_H.json"}
{"id": "syn-pan", "input": "syn-pan", "camera": "syn-pan/camera.json"}
JSONL
good=(syn-straight udacity-test-images syn-curve solid-white-right syn-pan)
# At most 12 frames a drive: the synthetic drives have 4, the test images 8, the clip gives 12
# (long enough to be cancelled in the middle).
options=(--size 160x400 --metres-per-pixel 0.04625,0.075 --frames 12 --backend cpu)

# The reference: a plain `run` of each good drive, with the paths the batch resolves.
declare -A args=(
  [syn-straight]="--input $work/syn-straight --camera $work/syn-straight/camera.json"
  [udacity-test-images]="--input $data/udacity_advanced_lane_lines/test_images --homography $work/udacity_H.json"
  [syn-curve]="--input $work/syn-curve --camera $work/syn-curve/camera.json"
  [solid-white-right]="--input $data/udacity_lane_lines_p1/solidWhiteRight.mp4 --homography $work/p1_H.json"
  [syn-pan]="--input $work/syn-pan --camera $work/syn-pan/camera.json"
)
mkdir -p ref
for id in "${good[@]}"; do
  # shellcheck disable=SC2086
  "$B" run ${args[$id]} "${options[@]}" --quiet --results "ref/$id.jsonl" >/dev/null 2>"ref/$id.log" ||
    fail "plain run of $id failed: $(tail -n 3 "ref/$id.log")"
  [ -s "ref/$id.jsonl" ] || fail "plain run of $id wrote no records"
done

# Submits the array of $1 tasks into $2 (with $3: more variables); prints the job id.
submit() {
  sbatch --parsable --array="0-$(($1 - 1))" --chdir="$work" --output="$work/slurm-%A_%a.out" \
    --export="ALL,MANIFEST=$work/drives.jsonl,OUT=$2,SHARDS=$1,BIRDSEYE=$B${3:+,$3}" \
    "$repo/deploy/slurm/birdseye-batch.sbatch" "${options[@]}"
}
# Waits until no task of job $1 is pending or running.
wait_job() {
  local deadline=$((SECONDS + TIMEOUT_S))
  while [ -n "$(squeue -h -j "$1" -o %i 2>/dev/null)" ]; do
    [ $SECONDS -lt $deadline ] || { squeue; fail "job $1 still running after $TIMEOUT_S s"; }
    sleep 0.5
  done
}
# Task states of job $1: "<task> <state> <exit code>" per line, sorted by task.
task_states() {
  scontrol show job -o "$1" | sed -n 's/.*ArrayTaskId=\([0-9]*\) .*JobState=\([A-Z_]*\) .*ExitCode=\([0-9:]*\).*/\1 \2 \3/p' | sort -n
}
# The shard of drive $1 among $2 shards (manifest position mod N).
shard_of() {
  local pos
  pos=$(grep -n "\"id\": \"$1\"" "$work/drives.jsonl" | cut -d: -f1)
  echo $(((pos - 1) % $2))
}
# Checks the merged summary $1 and the outputs in $2 against the reference.
check_outputs() {
  # (grep, not a JSON tool: the CI image has none; merge writes one field a line)
  local f="$1"
  for want in '"drives_total": 6,' '"done": 5,' '"failed": 1,' '"missing": 0,' '"frames_ok": 32,'; do
    grep -qF "  $want" "$f" || fail "merged summary $f lacks $want"
  done
  [ "$(grep -c '"status": "done"' "$f")" = 5 ] || fail "merged summary $f: not 5 drives done"
  # The failed drive in drives, failures and incomplete, and nothing else there.
  [ "$(grep -c '"id": "corrupt-video"' "$f")" = 3 ] || fail "merged summary $f does not report corrupt-video"
  [ "$(grep -c '"status": "failed"' "$f")" = 2 ] || fail "merged summary $f: more than one drive failed"
  for id in "${good[@]}"; do
    cmp -s "ref/$id.jsonl" "$2/$id/results.jsonl" || fail "$2/$id/results.jsonl differs from a plain run"
    [ -f "$2/$id/complete.json" ] || fail "$2/$id has no complete.json"
  done
  [ -f "$2/corrupt-video/failed.json" ] || fail "$2/corrupt-video has no failed.json"
  [ -z "$(find "$2" -maxdepth 1 -name '.*.partial-*')" ] || fail "partial folders left in $2"
}

timings=()
for n in 1 2 4; do
  out="$work/out-$n"
  t0=$(date +%s%N)
  job=$(submit "$n" "$out")
  wait_job "$job"
  "$B" merge "$out" --manifest "$work/drives.jsonl" -o "$work/fleet-$n.json" >/dev/null
  t1=$(date +%s%N)
  ms=$(((t1 - t0) / 1000000))
  busy=$(grep -o '"seconds": [0-9.]*' "$work/fleet-$n.json" | cut -d' ' -f2 | sort -g | tail -n 1)
  timings+=("$n task(s): $((ms / 1000)).$(printf %03d $((ms % 1000))) s from submit to merged summary (longest task's own drives: ${busy%.*}.$(cut -c1-2 <<<"${busy#*.}") s)")
  check_outputs "$work/fleet-$n.json" "$out"
  bad=$(shard_of corrupt-video "$n")
  expected=$(for k in $(seq 0 $((n - 1))); do
    if [ "$k" = "$bad" ]; then echo "$k FAILED 1:0"; else echo "$k COMPLETED 0:0"; fi
  done)
  [ "$(task_states "$job")" = "$expected" ] ||
    fail "task states of $n-task job: $(task_states "$job" | tr '\n' ';') (expected only task $bad failed)"

  # Interrupted: cancel the task running the video half-way (6 of its 12 records written; the
  # task holds there, BIRDSEYE_BATCH_PAUSE, so the cancel cannot come after the drive's end),
  # let the others finish, resubmit the whole array.
  out2="$work/out-$n-cancelled"
  job=$(submit "$n" "$out2" "BIRDSEYE_BATCH_PAUSE=frame-6:solid-white-right:60000")
  victim=$(shard_of solid-white-right "$n")
  deadline=$((SECONDS + TIMEOUT_S))
  records() { cat "$out2"/.solid-white-right.partial-*/results.jsonl 2>/dev/null | wc -l; }
  until [ "$(records)" -ge 6 ]; do
    [ $SECONDS -lt $deadline ] || fail "the video drive never started in $out2"
    sleep 0.05
  done
  scancel "${job}_${victim}"
  wait_job "$job"
  state=$(task_states "$job" | awk -v k="$victim" '$1 == k {print $2}')
  [ "$state" = CANCELLED ] || fail "cancelled task $victim ended $state"
  [ ! -e "$out2/solid-white-right/complete.json" ] || fail "the cancelled drive looks complete"
  before=$(cd "$out2" && for d in */complete.json; do stat -c '%n %i %Y' "$d"; done)
  job=$(submit "$n" "$out2")
  wait_job "$job"
  after=$(cd "$out2" && for d in */complete.json; do stat -c '%n %i %Y' "$d"; done)
  while read -r line; do
    [ -z "$line" ] || grep -qxF "$line" <<<"$after" || fail "a complete drive was redone: $line"
  done <<<"$before"
  "$B" merge "$out2" --manifest "$work/drives.jsonl" -o "$work/fleet-$n-cancelled.json" >/dev/null
  check_outputs "$work/fleet-$n-cancelled.json" "$out2"
  for id in "${good[@]}"; do
    cmp -s "$out/$id/results.jsonl" "$out2/$id/results.jsonl" || fail "$id differs after cancel + resubmit"
    cmp -s "$out/$id/complete.json" "$out2/$id/complete.json" || fail "$id marker differs after resubmit"
  done
  echo "slurm check: $n task(s): outputs equal plain runs, corrupt drive failed alone, cancel + resubmit gives the same outputs"
done
printf 'slurm check: %s\n' "${timings[@]}"
echo "slurm check: passed"

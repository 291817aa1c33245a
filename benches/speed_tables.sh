#!/bin/sh
# The README's speed tables in one command, from the repository root, on an idle machine:
#
#     sh benches/speed_tables.sh [OUT_DIR]     (default OUT_DIR: target/speed)
#
# Builds the release binary, then ROUNDS times (default 5) times OpenCV on the frame
# (benches/opencv_timings.py; needs `pip install opencv-python-headless numpy`) and, right
# after it, `birdseye bench` on the CPU (one thread and all threads) with that round's OpenCV
# medians beside ours. Alternating rounds matter on a shared or virtual machine, whose speed
# drifts by tens of percent over minutes: the tables take each side's median over the rounds,
# and show the spread of the per-round ratios. Then one GPU run (the adapter's kernels beside
# the CPU twins, in that run) and benches/speed_summary.py, which writes OUT_DIR/tables.md.
#
# Both sides use the same geometry: the bird's-eye homography and the lens of
# straight_lines1_pipeline.json (the ones the OpenCV script times), written to
# OUT_DIR/{H.json, camera.json} for the bench. The load average is printed before and after:
# figures taken under load are not comparable to an idle machine's.
set -eu
out=${1:-target/speed}
rounds=${ROUNDS:-5}
runs=${RUNS:-30}
frame=../shared/data/opencv_ref/straight_lines1_decoded_bgr.png
pipeline=../shared/data/opencv_ref/straight_lines1_pipeline.json
mkdir -p "$out"
python3 - "$pipeline" "$out" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
json.dump({"H": p["bev"]["H"]}, open(sys.argv[2] + "/H.json", "w"))
u = p["undistort"]
json.dump({"camera_matrix": u["camera_matrix"], "dist_coeffs": u["dist"], "image_size": [1280, 720]},
          open(sys.argv[2] + "/camera.json", "w"))
PY
cargo build --release --bin birdseye
bench() {
    target/release/birdseye bench --input "$frame" --homography "$out/H.json" \
        --camera "$out/camera.json" --runs "$runs" "$@"
}
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores; $(date -u '+%Y-%m-%d %H:%M UTC')"
echo "load average before: $(cat /proc/loadavg)"
r=1
while [ "$r" -le "$rounds" ]; do
    python3 benches/opencv_timings.py --out "$out/opencv_$r.json" --frame "$frame" \
        --pipeline "$pipeline" --runs "${CV_RUNS:-50}"
    bench --backend cpu --threads 1,all --in-flight 1 --opencv-timings "$out/opencv_$r.json" \
        --json "$out/cpu_$r.json" > "$out/cpu_$r.txt"
    echo "round $r of $rounds done"
    r=$((r + 1))
done
cp "$out/opencv_$rounds.json" "$out/opencv_timings.json"
# The GPU kernels against the CPU twins: GPU_ROUNDS runs of both, one thread, in flight 1 (the
# ratio of each round is taken within it, minutes apart at most).
g=1
while [ "$g" -le "${GPU_ROUNDS:-3}" ]; do
    bench --backend cpu,gpu --threads 1 --in-flight 1 --queues 1 --json "$out/gpu_$g.json" \
        > "$out/gpu_$g.txt"
    echo "GPU round $g of ${GPU_ROUNDS:-3} done"
    g=$((g + 1))
done
# The whole frame at 1, 3 and 8 in flight, on one device queue and on two.
bench --backend cpu,gpu --threads 1 --in-flight 1,3,8 --queues 1,2 \
    --opencv-timings "$out/opencv_timings.json" \
    --json "$out/bench.json" --plot "$out/bench.png" | tee "$out/bench.txt"
echo "load average after: $(cat /proc/loadavg)"
python3 benches/speed_summary.py "$out" "$rounds" "${GPU_ROUNDS:-3}" | tee "$out/tables.md"

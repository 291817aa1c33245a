#!/bin/sh
# The README's speed tables in one command, from the repository root, on an idle machine:
#
#     sh benches/speed_tables.sh [OUT_DIR]     (default OUT_DIR: target/speed)
#
# Builds the release binary, times OpenCV on the same frame (benches/opencv_timings.py; needs
# `pip install opencv-python-headless numpy`), then runs `birdseye bench` on the CPU (one
# thread and all threads) and the GPU adapter with OpenCV's medians beside ours, and writes
# OUT_DIR/{opencv_timings.json, bench.json, bench.png, bench.txt}. Both sides use the same
# geometry: the bird's-eye homography and the lens of straight_lines1_pipeline.json (the ones
# the OpenCV script times), written to OUT_DIR/{H.json, camera.json} for the bench. The load
# average is printed before and after: figures taken under load are not comparable to an idle
# machine's.
set -eu
out=${1:-target/speed}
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
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores; $(date -u '+%Y-%m-%d %H:%M UTC')"
echo "load average before: $(cat /proc/loadavg)"
python3 benches/opencv_timings.py --out "$out/opencv_timings.json" --frame "$frame" --pipeline "$pipeline"
target/release/birdseye bench --input "$frame" --homography "$out/H.json" --camera "$out/camera.json" \
    --backend cpu,gpu --threads 1,all \
    --runs "${RUNS:-30}" --in-flight 1,3,8 --opencv-timings "$out/opencv_timings.json" \
    --json "$out/bench.json" --plot "$out/bench.png" | tee "$out/bench.txt"
echo "load average after: $(cat /proc/loadavg)"

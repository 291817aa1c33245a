#!/usr/bin/env python3
"""Times OpenCV on the frame and the operations that `birdseye bench` times, one thread and all
threads, and writes a timings JSON in the layout of ../shared/data/opencv_ref/timings.json (the
file `birdseye bench --opencv-timings` reads: results.threads_1.<op>.median_ms).

Run (from the repository root; needs numpy and opencv-python-headless, e.g.
`pip install opencv-python-headless`, which brought 5.1.0.95 with numpy 2.4.6 here):

    python3 benches/opencv_timings.py --out /tmp/opencv_timings.json [--runs 100] [--frame PNG]

then `birdseye bench --opencv-timings /tmp/opencv_timings.json`. Default frame:
../shared/data/opencv_ref/straight_lines1_decoded_bgr.png (the pixels OpenCV decodes from
Udacity's straight_lines1.jpg, 1280x720); the lens and the bird's-eye homography come from
straight_lines1_pipeline.json beside it. Run it on an idle machine, right before or after the
Rust benchmarks, so both sides see the same load.
"""

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import cv2
import numpy as np

REF = Path(__file__).resolve().parent.parent / ".." / "shared" / "data" / "opencv_ref"


def median_ms(fn, runs, warmup=5):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter_ns()
        fn()
        times.append((time.perf_counter_ns() - t0) / 1e6)
    times.sort()
    return {
        "median_ms": float(np.median(times)),
        "min_ms": times[0],
        "p90_ms": times[min(len(times) - 1, int(0.9 * len(times)))],
        "runs": runs,
    }


def cpu_description():
    lines = []
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        keep = ("CPU(s):", "Model name:", "Thread(s) per core:")
        lines = [l.strip() for l in out.splitlines() if l.strip().startswith(keep)]
    except OSError:
        pass
    return lines or [platform.processor()]


def cpu_features():
    info = cv2.getBuildInformation().splitlines()
    return [l.strip() for l in info if l.strip().startswith(("Baseline:", "Dispatched code"))]


def time_all(frame, lens, bev_h, runs):
    """Each op on the frame (and on the inputs a stage sees in our pipeline), then the chains."""
    k, dist = lens
    h, w = frame.shape[:2]
    gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    bgra = cv2.cvtColor(frame, cv2.COLOR_BGR2BGRA)
    blurred = cv2.GaussianBlur(gray, (5, 5), 0)
    edges = cv2.Canny(blurred, 50, 150)
    map1, map2 = cv2.initUndistortRectifyMap(k, dist, None, k, (w, h), cv2.CV_16SC2)
    mapx, mapy = cv2.initUndistortRectifyMap(k, dist, None, k, (w, h), cv2.CV_32FC1)
    theta = np.pi / 180

    def chain_gray_undistort_warp_blur_canny_hough():
        g = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        u = cv2.remap(g, map1, map2, cv2.INTER_LINEAR)
        b = cv2.warpPerspective(u, bev_h, (w, h), flags=cv2.INTER_LINEAR)
        b = cv2.GaussianBlur(b, (5, 5), 0)
        e = cv2.Canny(b, 50, 150)
        return cv2.HoughLines(e, 1, theta, 100)

    def full_chain(src):
        g = cv2.cvtColor(src, cv2.COLOR_BGR2GRAY)
        b = cv2.warpPerspective(g, bev_h, (w, h), flags=cv2.INTER_LINEAR)
        b = cv2.GaussianBlur(b, (5, 5), 0)
        e = cv2.Canny(b, 50, 150)
        cv2.HoughLines(e, 1, theta, 100)
        return cv2.HoughLinesP(e, 1, theta, 50, minLineLength=50, maxLineGap=10)

    def front_chain():
        g = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        b = cv2.GaussianBlur(g, (5, 5), 0)
        e = cv2.Canny(b, 50, 150)
        cv2.HoughLines(e, 1, theta, 100)
        return cv2.HoughLinesP(e, 1, theta, 50, minLineLength=50, maxLineGap=10)

    ops = {
        "cvtColor_BGR2GRAY": lambda: cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY),
        "warpPerspective_gray_bilinear_1280x720": lambda: cv2.warpPerspective(
            gray, bev_h, (w, h), flags=cv2.INTER_LINEAR
        ),
        "warpPerspective_bgr_bilinear_1280x720": lambda: cv2.warpPerspective(
            frame, bev_h, (w, h), flags=cv2.INTER_LINEAR
        ),
        "warpPerspective_bgra_bilinear_1280x720": lambda: cv2.warpPerspective(
            bgra, bev_h, (w, h), flags=cv2.INTER_LINEAR
        ),
        "GaussianBlur_5x5_sigma0_gray": lambda: cv2.GaussianBlur(gray, (5, 5), 0),
        "Canny_50_150_gray": lambda: cv2.Canny(blurred, 50, 150),
        "HoughLines_rho1_theta1deg_thr100": lambda: cv2.HoughLines(edges, 1, theta, 100),
        "HoughLinesP_rho1_theta1deg_thr50_min50_gap10": lambda: cv2.HoughLinesP(
            edges, 1, theta, 50, minLineLength=50, maxLineGap=10
        ),
        "undistort_remap_gray_16SC2_bilinear": lambda: cv2.remap(
            gray, map1, map2, cv2.INTER_LINEAR
        ),
        "undistort_remap_bgr_16SC2_bilinear": lambda: cv2.remap(
            frame, map1, map2, cv2.INTER_LINEAR
        ),
        "undistort_remap_bgra_16SC2_bilinear": lambda: cv2.remap(
            bgra, map1, map2, cv2.INTER_LINEAR
        ),
        "undistort_remap_bgr_32FC1_bilinear": lambda: cv2.remap(
            frame, mapx, mapy, cv2.INTER_LINEAR
        ),
        "cv2.undistort_bgr_(maps+remap)": lambda: cv2.undistort(frame, k, dist),
        "chain_gray_undistort_warp_blur_canny_hough": chain_gray_undistort_warp_blur_canny_hough,
        "front_chain": front_chain,
        "full_chain": lambda: full_chain(frame),
        "full_chain_with_undistort_remap": lambda: full_chain(
            cv2.remap(frame, map1, map2, cv2.INTER_LINEAR)
        ),
    }
    return {name: median_ms(fn, runs) for name, fn in ops.items()}, int(np.count_nonzero(edges))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="timings JSON to write")
    parser.add_argument("--runs", type=int, default=100, help="timed runs per op (default 100)")
    parser.add_argument(
        "--frame", type=Path, default=REF / "straight_lines1_decoded_bgr.png", help="BGR frame"
    )
    parser.add_argument(
        "--pipeline",
        type=Path,
        default=REF / "straight_lines1_pipeline.json",
        help="JSON with undistort.camera_matrix, undistort.dist and bev.H",
    )
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    frame = cv2.imread(str(args.frame), cv2.IMREAD_COLOR)
    if frame is None:
        parser.error(f"--frame: cannot read {args.frame}")
    with open(args.pipeline) as f:
        pipeline = json.load(f)
    k = np.array(pipeline["undistort"]["camera_matrix"], dtype=np.float64)
    dist = np.array(pipeline["undistort"]["dist"], dtype=np.float64)
    bev_h = np.array(pipeline["bev"]["H"], dtype=np.float64)

    default_threads = cv2.getNumThreads()
    results = {}
    edge_count = 0
    for threads, key in [(1, "threads_1"), (default_threads, f"threads_default_{default_threads}")]:
        cv2.setNumThreads(threads)
        results[key], edge_count = time_all(frame, (k, dist), bev_h, args.runs)
    cv2.setNumThreads(default_threads)

    h, w = frame.shape[:2]
    report = {
        "frame": f"{args.frame.name}, {w}x{h} BGR uint8",
        "edges_input_for_hough": "GaussianBlur 5x5 + Canny(50,150) of the gray raw frame: "
        f"{edge_count} edge pixels",
        "canny_input": "GaussianBlur 5x5 of the gray raw frame",
        "chain_gray_undistort_warp_blur_canny_hough": "cvtColor -> remap(gray, CV_16SC2 undistort "
        "maps, INTER_LINEAR) -> warpPerspective(BEV H, INTER_LINEAR) -> GaussianBlur 5x5 -> "
        "Canny(50,150) -> HoughLines(1, pi/180, 100)",
        "full_chain": "cvtColor -> warpPerspective(gray, BEV H, INTER_LINEAR) -> GaussianBlur 5x5 "
        "-> Canny(50,150) -> HoughLines(1, pi/180, 100) -> HoughLinesP(1, pi/180, 50, 50, 10)",
        "full_chain_with_undistort_remap": "remap(BGR, precomputed CV_16SC2 undistort maps, "
        "INTER_LINEAR) then full_chain",
        "front_chain": "cvtColor -> GaussianBlur -> Canny -> HoughLines -> HoughLinesP on the raw "
        "frame",
        "timer": "time.perf_counter_ns around the Python call (includes ~1-3 us binding "
        "overhead), 5 warmup runs",
        "command": "python3 benches/opencv_timings.py --out " + str(args.out),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "opencv_version": cv2.__version__,
        "numpy_version": np.__version__,
        "python": platform.python_version(),
        "cpu": cpu_description(),
        "nproc": os.cpu_count(),
        "opencv_default_threads": default_threads,
        "cpu_features": cpu_features(),
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(report, f, indent=1)
    for name, r in results["threads_1"].items():
        print(f"{name:48s} {r['median_ms']:8.3f} ms (1 thread)")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

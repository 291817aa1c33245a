"""The README's speed tables from the files benches/speed_tables.sh writes.

    python3 benches/speed_summary.py OUT_DIR ROUNDS [GPU_ROUNDS]

Reads OUT_DIR/cpu_<r>.json (r = 1..ROUNDS: `birdseye bench --backend cpu --threads 1,all`
with that round's OpenCV medians in each row's `opencv_ms`) and OUT_DIR/bench.json (one run
with the GPU), and prints Markdown: per stage and thread count, each side's median over the
rounds and their ratio, the ratio of each side's quickest round (a virtual machine's slow
spells hit one side's round or the other's: the quickest rounds are the least disturbed), and
the lowest and highest ratio of a single round; then the GPU kernels' device times against the
CPU twin on one thread, over OUT_DIR/gpu_<g>.json (g = 1..GPU_ROUNDS: `--backend cpu,gpu
--threads 1`, each round's ratio taken within it; without them, bench.json alone), and the
whole frame per backend and frames in flight from bench.json.
"""

import json
import statistics
import sys
from pathlib import Path


def cpu_rows(rounds):
    """{(stage, threads): [(ours_ms, opencv_ms), ...]} over the rounds, in first-seen order."""
    rows = {}
    for report in rounds:
        for s in report["stages"]:
            rows.setdefault((s["stage"], s["threads"]), []).append(
                (s["total"]["median_ms"], s.get("opencv_ms"))
            )
        for p in report["pipeline"]:
            # The all-thread CPU rows: whole frames side by side ("whole frame", the most
            # frames a second) and one frame at a time in row bands (the least latency).
            threads = 1 if p["backend"] == "cpu" else 0
            stage = "whole frame, row bands" if p["backend"].startswith("cpu, row bands") else "whole frame"
            rows.setdefault((stage, threads), []).append(
                (p["ms_per_frame"], p.get("opencv_ms"))
            )
    return rows


def table(rows, threads, title):
    print(f"\n{title}\n")
    print("| stage | birdseye CPU ms | OpenCV ms | ratio | quickest rounds | ratio per round |")
    print("|---|---:|---:|---:|---:|---:|")
    for (stage, t), pairs in rows.items():
        if t != threads and not (stage.startswith("whole frame") and threads > 1 and t == 0):
            continue
        ours = statistics.median(p[0] for p in pairs)
        theirs = [p[1] for p in pairs if p[1] is not None]
        if not theirs:
            print(f"| {stage} | {ours:.2f} | - | - | - | - |")
            continue
        cv = statistics.median(theirs)
        per_round = [p[0] / p[1] for p in pairs if p[1]]
        quickest = min(p[0] for p in pairs) / min(theirs)
        print(
            f"| {stage} | {ours:.2f} | {cv:.2f} | {ours / cv:.2f} | {quickest:.2f} | "
            f"{min(per_round):.2f}-{max(per_round):.2f} |"
        )


def gpu_table(reports):
    """Device time per stage against the one-thread CPU twin, over rounds of both."""
    per_stage = {}
    frames = []
    for report in reports:
        cpu = {s["stage"]: s["total"]["median_ms"] for s in report["stages"] if s["backend"] == "cpu"}
        for s in report["stages"]:
            if s["backend"] == "cpu" or not s.get("device") or not cpu.get(s["stage"]):
                continue
            per_stage.setdefault(s["stage"], []).append((s["device"]["median_ms"], cpu[s["stage"]]))
        whole = {
            p["backend"] == "cpu": p["ms_per_frame"]
            for p in report["pipeline"]
            if p["in_flight"] == 1
            and p.get("queues", 1) == 1
            and (p["backend"] == "cpu" or p["backend"].startswith("gpu"))
        }
        if True in whole and False in whole:
            frames.append((whole[False], whole[True]))
    n = len(reports)
    print(
        f"\nGPU kernels (device time, timestamp queries) against the CPU twin on one thread, "
        f"{n} round{'s' if n > 1 else ''} of both; the ratio of the medians and of each round\n"
    )
    print("| stage | device ms | CPU x1 ms | ratio | ratio per round |")
    print("|---|---:|---:|---:|---:|")
    rows = list(per_stage.items())
    if frames:
        rows.append(("whole frame (ms/frame, in flight 1)", frames))
    for stage, pairs in rows:
        dev = statistics.median(p[0] for p in pairs)
        base = statistics.median(p[1] for p in pairs)
        per_round = [p[0] / p[1] for p in pairs]
        print(
            f"| {stage} | {dev:.2f} | {base:.2f} | {dev / base:.1f}x | "
            f"{min(per_round):.1f}x-{max(per_round):.1f}x |"
        )


def frames_table(report):
    print(
        "\n| whole frame | queues | in flight (each) | ms/frame | frames/s | rounds ms/frame "
        "| CPU ms/frame | cores busy | waits/frame |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for p in report["pipeline"]:
        def opt(key, fmt):
            v = p.get(key)
            return fmt.format(v) if v is not None else "-"
        rounds = "/".join(f"{r:.1f}" for r in p.get("rounds_ms_per_frame", []))
        print(
            f"| {p['backend'].split(' (')[0]} | {p.get('queues', 1)} | {p['in_flight']} | "
            f"{p['ms_per_frame']:.1f} | {p['frames_per_second']:.1f} | {rounds} | "
            f"{opt('process_cpu_ms_per_frame', '{:.2f}')} | {opt('cores_busy', '{:.2f}')} | "
            f"{opt('device_waits_per_frame', '{:.2f}')} |"
        )


def main():
    out, n = Path(sys.argv[1]), int(sys.argv[2])
    rounds = [json.loads((out / f"cpu_{r}.json").read_text()) for r in range(1, n + 1)]
    rows = cpu_rows(rounds)
    print(f"CPU: {rounds[0]['cpu']}; {n} rounds, each side's median over them")
    table(rows, 1, "One thread")
    threads = max(t for _, t in rows)
    table(rows, threads, f"All threads ({threads})")
    gpu_rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    last = json.loads((out / "bench.json").read_text())
    gpu_table([json.loads((out / f"gpu_{g}.json").read_text()) for g in range(1, gpu_rounds + 1)] or [last])
    frames_table(last)


if __name__ == "__main__":
    main()

"""Wall time of `blh-rs paper` with the defaults, with and without figures.

Run: python benches/paper_timing.py [--repeat 3]
Prints the median of the repeats for each variant and writes benches/results/paper_timing.json.
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time


def run(extra, repeat):
    times = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "blh_rs.cli", "paper", "--quiet", "--out", os.path.join(d, "out"), *extra],
                check=True,
            )
            times.append(time.perf_counter() - t0)
    return times


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    res = {}
    for name, extra in (
        ("defaults (figures)", []),
        ("--no-figures", ["--no-figures"]),
        ("--no-figures --no-pce", ["--no-figures", "--no-pce"]),
    ):
        t = run(extra, args.repeat)
        res[name] = {"median_s": statistics.median(t), "all_s": t}
        print(
            f"blh-rs paper {name:<20} median {statistics.median(t):6.2f} s  (runs: {', '.join(f'{x:.2f}' for x in t)})"
        )
    res["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()}
    os.makedirs(os.path.join(os.path.dirname(__file__), "results"), exist_ok=True)
    with open(os.path.join(os.path.dirname(__file__), "results", "paper_timing.json"), "w") as fh:
        json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()

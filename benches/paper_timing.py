"""Wall time of `blh-rs paper` with the defaults, with and without figures.

Run: python benches/paper_timing.py [--repeat 3]
Prints the median of the repeats for each variant and writes docs/results/paper_timing.json.
"""

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

from provenance import write_results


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
        ("defaults", []),
        ("no_figures", ["--no-figures"]),
        ("no_figures_no_pce", ["--no-figures", "--no-pce"]),
    ):
        t = run(extra, args.repeat)
        res[name] = {"flags": " ".join(extra), "median_s": statistics.median(t), "all_s": t}
        print(
            f"blh-rs paper {name:<20} median {statistics.median(t):6.2f} s  (runs: {', '.join(f'{x:.2f}' for x in t)})"
        )
    res["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()}
    write_results("paper_timing", dict(variants=res))


if __name__ == "__main__":
    main()

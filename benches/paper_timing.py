"""Wall time of `blh-rs paper` with the defaults, with and without figures.

Run: python benches/paper_timing.py [--repeat 3]
Prints the median of the repeats for each variant, with its CPU time (user + system, the
figure processes included) and so the least wall time its work could take on this many
cores, and writes docs/results/paper_timing.json.
"""

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

from provenance import write_results


def child_cpu_seconds():
    """User + system time of the finished child processes (and of their waited-for children,
    the figure workers)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(extra, repeat):
    times, cpu = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as d:
            t0, c0 = time.perf_counter(), child_cpu_seconds()
            subprocess.run(
                [sys.executable, "-m", "blh_rs.cli", "paper", "--quiet", "--out", os.path.join(d, "out"), *extra],
                check=True,
            )
            times.append(time.perf_counter() - t0)
            cpu.append(child_cpu_seconds() - c0)
    return times, cpu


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
        t, cpu = run(extra, args.repeat)
        # with every core busy the whole run, the wall time could not be below cpu / cores
        res[name] = {
            "flags": " ".join(extra),
            "median_s": statistics.median(t),
            "all_s": t,
            "median_cpu_s": statistics.median(cpu),
            "cpu_bound_s": statistics.median(cpu) / os.cpu_count(),
        }
        print(
            f"blh-rs paper {name:<20} median {statistics.median(t):6.2f} s  (runs: {', '.join(f'{x:.2f}' for x in t)}); "
            f"CPU {statistics.median(cpu):.2f} s, so at least {statistics.median(cpu) / os.cpu_count():.2f} s on {os.cpu_count()} cores"
        )
    res["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()}
    write_results("paper_timing", dict(variants=res))


if __name__ == "__main__":
    main()

"""Ctrl-C latency: time from SIGINT to exit of a long `blh-rs paper` run, and of a long
`run_ensemble` call in Python (KeyboardInterrupt raised).

Run: python benches/interrupt_latency.py [--repeat 5]
"""

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import sys, time, blh_rs
print("ready", flush=True)
try:
    blh_rs.run_ensemble(blh_rs.paper_case(4), n=10**7, chunk_size=256)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def cli_latency():
    with tempfile.TemporaryDirectory() as d:
        p = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "blh_rs.cli",
                "paper",
                "--n",
                "1000000",
                "--no-figures",
                "--quiet",
                "--out",
                os.path.join(d, "out"),
            ],
            stderr=subprocess.DEVNULL,
        )
        time.sleep(3.0)
        t0 = time.perf_counter()
        p.send_signal(signal.SIGINT)
        p.wait(60)
        return time.perf_counter() - t0


def api_latency():
    p = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(2.0)
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    line = p.stdout.readline().strip()
    dt = time.perf_counter() - t0
    p.wait(60)
    assert line == "interrupted", line
    return dt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    for name, fn in (
        ("blh-rs paper (SIGINT -> exit)", cli_latency),
        ("run_ensemble (SIGINT -> KeyboardInterrupt)", api_latency),
    ):
        t = [fn() for _ in range(a.repeat)]
        print(f"{name:<45} median {1e3 * statistics.median(t):7.1f} ms, max {1e3 * max(t):7.1f} ms")


if __name__ == "__main__":
    main()

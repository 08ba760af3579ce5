"""How far two builds' results are apart, for changes that are not bit-identical.

Dump each build's results with the profiling driver, then compare:

    BLH_PROFILE=records BLH_SAMPLES=2000 target/release/examples/profile_fit > a.txt
    (the same with the other build) > b.txt
    python benches/compare_records.py a.txt b.txt

Each line of a dump is one sample of paper case 4: its summary (x_rms, v_rms, r_rms, peak_x,
input work, viscous and hysteretic energy, event count), the fit's 16 coefficients, its
condition number and nmse, the event times, then x(t) and r(t) on the 501 output times.
Prints, over the samples, the largest relative difference of each summary field, the fit's
coefficients relative to the sample's largest coefficient, the event times in seconds and the
histories relative to their peak.
"""

from __future__ import annotations

import argparse

import numpy as np

SUMMARY = ["x_rms", "v_rms", "r_rms", "peak_x", "input_work", "viscous_energy", "hysteretic_energy", "n_events"]
N_COEFFICIENTS = 16
FIT = ["condition", "nmse"]
N_TIMES = 501


def read(path: str) -> list[np.ndarray]:
    with open(path) as f:
        return [np.array(line.split(), dtype=float) for line in f]


def compare(a: list[np.ndarray], b: list[np.ndarray]) -> dict[str, float]:
    if len(a) != len(b):
        raise SystemExit(f"the dumps hold {len(a)} and {len(b)} samples")
    head = len(SUMMARY) + N_COEFFICIENTS + len(FIT)
    worst: dict[str, float] = {}

    def note(name: str, value: float) -> None:
        worst[name] = max(worst.get(name, 0.0), float(value))

    for i, (u, w) in enumerate(zip(a, b)):
        if len(u) != len(w):
            raise SystemExit(f"sample {i}: {len(u)} and {len(w)} numbers (event counts differ)")
        for j, name in enumerate(SUMMARY):
            note(name, abs(u[j] - w[j]) / max(abs(u[j]), 1e-300))
        c = slice(len(SUMMARY), len(SUMMARY) + N_COEFFICIENTS)
        note("coefficients / max |c|", np.max(np.abs(u[c] - w[c])) / np.max(np.abs(u[c])))
        for j, name in enumerate(FIT, start=len(SUMMARY) + N_COEFFICIENTS):
            note(name, abs(u[j] - w[j]) / max(abs(u[j]), 1e-300))
        events = slice(head, len(u) - 2 * N_TIMES)
        note("event times [s]", np.max(np.abs(u[events] - w[events]), initial=0.0))
        for name, part in (
            ("x(t) / peak", slice(len(u) - 2 * N_TIMES, len(u) - N_TIMES)),
            ("r(t) / peak", slice(len(u) - N_TIMES, None)),
        ):
            note(name, np.max(np.abs(u[part] - w[part])) / np.max(np.abs(u[part])))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a")
    ap.add_argument("b")
    args = ap.parse_args()
    a = read(args.a)
    for name, value in compare(a, read(args.b)).items():
        print(f"{name:24s} {value:.2e}")
    print(f"({len(a)} samples)")


if __name__ == "__main__":
    main()

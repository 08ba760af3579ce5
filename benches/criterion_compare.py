"""Track `cargo bench` over time with criterion's saved baselines.

Before a change:  cargo bench -- --save-baseline before
After it:         cargo bench -- --save-baseline after
Compare:          python benches/criterion_compare.py before after

Lists every benchmark whose median moved by more than its noise (the two medians' 95 %
confidence intervals, as criterion estimates them, do not overlap), with the figures, then
the rest. The machine is noisy, so this is a tool for A/B runs on one quiet machine, not a
CI gate. `--record NAME` writes baseline NAME's medians to docs/results/criterion.json (the
figures docs/guide/performance.md quotes).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from provenance import write_results

ROOT = Path(__file__).resolve().parent.parent / "target" / "criterion"


def baseline(name: str) -> dict:
    """benchmark id -> (median, ci_low, ci_high) [s] of a saved baseline."""
    out = {}
    for est in ROOT.glob(f"**/{name}/estimates.json"):
        bench = est.parent.parent
        meta = bench / name / "benchmark.json"
        bench_id = json.loads(meta.read_text())["full_id"] if meta.exists() else str(bench.relative_to(ROOT))
        median = json.loads(est.read_text())["median"]
        ci = median["confidence_interval"]
        out[bench_id] = (median["point_estimate"] * 1e-9, ci["lower_bound"] * 1e-9, ci["upper_bound"] * 1e-9)
    return out


def slug(bench_id: str) -> str:
    """A benchmark id as a key the docs' markers can name: lower case, runs of other
    characters as one underscore."""
    import re

    return re.sub(r"[^a-z0-9]+", "_", bench_id.lower()).strip("_")


def compare(before: dict, after: dict) -> tuple[list, list]:
    moved, steady = [], []
    for bench_id in sorted(set(before) & set(after)):
        (m0, lo0, hi0), (m1, lo1, hi1) = before[bench_id], after[bench_id]
        row = (bench_id, m0, m1, m1 / m0 - 1)
        (moved if hi1 < lo0 or lo1 > hi0 else steady).append(row)
    return moved, steady


def _fmt(seconds: float) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-9:.3g} ns"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before", nargs="?")
    ap.add_argument("after", nargs="?", default="new")
    ap.add_argument("--record", metavar="NAME", help="write baseline NAME's medians to docs/results/criterion.json")
    args = ap.parse_args(argv)
    if args.record:
        data = baseline(args.record)
        if not data:
            print(f"no criterion baseline {args.record!r} under {ROOT}", file=sys.stderr)
            return 2
        rows = {slug(k): dict(id=k, us=v[0] * 1e6, ms=v[0] * 1e3) for k, v in sorted(data.items())}
        path = write_results("criterion", dict(baseline=args.record, median=rows))
        print(f"wrote {path} ({len(data)} benchmarks)")
        return 0
    if not args.before:
        ap.error("give a baseline to compare against (or --record NAME)")
    before, after = baseline(args.before), baseline(args.after)
    if not before or not after:
        print(f"baseline {args.before!r} or {args.after!r} not found under {ROOT}", file=sys.stderr)
        return 2
    moved, steady = compare(before, after)
    print(f"moved by more than their noise ({args.before} -> {args.after}):")
    for bench_id, m0, m1, change in moved or [("(none)", float("nan"), float("nan"), float("nan"))]:
        if bench_id == "(none)":
            print("  (none)")
            break
        print(f"  {bench_id:<70} {_fmt(m0):>10} -> {_fmt(m1):>10}  {change:+.1%}")
    print("within their noise:")
    for bench_id, m0, m1, change in steady:
        print(f"  {bench_id:<70} {_fmt(m0):>10} -> {_fmt(m1):>10}  {change:+.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

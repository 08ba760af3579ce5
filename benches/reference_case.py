"""The reference case against the paper's Tables 2-4 (run: python benches/reference_case.py).

The paper's nominal oscillator under its swept sine (5 s, dt = 0.01 s, the "paper" phase
law), identified by the 3 x 3 Chebyshev surface; compared with the published Table 2 (the
values in python/blh_rs/data/paper_reference_case.json), and the sensitivity of the
coefficients to the output step and the record length, which the paper does not give. Writes
docs/results/reference_case.json.
"""

import json
from importlib import resources

import blh_rs
import numpy as np
from blh_rs.paper.study import sensitivity_table
from provenance import write_results


def main() -> None:
    paper = json.loads(resources.files("blh_rs").joinpath("data/paper_reference_case.json").read_text())
    rec = blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper(), duration=5.0, dt=0.01)
    fit = blh_rs.identify(rec.x, rec.v, rec.r, order=(3, 3))
    diff = np.abs(fit.chebyshev - np.array(paper["chebyshev_C"]))
    rows = sensitivity_table(blh_rs.SweptSine.paper(), (3, 3))
    nominal = next(r for r in rows if r["dt"] == 0.01 and r["duration"] == 5.0)

    def moved(row) -> float:
        return float(np.max(np.abs(row["chebyshev"] - nominal["chebyshev"])))

    at_5s = [r for r in rows if r["duration"] == 5.0]
    long = [r for r in rows if r["duration"] != 5.0]
    sensitivity = dict(
        rows=[dict(dt=r["dt"], duration=r["duration"], eps=r["eps"], max_abs_change=moved(r)) for r in rows],
        max_change_dt=max(moved(r) for r in at_5s),
        max_change_duration=max(moved(r) for r in long),
        eps_long_record=next(r["eps"] for r in long if r["dt"] == 0.01),
    )
    out = dict(
        eps=fit.eps,
        paper_eps=paper["eps"],
        condition=fit.condition,
        max_abs_chebyshev_difference=float(diff.max()),
        chebyshev=fit.chebyshev.tolist(),
        normalized=fit.power_series(normalized=True).tolist(),
        physical=fit.power_series().tolist(),
        paper_chebyshev=paper["chebyshev_C"],
        paper_normalized=paper["normalized_power_series"],
        paper_physical=paper["denormalized_power_series"],
        n_yield_events=int(rec.summary.n_yield_events),
        sensitivity=sensitivity,
    )
    path = write_results("reference_case", out)
    print(f"eps {fit.eps:.4f} (paper {paper['eps']}), max |C - paper| {diff.max():.4f}; wrote {path}")


if __name__ == "__main__":
    main()

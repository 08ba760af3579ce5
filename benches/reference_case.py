"""The reference case against the paper's Tables 2-4 (run: python benches/reference_case.py).

The paper's nominal oscillator under its swept sine (5 s, dt = 0.01 s, the "paper" phase
law), identified by the 3 x 3 Chebyshev surface; compared with the published Table 2 (the
values in python/blh_rs/data/paper_reference_case.json). Writes docs/results/reference_case.json.
"""

import json
from importlib import resources

import blh_rs
import numpy as np
from provenance import write_results


def main() -> None:
    paper = json.loads(resources.files("blh_rs").joinpath("data/paper_reference_case.json").read_text())
    rec = blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper(), duration=5.0, dt=0.01)
    fit = blh_rs.identify(rec.x, rec.v, rec.r, order=(3, 3))
    diff = np.abs(fit.chebyshev - np.array(paper["chebyshev_C"]))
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
    )
    path = write_results("reference_case", out)
    print(f"eps {fit.eps:.4f} (paper {paper['eps']}), max |C - paper| {diff.max():.4f}; wrote {path}")


if __name__ == "__main__":
    main()

"""The model classes with memory against the paper's surface: every figure the README and
docs/theory/memory.md quote, written to docs/results/model_classes.json.

    python benches/model_classes.py            # n = 500 (about 12 minutes on 2 cores)
    python benches/model_classes.py --n 100    # a quicker look

1. A confusion table on the nominal systems: BLH truth and its BLH-equivalent Bouc-Wen law,
   each identified from the paper's 5 s sweep by each class, then driven by a 20 s
   Kanai-Tajimi quake (pga 1 m/s^2): eps on the sweep, the relative L2 error of x(t) under
   the quake, and the errors in peak |x| and residual displacement.
2. Ensemble predictions (blh_rs.predict with the classes side by side): case 3 at pga 1,
   case 4 at pga 3, case 1 at pga 3 (with its censored fraction), and cases 3 (pga 1) and 4
   (pga 3) with Bouc-Wen truth.
"""

from __future__ import annotations

import argparse
import time

import blh_rs
import numpy as np
from provenance import write_results

CLASSES = ("chebyshev", "blh", "prandtl_ishlinskii", "bouc_wen")


def quake(pga: float, seed: int = 0) -> blh_rs.BaseExcitation:
    return blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=pga, duration=20.01, seed=seed))


def confusion() -> list[dict]:
    p = blh_rs.BLHParams()
    truths = {
        "blh": blh_rs.LawFit.from_parameters("blh", [p.yield_displacement, p.k1, p.k2, p.c1, p.c2]),
        "bouc_wen": blh_rs.LawFit.from_parameters(
            "bouc_wen", [p.k1, p.k2 / p.k1, 0.5 / p.yield_displacement**2, 0.5 / p.yield_displacement**2, 2.0, p.c1]
        ),
    }
    rows = []
    for truth_name, truth in truths.items():
        sweep = blh_rs.simulate_identified(truth, blh_rs.SweptSine.paper(), duration=5.0, dt=0.01)
        true_q = blh_rs.simulate_identified(truth, quake(1.0), duration=20.0, dt=0.01)
        x, v, r = sweep.x[0], sweep.v[0], sweep.r[0]
        for cls in CLASSES:
            if cls == "chebyshev":
                fit = blh_rs.identify(x, v, r)
            else:
                fit = blh_rs.identify(x, v, r, model=cls, dt=0.01, n_stops="cv")
            pred = blh_rs.simulate_identified(fit, quake(1.0), duration=20.0, dt=0.01)
            ok = bool(pred.ok[0])
            rows.append(
                dict(
                    truth=truth_name,
                    model=cls,
                    eps=float(fit.eps),
                    n_stops=len(fit.thresholds) if cls == "prandtl_ishlinskii" else None,
                    diverged=not ok,
                    quake_x_error=float(np.linalg.norm(pred.x[0] - true_q.x[0]) / np.linalg.norm(true_q.x[0]))
                    if ok
                    else None,
                    peak_error=float(abs(pred.peak_x[0] - true_q.peak_x[0]) / true_q.peak_x[0]) if ok else None,
                    residual_error=float(abs(pred.residual_x[0] - true_q.residual_x[0]) / true_q.peak_x[0])
                    if ok
                    else None,
                )
            )
    return rows


def ensemble(case: int, pga: float, n: int, truth: str, models) -> dict:
    t0 = time.perf_counter()
    pr = blh_rs.predict(
        blh_rs.paper_case(case), quake(pga), n=n, predictors=("identified",), models=models, truth=truth, galerkin=False
    )
    out = dict(case=case, pga=pga, n=n, truth=truth, seconds=round(time.perf_counter() - t0, 1), predictors={})
    for name, c in pr.comparisons.items():
        out["predictors"][name] = dict(
            mean_error=c.mean_error,
            std_error=c.std_error,
            coverage=c.coverage,
            coverage_survivors=c.coverage_survivors,
            divergent_fraction=c.divergent_fraction,
            quantities={k: list(v) for k, v in c.quantities.items()},
        )
    out["fits"] = pr.options.get("fits", {})
    sel = pr.options.get("stop_selection")
    out["stop_selection"] = sel
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=500)
    a = ap.parse_args()
    models = ("blh", "prandtl_ishlinskii", "bouc_wen")
    result = dict(
        confusion=confusion(),
        ensembles=[
            ensemble(3, 1.0, a.n, "blh", models),
            ensemble(4, 3.0, a.n, "blh", models),
            ensemble(1, 3.0, a.n, "blh", ("blh", "prandtl_ishlinskii")),
            ensemble(3, 1.0, a.n, "bouc_wen", models),
            ensemble(4, 3.0, a.n, "bouc_wen", models),
        ],
    )
    write_results("model_classes", result)
    for row in result["confusion"]:
        print(row)
    for e in result["ensembles"]:
        print(f"case {e['case']} pga {e['pga']} truth {e['truth']} ({e['seconds']} s)")
        for name, c in e["predictors"].items():
            print(
                f"  {name:<18} mean {c['mean_error']:.3f} sigma {c['std_error']:.3f} coverage {c['coverage']:.2f} "
                f"diverged {c['divergent_fraction']:.1%}"
            )
        for name, f in e["fits"].items():
            print(f"  {name:<18} eps median {f['eps_median']:.4f} censored {f['censored_fraction']:.1%}")


if __name__ == "__main__":
    main()

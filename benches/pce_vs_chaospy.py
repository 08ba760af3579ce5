"""Regression PCE of x(t) (2000 samples x 501 time points) with blh_rs.pce against
chaospy's fit_regression on the same data and the same Hermite basis, in one run.

Run: python benches/pce_vs_chaospy.py [--repeat 5]
Configurations: case 1 (one germ, degree 5) and case 4 (three germs, total degree 4, 35 terms).
Prints median seconds, the ratio and the max difference of the fitted surfaces; writes
docs/results/pce_vs_chaospy.json.
"""

import argparse
import statistics
import time

import blh_rs
import chaospy
import numpy as np
from blh_rs import pce
from provenance import write_results


def timed(fn, repeat):
    out, ts = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    results = []
    for case_no, degree in ((1, 5), (4, 4)):
        case = blh_rs.paper_case(case_no)
        ens = blh_rs.run_ensemble(case, n=2000, seed=0, sink="records")
        g = pce.germ(case)
        xi = g.from_params(ens.params)
        x = ens.records["x"]
        basis = pce.ChaosBasis(g.families("hermite"), degree)
        # the same work as chaospy's fit_regression: coefficients only
        ours, t_ours = timed(lambda: pce.regress(xi, x, basis, loo=False), a.repeat)
        _, t_loo = timed(lambda: pce.regress(xi, x, basis), a.repeat)
        trunc_basis = pce.ChaosBasis(g.families("truncated"), degree)
        _, t_trunc = timed(lambda: pce.regress(xi, x, trunc_basis, loo=False), a.repeat)
        dist = chaospy.J(*[chaospy.Normal(0, 1) for _ in range(g.dim)])
        expansion = chaospy.expansion.stieltjes(degree, dist)
        theirs, t_theirs = timed(lambda: chaospy.fit_regression(expansion, xi.T, x), a.repeat)
        pts = xi[:50]
        diff = np.max(np.abs(ours(pts) - np.asarray(theirs(*pts.T)).T))
        row = dict(
            config=f"case {case_no}: {g.dim} germ(s), degree {degree}, {basis.size} terms, 2000 x 501",
            blh_rs_s=t_ours,
            blh_rs_with_loo_s=t_loo,
            blh_rs_truncated_s=t_trunc,
            chaospy_s=t_theirs,
            speedup=t_theirs / t_ours,
            blh_rs_ms=1e3 * t_ours,
            blh_rs_with_loo_ms=1e3 * t_loo,
            chaospy_ms=1e3 * t_theirs,
            max_abs_difference=float(diff),
            scale=float(np.max(np.abs(x))),
        )
        results.append(row)
        print(
            f"{row['config']:<52} blh_rs {1e3 * t_ours:8.1f} ms (with LOO {1e3 * t_loo:6.1f} ms, truncated basis {1e3 * t_trunc:6.1f} ms)  "
            f"chaospy {1e3 * t_theirs:9.1f} ms  ratio {row['speedup']:6.1f}x  max |diff| {diff:.1e} (max|x| {row['scale']:.2e})"
        )
    write_results("pce_vs_chaospy", dict(chaospy=chaospy.__version__, rows=results))


if __name__ == "__main__":
    main()

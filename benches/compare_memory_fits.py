"""The identification class with memory that is linear in its parameters, against a numba
version of the same fit, in one run.

The Prandtl-Ishlinskii law r = a x + sum_k w_k S_rho_k[x] + c v (16 stops on the shared
grid rho_k = k X / 16, X the largest |x| of the batch) is fitted to the 2000 records of paper
case 1 under the paper's sweep, with w_k >= 0 and a, c at least 1e-4 of the record's secant
values (docs/theory/memory.md). blh-rs: ``identify_batch(..., model="pi")`` on 2 threads.
The numba contender compiles all of it in one ``@njit(parallel=True)`` kernel over the
records: the stops on the cubic Hermite interpolant with its turning points located, the
normal equations, and a Lawson-Hanson active set on the equilibrated normal equations (no
per-record numpy call), compiled with fastmath=True as a user after speed would. The two are checked to agree on the fit's nmse, and on the
parameters of the records whose stops all saturate (elsewhere a stop's weight and a are
not identifiable apart, and the two solvers may split them differently).

The BLH and Bouc-Wen classes are nonlinear searches (a grid and a 1-D search; Nelder-Mead
over an ODE solution); they have no numba counterpart here.

Run:  OPENBLAS_NUM_THREADS=1 python benches/compare_memory_fits.py [--n 2000] [--repeats 5]
Writes docs/results/compare_memory_fits.json. Not a test: nothing asserts a time.
"""

from __future__ import annotations

import argparse
import os

import blh_rs
import numpy as np
from compare import best_of
from numba import njit, prange
from provenance import write_results

N_STOPS = 16
MIN_FRACTION = 1e-4


@njit(cache=True, fastmath=True)
def _turning_values(x0, v0, x1, v1, dt, out):
    """The interior turning points of the cubic Hermite interpolant on (0, dt) into out;
    returns how many (0, 1 or 2), in time order."""
    d = x1 - x0
    c1 = v0 * dt
    c2 = 3.0 * d - (2.0 * v0 + v1) * dt
    c3 = (v0 + v1) * dt - 2.0 * d
    qa, qb, qc = 3.0 * c3, 2.0 * c2, c1
    scale = max(abs(qa), abs(qb), abs(qc))
    if scale == 0.0:
        return 0
    if abs(qa) <= 1e-12 * scale:
        if qb != 0.0:
            s = -qc / qb
            if 0.0 < s < 1.0:
                out[0] = x0 + s * (c1 + s * (c2 + s * c3))
                return 1
        return 0
    disc = qb * qb - 4.0 * qa * qc
    if disc <= 0.0:
        return 0
    q = -0.5 * (qb + (1.0 if qb >= 0.0 else -1.0) * np.sqrt(disc))
    r0 = q / qa
    r1 = qc / q if q != 0.0 else np.nan
    if r0 > r1:
        r0, r1 = r1, r0
    k = 0
    for s in (r0, r1):
        if 0.0 < s < 1.0:
            out[k] = x0 + s * (c1 + s * (c2 + s * c3))
            k += 1
    return k


@njit(cache=True, fastmath=True)
def _nnls_gram(g, c, max_iter):
    """min 1/2 y'Gy - c'y subject to y >= 0 (Lawson-Hanson on the normal equations)."""
    p = c.shape[0]
    y = np.zeros(p)
    free = np.zeros(p, dtype=np.bool_)
    tol = 1e-12 * max(np.max(np.abs(c)), 1e-300)
    for _ in range(max_iter):
        w = c - g @ y
        j, best = -1, tol
        for i in range(p):
            if not free[i] and w[i] > best:
                j, best = i, w[i]
        if j < 0:
            break
        free[j] = True
        while True:
            idx = np.flatnonzero(free)
            z = np.zeros(p)
            z[idx] = np.linalg.solve(g[idx][:, idx], c[idx])
            if np.all(z[idx] > 0.0):
                y = z
                break
            alpha = 1.0
            for i in idx:
                if z[i] <= 0.0:
                    alpha = min(alpha, y[i] / (y[i] - z[i]))
            y = y + alpha * (z - y)
            for i in idx:
                if y[i] <= 1e-15 * max(1.0, np.abs(y).max()):
                    free[i] = False
                    y[i] = 0.0
    return y


@njit(parallel=True, cache=True, fastmath=True)
def pi_fit_batch(xs, vs, rs, dt, thresholds):
    """Parameters (a, w_1..w_K, c) and nmse of every record."""
    n_rec, n = xs.shape
    k = thresholds.shape[0]
    p = k + 2
    params = np.empty((n_rec, p))
    nmse = np.empty(n_rec)
    for rec in prange(n_rec):
        x, v, r = xs[rec], vs[rec], rs[rec]
        # design columns x, S_1..S_K, v
        cols = np.empty((p, n))
        cols[0] = x
        cols[p - 1] = v
        for j in range(k):
            rho = thresholds[j]
            s = 0.0
            prev = x[0]
            cols[j + 1, 0] = 0.0
            extra = np.empty(2)
            for i in range(n - 1):
                m = _turning_values(x[i], v[i], x[i + 1], v[i + 1], dt, extra)
                for q in range(m):
                    s = min(max(s + (extra[q] - prev), -rho), rho)
                    prev = extra[q]
                s = min(max(s + (x[i + 1] - prev), -rho), rho)
                prev = x[i + 1]
                cols[j + 1, i + 1] = s
        gram = cols @ cols.T
        rhs = cols @ r
        rms_x, rms_v, rms_r = np.sqrt(np.mean(x * x)), np.sqrt(np.mean(v * v)), np.sqrt(np.mean(r * r))
        lower = np.zeros(p)
        lower[0] = MIN_FRACTION * rms_r / rms_x
        lower[p - 1] = MIN_FRACTION * rms_r / rms_v
        # y = D (theta - lower) >= 0 on the equilibrated normal equations
        d = np.sqrt(np.diag(gram))
        gs = gram / np.outer(d, d)
        cs = (rhs - gram @ lower) / d
        y = _nnls_gram(gs, cs, 3 * p)
        theta = y / d + lower
        res = r - theta @ cols
        params[rec] = theta
        nmse[rec] = np.sum(res * res) / np.sum((r - np.mean(r)) ** 2)
    return params, nmse


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=args.n, seed=0, sink="records", fit=False)
    x, v, r = (np.ascontiguousarray(ens.records[q]) for q in ("x", "v", "r"))
    dt = 0.01
    thresholds = np.max(np.abs(x)) * np.arange(1, N_STOPS + 1) / N_STOPS

    def blh():
        return blh_rs.identify_batch(x, v, r, model="pi", dt=dt, thresholds=thresholds)

    def numba():
        return pi_fit_batch(x, v, r, dt, thresholds)

    ours = blh()
    pi_fit_batch(x[:4], v[:4], r[:4], dt, thresholds)  # compile outside the timing
    theirs, their_nmse = numba()
    assert ours.ok.all()
    # a stop the record never saturates is collinear with x: its weight and a are not
    # identifiable apart, so parameters are compared on the records where every stop is
    identifiable = ~ours.unsaturated.any(axis=1)
    scale = np.max(np.abs(ours.parameters), axis=1, keepdims=True)
    param_diff = float(np.max((np.abs(theirs - ours.parameters) / scale)[identifiable]))
    nmse_diff = float(np.max(np.abs(their_nmse - ours.nmse) / ours.nmse))
    t_blh, med_blh, _ = best_of(blh, args.repeats)
    t_numba, med_numba, _ = best_of(numba, args.repeats)
    print(f"Prandtl-Ishlinskii, {N_STOPS} stops, {args.n} records of case 1 ({os.cpu_count()} threads):")
    print(f"  blh-rs identify_batch      {t_blh:.3f} s (median {med_blh:.3f} s)")
    print(f"  numba, the same fit        {t_numba:.3f} s (median {med_numba:.3f} s), {t_numba / t_blh:.1f}x blh-rs")
    print(
        f"  agreement: nmse {nmse_diff:.1e} relative; parameters {param_diff:.1e} of each record's largest "
        f"on the {identifiable.sum()} records whose stops all saturate"
    )
    path = write_results(
        "compare_memory_fits",
        dict(
            n_records=args.n,
            n_stops=N_STOPS,
            threads=os.cpu_count(),
            rows=[
                dict(name="blh-rs identify_batch(model='pi')", seconds=t_blh, median_seconds=med_blh),
                dict(name="numba, the same fit compiled", seconds=t_numba, median_seconds=med_numba),
            ],
            numba_over_blh=t_numba / t_blh,
            max_parameter_difference=param_diff,
            identifiable_records=int(identifiable.sum()),
            max_nmse_difference=nmse_diff,
        ),
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

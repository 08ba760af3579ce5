"""Same-run comparison of blh-rs against what users would write instead.

The reference workload: the paper's four cases x N samples (default 2000), 5 s records at
dt = 0.01 s under the paper's swept sine, each sample simulated, identified (Chebyshev
3 x 3 restoring-force fit) and summarized (mean and std of x_RMS and of every a_mn). Every
contender gets the same parameter draws (taken from blh-rs's streams, seed 0) and the same
load, and its accuracy is measured in the same run against a converged reference (blh-rs
at 32 RK4 substeps, converged to ~1e-12): the largest relative error over the samples of
x_RMS and of a10 (the physical linear stiffness coefficient).

Contenders:
  1. scipy solve_ivp (RK45, z as a state, switching right-hand side, rtol 1e-6,
     atol 1e-9, max_step dt) per sample, then numpy.linalg.lstsq per sample; timed on
     --ivp-samples samples per case and scaled to N (the per-sample cost is flat);
  2. numba @njit(parallel=True): fixed-step RK4 with the same event location (a cubic
     Hermite first trial, then safeguarded secants on the step length) over samples,
     per-sample numpy lstsq;
  2b. the strong numba contender: the same simulation kernel and the 3 x 3 Chebyshev fit
     compiled as well (normal equations accumulated point by point, Cholesky solve, all
     in one @njit(parallel=True) kernel over samples; no per-sample numpy call), both
     kernels compiled with fastmath=True (contraction to FMA, reassociation and
     vectorized reductions), so its bits depend on the processor, and again without
     fastmath (strict IEEE, as blh-rs) for comparison; its simulation and fit times are
     reported apart;
  3. numpy, all samples advanced together by RK4 with the switching right-hand side
     (no event location; z clipped to the yield surface), per-sample numpy lstsq.

The flop model is frozen at its count for this workload (FLOP_MODEL, 2.08 GFLOP for 4 x
2000 samples at 2 substeps), so that the ratio of blh-rs's time to the flop-bound time
stays comparable across changes. The peak it is divided by is measured in the same run
(`cargo run --release -p blh-benches --example peak_flops`: every core at once runs
independent 256-bit fused multiply-add chains), because a VM's /proc/cpuinfo clock need
not be the clock the cores run at; the nominal peak from that clock (2 FMA pipes x 4
doubles x 2 flops a cycle a core) is reported beside it for comparison with older runs.

Run:  OPENBLAS_NUM_THREADS=1 python benches/compare.py [--n 2000] [--ivp-samples 25]
Writes docs/results/compare.json (benches/provenance.py) and prints the table. Not a test:
nothing asserts a time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

import blh_rs
import numpy as np
from blh_rs import IntegratorOptions, paper_case, run_ensemble
from provenance import write_results

DURATION, DT = 5.0, 0.01
ORDER = (3, 3)
K0 = 4 * math.pi**2
F0, W_L, W_U, T_S = 0.02 * K0, 0.9 * 2 * math.pi, 1.1 * 2 * math.pi, 10.0


def force(t):
    """The paper's sweep ("paper" phase law): f0 sin((w_l + (w_u - w_l) t / T_s) t)."""
    return F0 * np.sin((W_L + (W_U - W_L) * t / T_S) * t)


# ---------------------------------------------------------------- shared post-processing
def a10_from_chebyshev(c, ranges):
    """Physical a10 (coefficient of x^1 v^0) of a Chebyshev surface C (4 x 4) on the
    normalized states u = (x - xm) / xh, w = (v - vm) / vh."""
    xm, xh, vm, vh = ranges
    tx, tv = (np.array([_pad(np.polynomial.chebyshev.cheb2poly(e), m) for e in np.eye(m)]) for m in c.shape)
    norm = tx.T @ c @ tv  # a'_kl on u^k w^l
    k = np.arange(c.shape[0])[:, None]
    l = np.arange(c.shape[1])[None, :]  # noqa: E741 (the paper's index name)
    with np.errstate(invalid="ignore"):
        dx = np.where(k >= 1, k / xh * (-xm / xh) ** np.maximum(k - 1, 0), 0.0)
    return float(np.sum(norm * dx * (-vm / vh) ** l))


def _pad(a, n):
    out = np.zeros(n)
    out[: len(a)] = a
    return out


def lstsq_fit(x, v, r):
    """What a user writes: Chebyshev design on the record's own ranges, numpy lstsq."""
    xm, xh = 0.5 * (x.max() + x.min()), 0.5 * (x.max() - x.min())
    vm, vh = 0.5 * (v.max() + v.min()), 0.5 * (v.max() - v.min())
    a = np.polynomial.chebyshev.chebvander2d((x - xm) / xh, (v - vm) / vh, ORDER)
    c = np.linalg.lstsq(a, r, rcond=None)[0].reshape(ORDER[0] + 1, ORDER[1] + 1)
    return c, (xm, xh, vm, vh)


def identify_all(x, v, r):
    """Per-sample fit + the statistics; returns x_rms and a10 per sample."""
    n = x.shape[0]
    x_rms = np.sqrt(np.mean(x * x, axis=1))
    a10 = np.empty(n)
    cheb = np.empty((n, ORDER[0] + 1, ORDER[1] + 1))
    for i in range(n):
        cheb[i], rng = lstsq_fit(x[i], v[i], r[i])
        a10[i] = a10_from_chebyshev(cheb[i], rng)
    stats = (x_rms.mean(), x_rms.std(), cheb.mean(axis=0), cheb.std(axis=0), a10.mean(), a10.std())
    assert all(np.all(np.isfinite(s)) for s in stats)
    return x_rms, a10


# ---------------------------------------------------------------- contender 1: solve_ivp
def run_solve_ivp(params):
    from scipy.integrate import solve_ivp

    t_eval = np.arange(round(DURATION / DT) + 1) * DT
    xs, vs, rs = [], [], []
    for m, xy, k1, k2, c1, c2 in params:
        dk = k1 - k2

        def rhs(t, y):
            x, v, z = y
            yielding = abs(z) >= xy and z * v > 0
            c = c2 if yielding else c1
            r = k2 * x + dk * z + c * v
            return [v, (F0 * math.sin((W_L + (W_U - W_L) * t / T_S) * t) - r) / m, 0.0 if yielding else v]

        sol = solve_ivp(
            rhs, (0.0, t_eval[-1]), [0.0, 0.0, 0.0], method="RK45", t_eval=t_eval, rtol=1e-6, atol=1e-9, max_step=DT
        )
        x, v, z = sol.y
        z = np.clip(z, -xy, xy)
        yielding = (np.abs(z) >= xy) & (z * v > 0)
        xs.append(x)
        vs.append(v)
        rs.append(k2 * x + dk * z + np.where(yielding, c2, c1) * v)
    return identify_all(np.array(xs), np.array(vs), np.array(rs))


# ---------------------------------------------------------------- contender 2: numba
_numba_kernels: dict = {}


def numba_kernel(fastmath: bool = False):
    """The simulation kernel, compiled once per ``fastmath`` flag."""
    if fastmath in _numba_kernels:
        return _numba_kernels[fastmath]
    import numba as nb

    @nb.njit(inline="always", fastmath=fastmath)
    def deriv(x, v, z, regime, f, m, k2, dk, c1, c2):
        if regime == 0:
            return v, (f - (k2 * x + dk * z + c1 * v)) / m, v
        return v, (f - (k2 * x + dk * z + c2 * v)) / m, 0.0

    @nb.njit(inline="always", fastmath=fastmath)
    def rk4(x, v, z, regime, h, f0, fm, f1, m, k2, dk, c1, c2):
        a1, b1, e1 = deriv(x, v, z, regime, f0, m, k2, dk, c1, c2)
        a2, b2, e2 = deriv(x + 0.5 * h * a1, v + 0.5 * h * b1, z + 0.5 * h * e1, regime, fm, m, k2, dk, c1, c2)
        a3, b3, e3 = deriv(x + 0.5 * h * a2, v + 0.5 * h * b2, z + 0.5 * h * e2, regime, fm, m, k2, dk, c1, c2)
        a4, b4, e4 = deriv(x + h * a3, v + h * b3, z + h * e3, regime, f1, m, k2, dk, c1, c2)
        h6 = h / 6.0
        return (
            x + h6 * (a1 + 2.0 * (a2 + a3) + a4),
            v + h6 * (b1 + 2.0 * (b2 + b3) + b4),
            z + h6 * (e1 + 2.0 * (e2 + e3) + e4),
        )

    @nb.njit(inline="always", fastmath=fastmath)
    def guard(v, z, regime, xy):
        if regime == 0:
            return abs(z) - xy
        return -regime * v

    @nb.njit(inline="always", fastmath=fastmath)
    def load(t):
        return F0 * math.sin((W_L + (W_U - W_L) * t / T_S) * t)

    @nb.njit(parallel=True, fastmath=fastmath)
    def simulate_all(params, node_f, mid_f, substeps, n_out, out_x, out_v, out_r):
        h = DT / substeps
        n_steps = (n_out - 1) * substeps
        for s in nb.prange(params.shape[0]):
            m, xy, k1, k2, c1, c2 = params[s]
            dk = k1 - k2
            x = v = z = 0.0
            regime = 0
            t = 0.0
            f_now = node_f[0]
            on_node = True
            out_x[s, 0] = 0.0
            out_v[s, 0] = 0.0
            out_r[s, 0] = 0.0
            for k in range(n_steps):
                t_target = (k + 1) * h
                while True:
                    hh = t_target - t
                    f_end = node_f[k + 1]
                    f_mid = mid_f[k] if on_node else load(t + 0.5 * hh)
                    xn, vn, zn = rk4(x, v, z, regime, hh, f_now, f_mid, f_end, m, k2, dk, c1, c2)
                    if guard(vn, zn, regime, xy) > 0.0:
                        # blh-rs's event location: a cubic Hermite first trial from the
                        # guard's rates at both ends, then safeguarded secants
                        lo, hi = 0.0, hh
                        g0, g1 = min(guard(v, z, regime, xy), 0.0), guard(vn, zn, regime, xy)
                        yx, yv, yz, f_hi = xn, vn, zn, f_end
                        tol = 4.0 * 2.220446049250313e-16 * (abs(t) + hh)
                        _, a0, e0 = deriv(x, v, z, regime, f_now, m, k2, dk, c1, c2)
                        _, a1, e1 = deriv(xn, vn, zn, regime, f_end, m, k2, dk, c1, c2)
                        d0 = hh * (math.copysign(1.0, z) * e0 if regime == 0 else -regime * a0)
                        d1 = hh * (math.copysign(1.0, zn) * e1 if regime == 0 else -regime * a1)
                        q2 = 3.0 * (g1 - g0) - 2.0 * d0 - d1
                        q3 = 2.0 * (g0 - g1) + d0 + d1
                        u = g0 / (g0 - g1)
                        for _ in range(4):
                            u -= (g0 + u * (d0 + u * (q2 + u * q3))) / (d0 + u * (2.0 * q2 + u * 3.0 * q3))
                        first = u * hh if 0.0 < u < 1.0 else -1.0
                        pa, pg, la, lg = 0.0, g0, hh, g1
                        for it in range(200):
                            if hi - lo <= tol:
                                break
                            if first > 0.0:
                                mm, first = first, -1.0
                            else:
                                mm = la - lg * (la - pa) / (lg - pg)
                                if not (lo < mm < hi and (abs(mm - la) <= 0.5 * abs(la - pa) or it == 0)):
                                    mm = 0.5 * (lo + hi)
                            mm = min(max(mm, lo + 0.25 * tol), hi - 0.25 * tol)
                            fm_ = load(t + mm)
                            tx, tv, tz = rk4(x, v, z, regime, mm, f_now, load(t + 0.5 * mm), fm_, m, k2, dk, c1, c2)
                            g = guard(tv, tz, regime, xy)
                            pa, pg, la, lg = la, lg, mm, g
                            if g >= 0.0:
                                hi, yx, yv, yz, f_hi = mm, tx, tv, tz, fm_
                                if g == 0.0:
                                    break
                            else:
                                lo = mm
                        x, v, z = yx, yv, yz
                        t += hi
                        f_now = f_hi
                        on_node = False
                        if regime == 0:
                            sg = 1 if z > 0.0 else -1
                            z = sg * xy
                            if v * sg > 0.0:
                                regime = sg
                        else:
                            regime = 0
                        continue
                    x, v, z = xn, vn, zn
                    t = t_target
                    f_now = f_end
                    on_node = True
                    break
                if (k + 1) % substeps == 0:
                    i = (k + 1) // substeps
                    c = c1 if regime == 0 else c2
                    out_x[s, i] = x
                    out_v[s, i] = v
                    out_r[s, i] = k2 * x + dk * z + c * v

    _numba_kernels[fastmath] = simulate_all
    return simulate_all


def simulate_numba(params, substeps, fastmath=False):
    """The numba simulation kernel on every sample: records x, v, r (n, T) and its time."""
    kernel = numba_kernel(fastmath)
    n_out = round(DURATION / DT) + 1
    h = DT / substeps
    nodes = np.arange((n_out - 1) * substeps + 1) * h
    node_f, mid_f = force(nodes), force(nodes[:-1] + 0.5 * h)
    n = params.shape[0]
    x, v, r = np.empty((n, n_out)), np.empty((n, n_out)), np.empty((n, n_out))
    t0 = time.perf_counter()
    kernel(np.ascontiguousarray(params), node_f, mid_f, substeps, n_out, x, v, r)
    return x, v, r, time.perf_counter() - t0


def run_numba(params, substeps):
    x, v, r, seconds = simulate_numba(params, substeps)
    _numba_simulation_seconds.append(seconds)
    return identify_all(x, v, r)


_numba_simulation_seconds: list = []


# ---------------------------------------------------------------- contender 2b: numba, fit compiled too
_numba_fit_kernels: dict = {}


def numba_fit_kernel(fastmath: bool = False):
    """The 3 x 3 Chebyshev fit of every record in one parallel kernel: each state mapped to
    [-1, 1] by the record's own range, the 16 basis products by the three-term recurrence,
    the normal equations accumulated point by point, and a Cholesky solve."""
    if fastmath in _numba_fit_kernels:
        return _numba_fit_kernels[fastmath]
    import numba as nb

    p = (ORDER[0] + 1) * (ORDER[1] + 1)
    ni, nj = ORDER[0] + 1, ORDER[1] + 1

    @nb.njit(parallel=True, fastmath=fastmath)
    def fit_all(x, v, r, out_c, out_ranges, out_x_rms):
        n, m = x.shape
        for s in nb.prange(n):
            xs, vs, rs = x[s], v[s], r[s]
            xmin, xmax, vmin, vmax = xs[0], xs[0], vs[0], vs[0]
            sq = 0.0
            for k in range(m):
                xmin = min(xmin, xs[k])
                xmax = max(xmax, xs[k])
                vmin = min(vmin, vs[k])
                vmax = max(vmax, vs[k])
                sq += xs[k] * xs[k]
            out_x_rms[s] = math.sqrt(sq / m)
            xm, xh = 0.5 * (xmax + xmin), 0.5 * (xmax - xmin)
            vm, vh = 0.5 * (vmax + vmin), 0.5 * (vmax - vmin)
            g = np.zeros((p, p))
            b = np.zeros(p)
            tu = np.empty(ni)
            tw = np.empty(nj)
            phi = np.empty(p)
            for k in range(m):
                u = (xs[k] - xm) / xh
                w = (vs[k] - vm) / vh
                tu[0], tw[0] = 1.0, 1.0
                tu[1], tw[1] = u, w
                for i in range(2, ni):
                    tu[i] = 2.0 * u * tu[i - 1] - tu[i - 2]
                for j in range(2, nj):
                    tw[j] = 2.0 * w * tw[j - 1] - tw[j - 2]
                for i in range(ni):
                    for j in range(nj):
                        phi[i * nj + j] = tu[i] * tw[j]
                for a in range(p):
                    pa = phi[a]
                    b[a] += pa * rs[k]
                    for c in range(a, p):
                        g[a, c] += pa * phi[c]
            # Cholesky of the symmetric Gram matrix (upper triangle filled), then two solves
            lo = np.zeros((p, p))
            for i in range(p):
                for j in range(i + 1):
                    acc = g[j, i]
                    for q in range(j):
                        acc -= lo[i, q] * lo[j, q]
                    lo[i, j] = math.sqrt(acc) if i == j else acc / lo[j, j]
            y = np.empty(p)
            for i in range(p):
                acc = b[i]
                for q in range(i):
                    acc -= lo[i, q] * y[q]
                y[i] = acc / lo[i, i]
            for i in range(p - 1, -1, -1):
                acc = y[i]
                for q in range(i + 1, p):
                    acc -= lo[q, i] * out_c[s, q]
                out_c[s, i] = acc / lo[i, i]
            out_ranges[s, 0], out_ranges[s, 1], out_ranges[s, 2], out_ranges[s, 3] = xm, xh, vm, vh

    _numba_fit_kernels[fastmath] = fit_all
    return fit_all


def a10_batch(c, ranges):
    """:func:`a10_from_chebyshev` of every sample at once (no per-sample Python call)."""
    ni, nj = c.shape[1:]
    tx, tv = (np.array([_pad(np.polynomial.chebyshev.cheb2poly(e), m) for e in np.eye(m)]) for m in (ni, nj))
    norm = np.einsum("ki,nkl,lj->nij", tx, c, tv)  # a'_ij on u^i w^j, per sample
    xm, xh, vm, vh = ranges.T
    k = np.arange(ni)[None, :, None]
    l = np.arange(nj)[None, None, :]  # noqa: E741 (the paper's index name)
    with np.errstate(invalid="ignore", divide="ignore"):
        dx = np.where(k >= 1, k / xh[:, None, None] * (-xm / xh)[:, None, None] ** np.maximum(k - 1, 0), 0.0)
        dv = (-vm / vh)[:, None, None] ** l
    return np.sum(norm * dx * dv, axis=(1, 2))


_numba_strong_seconds: list = []


def run_numba_strong(params, substeps, fastmath=True):
    """Simulation kernel, then the compiled fit kernel; returns x_rms and a10 per sample."""
    fit_kernel = numba_fit_kernel(fastmath)
    x, v, r, sim_seconds = simulate_numba(params, substeps, fastmath)
    n = params.shape[0]
    t1 = time.perf_counter()
    p = (ORDER[0] + 1) * (ORDER[1] + 1)
    c, ranges, x_rms = np.empty((n, p)), np.empty((n, 4)), np.empty(n)
    fit_kernel(x, v, r, c, ranges, x_rms)
    c = c.reshape(n, ORDER[0] + 1, ORDER[1] + 1)
    a10 = a10_batch(c, ranges)
    stats = (x_rms.mean(), x_rms.std(), c.mean(axis=0), c.std(axis=0), a10.mean(), a10.std())
    assert all(np.all(np.isfinite(q)) for q in stats)
    t2 = time.perf_counter()
    _numba_strong_seconds.append((sim_seconds, t2 - t1))
    return x_rms, a10


# ---------------------------------------------------------------- contender 3: numpy
def run_numpy(params, substeps):
    m, xy, k1, k2, c1, c2 = (params[:, k].copy() for k in range(6))
    dk = k1 - k2
    n_out = round(DURATION / DT) + 1
    h = DT / substeps
    n = params.shape[0]
    x, v, z = np.zeros(n), np.zeros(n), np.zeros(n)
    xs, vs, rs = np.zeros((n_out, n)), np.zeros((n_out, n)), np.zeros((n_out, n))

    def rhs(x, v, z, f):
        yielding = (np.abs(z) >= xy) & (z * v > 0)
        r = k2 * x + dk * z + np.where(yielding, c2, c1) * v
        return v, (f - r) / m, np.where(yielding, 0.0, v)

    for k in range((n_out - 1) * substeps):
        t = k * h
        f0, fm, f1 = force(t), force(t + 0.5 * h), force(t + h)
        a1, b1, e1 = rhs(x, v, z, f0)
        a2, b2, e2 = rhs(x + 0.5 * h * a1, v + 0.5 * h * b1, z + 0.5 * h * e1, fm)
        a3, b3, e3 = rhs(x + 0.5 * h * a2, v + 0.5 * h * b2, z + 0.5 * h * e2, fm)
        a4, b4, e4 = rhs(x + h * a3, v + h * b3, z + h * e3, f1)
        x = x + h / 6 * (a1 + 2 * (a2 + a3) + a4)
        v = v + h / 6 * (b1 + 2 * (b2 + b3) + b4)
        z = np.clip(z + h / 6 * (e1 + 2 * (e2 + e3) + e4), -xy, xy)
        if (k + 1) % substeps == 0:
            i = (k + 1) // substeps
            yielding = (np.abs(z) >= xy) & (z * v > 0)
            xs[i], vs[i] = x, v
            rs[i] = k2 * x + dk * z + np.where(yielding, c2, c1) * v
    return identify_all(xs.T.copy(), vs.T.copy(), rs.T.copy())


# ---------------------------------------------------------------- blh-rs
def run_blh(n, substeps, n_threads=0, fit=True):
    out = []
    for case in (1, 2, 3, 4):
        res = run_ensemble(
            paper_case(case), n=n, seed=0, options=IntegratorOptions(substeps=substeps), n_threads=n_threads, fit=fit
        )
        if not fit:
            out.append(res)
            continue
        # the statistics of the study: moments of x_RMS and of every coefficient
        x_rms = res.summaries["x_rms"]
        stats = (
            x_rms.mean(),
            x_rms.std(),
            res.chebyshev.mean(axis=0),
            res.chebyshev.std(axis=0),
            res.physical.mean(axis=0),
            res.physical.std(axis=0),
        )
        assert all(np.all(np.isfinite(s)) for s in stats)
        out.append(res)
    return out


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times)), value


def accuracy(x_rms, a10, ref_x, ref_a10):
    return float(np.max(np.abs(x_rms - ref_x) / ref_x)), float(np.max(np.abs(a10 - ref_a10) / np.abs(ref_a10)))


def peak_memory_100k():
    """Peak RSS (VmHWM: ru_maxrss would include the forking parent's pages) of a fresh
    interpreter running a 100,000-sample summaries-only ensemble (case 4, with fits), and
    of one that only imports blh_rs."""
    hwm = "print(next(l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')))\n"
    code = "import blh_rs\nr = blh_rs.run_ensemble(blh_rs.paper_case(4), n=100_000, seed=0)\n" + hwm
    base = "import blh_rs\n" + hwm
    peak = int(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()[-1]
    )
    idle = int(
        subprocess.run([sys.executable, "-c", base], capture_output=True, text=True, check=True).stdout.split()[-1]
    )
    return peak / 1024, idle / 1024


#: the frozen flop count of the workload (4 cases x 2000 samples, 2 substeps), from
#: :func:`flop_estimate` when it was frozen
FLOP_MODEL = 2.08e9


def flop_estimate(n_samples, substeps, n_points=501, p=16):
    """Floating-point operations of the workload, counted from the algorithms: an RK4 step
    of the 6-state system (x, v, z and three energy quadratures) is 4 right-hand sides of
    ~11 flops, 3 stage updates and the combination of 6 states (~120 flops); the
    normal-equations fit builds 18 basis columns (3 flops a value), one (7 x 501) x (501 x
    11) product (2 flops a multiply-add), the residual (16 x 3 flops a point) and p x p
    work (~p^3)."""
    steps = (n_points - 1) * substeps
    simulate = 120 * steps
    fit = 18 * n_points * 3 + 2 * 7 * 11 * n_points + 16 * 3 * n_points + 3 * p**3
    return n_samples * (simulate + fit)


def measured_peak():
    """The cores' FMA peak measured by the ``peak_flops`` example, as its JSON dict
    (``threads``, ``fma_256_gflops``, ``fma_128_gflops``), or None when it cannot run."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    command = ["cargo", "run", "--release", "--quiet", "-p", "blh-benches", "--example", "peak_flops"]
    try:
        done = subprocess.run(command, cwd=root, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as err:
        print(f"peak_flops did not run ({err}); the flop bound uses the nominal peak")
        return None
    peak = json.loads(done.stdout.strip().splitlines()[-1])
    return peak if peak["fma_256_gflops"] is not None else None


#: flops a cycle a core at the nominal AVX2-FMA peak: 2 FMA pipes x 4 doubles x 2 flops
NOMINAL_FLOPS_PER_CYCLE = 16


def cpu_ghz():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("cpu MHz"):
                return float(line.split(":")[1]) / 1000
    except OSError:
        pass
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=2000, help="samples per case (default 2000)")
    ap.add_argument(
        "--ivp-samples",
        type=int,
        default=25,
        help="solve_ivp samples per case actually run (default 25); its time is scaled to --n",
    )
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip", nargs="*", default=[], choices=["solve_ivp", "numba", "numpy", "memory"])
    args = ap.parse_args()
    n = args.n
    n_cores = os.cpu_count()
    print(
        f"blh-rs {blh_rs.__version__}; {platform.processor() or platform.machine()}, {n_cores} cores, {cpu_ghz():.2f} GHz; N = {n} per case"
    )

    # same parameters and reference for everyone
    ref = run_blh(n, substeps=32)
    params = [r.params for r in ref]
    ref_x = np.concatenate([r.summaries["x_rms"] for r in ref])
    ref_a10 = np.concatenate([r.physical[:, 1, 0] for r in ref])
    # the contenders' a10 conversion checked against blh-rs's own physical form
    check = ref[0]
    assert abs(a10_from_chebyshev(check.chebyshev[0], check.ranges[0]) - check.physical[0, 1, 0]) < 1e-9 * abs(
        check.physical[0, 1, 0]
    )

    rows = []

    def add(name, seconds, acc, note=""):
        rows.append(dict(name=name, seconds=seconds, x_rms_max_rel_err=acc[0], a10_max_rel_err=acc[1], note=note))
        print(f"  {name:<44s} {seconds:9.3f} s   x_RMS {acc[0]:.1e}   a10 {acc[1]:.1e}  {note}", flush=True)

    print("timing (best of repeats; accuracy = max relative error over all samples vs 32 substeps):")
    for substeps in (2, 1):
        t_best, t_med, res = best_of(lambda: run_blh(n, substeps), args.repeats)
        x = np.concatenate([r.summaries["x_rms"] for r in res])
        a = np.concatenate([r.physical[:, 1, 0] for r in res])
        add(
            f"blh-rs, {n_cores} threads, {substeps} substep(s)",
            t_best,
            accuracy(x, a, ref_x, ref_a10),
            f"median {t_med:.3f} s",
        )
        if substeps == 2:
            t1, _, _ = best_of(lambda: run_blh(n, substeps, n_threads=1), max(2, args.repeats // 2))
            add(
                f"blh-rs, 1 thread, {substeps} substep(s)",
                t1,
                accuracy(x, a, ref_x, ref_a10),
                f"2-thread speed-up {t1 / t_best:.2f}x",
            )
            t_sim, _, _ = best_of(lambda: run_blh(n, substeps, fit=False), args.repeats)
            rows[-1]["note"] += f"; simulation alone (2 threads, no fit) {t_sim:.3f} s"
            print(f"    simulation alone, {n_cores} threads: {t_sim:.3f} s", flush=True)

    blh_time = rows[0]["seconds"]
    if "numba" not in args.skip:
        run_numba(params[0][:2], 2)  # compile outside the timing
        for substeps in (2, 1):
            _numba_simulation_seconds.clear()
            repeats = max(2, args.repeats // 2)
            t_best, _, res = best_of(lambda: [run_numba(p, substeps) for p in params], repeats)
            x = np.concatenate([r[0] for r in res])
            a = np.concatenate([r[1] for r in res])
            sim = min(sum(_numba_simulation_seconds[i : i + 4]) for i in range(0, len(_numba_simulation_seconds), 4))
            add(
                f"numba parallel RK4 + events, {substeps} substep(s)",
                t_best,
                accuracy(x, a, ref_x, ref_a10),
                f"JIT compile excluded; simulation {sim:.3f} s of it",
            )
    # the strong contender as a user after speed compiles it (fastmath), then strict IEEE
    for fastmath in (True, False) if "numba" not in args.skip else ():
        run_numba_strong(params[0][:2], 2, fastmath)  # compile outside the timing
        # the compiled fit against numpy's lstsq on the same records
        _, a_strong = run_numba_strong(params[0][:50], 2, fastmath)
        _, a_lstsq = run_numba(params[0][:50], 2)
        assert np.max(np.abs(a_strong - a_lstsq) / np.abs(a_lstsq)) < 1e-9
        _numba_strong_seconds.clear()
        repeats = max(2, args.repeats // 2)
        t_best, _, res = best_of(lambda fm=fastmath: [run_numba_strong(p, 2, fm) for p in params], repeats)
        x = np.concatenate([r[0] for r in res])
        a = np.concatenate([r[1] for r in res])
        runs = [_numba_strong_seconds[i : i + 4] for i in range(0, len(_numba_strong_seconds), 4)]
        best_run = min(runs, key=lambda rr: sum(a + b for a, b in rr))
        sim, fit = sum(a for a, _ in best_run), sum(b for _, b in best_run)
        add(
            "numba strong: RK4 + events and the fit compiled, "
            + ("fastmath, 2 substeps" if fastmath else "strict IEEE (no fastmath), 2 substeps"),
            t_best,
            accuracy(x, a, ref_x, ref_a10),
            f"JIT compile excluded; simulation {sim:.3f} s, fit and statistics {fit:.3f} s",
        )
        rows[-1]["simulation_seconds"], rows[-1]["fit_seconds"] = sim, fit
    if "numpy" not in args.skip:
        t0 = time.perf_counter()
        res = [run_numpy(p, 2) for p in params]
        t = time.perf_counter() - t0
        add(
            "numpy vectorized RK4, 2 substeps",
            t,
            accuracy(np.concatenate([r[0] for r in res]), np.concatenate([r[1] for r in res]), ref_x, ref_a10),
            "no event location",
        )
    if "solve_ivp" not in args.skip:
        m = min(args.ivp_samples, n)
        t0 = time.perf_counter()
        res = [run_solve_ivp(p[:m]) for p in params]
        t = (time.perf_counter() - t0) * n / m
        idx = np.concatenate([np.arange(m) + c * n for c in range(4)])
        add(
            "scipy solve_ivp RK45 + lstsq",
            t,
            accuracy(
                np.concatenate([r[0] for r in res]), np.concatenate([r[1] for r in res]), ref_x[idx], ref_a10[idx]
            ),
            f"timed on {m}/case, scaled x{n / m:.0f}",
        )

    # the flop model frozen at its count for 4 x 2000 samples: the ratio stays comparable
    flops = FLOP_MODEL * (n / 2000)
    nominal_peak_gflops = n_cores * NOMINAL_FLOPS_PER_CYCLE * cpu_ghz()
    fma_peak = measured_peak()
    peak_gflops = nominal_peak_gflops if fma_peak is None else fma_peak["fma_256_gflops"]
    flop_bound = flops / (peak_gflops * 1e9)
    nominal_flop_bound = flops / (nominal_peak_gflops * 1e9)
    print(
        f"floating-point work at 2 substeps: {flops / 1e9:.2f} GFLOP; at the cores' "
        f"{'measured' if fma_peak else 'nominal'} AVX2-FMA peak of {peak_gflops:.0f} GFLOP/s that is "
        f"{flop_bound * 1e3:.1f} ms; blh-rs takes {blh_time / flop_bound:.1f}x that "
        f"({flops / blh_time / 1e9:.1f} GFLOP/s); the nominal peak from the cpuinfo clock, "
        f"{nominal_peak_gflops:.0f} GFLOP/s, gives {nominal_flop_bound * 1e3:.1f} ms and {blh_time / nominal_flop_bound:.1f}x"
    )
    memory = None
    if "memory" not in args.skip:
        peak, idle = peak_memory_100k()
        memory = dict(peak_mb=peak, interpreter_and_import_mb=idle)
        print(
            f"peak RSS of a 100,000-sample summaries-only ensemble (case 4, with fits): {peak:.0f} MB ({idle:.0f} MB of it the interpreter and imports)"
        )

    print(
        "\n| contender | time [s] | vs blh-rs | x_RMS max rel. err | a10 max rel. err | note |\n|---|---|---|---|---|---|"
    )
    for r in rows:
        print(
            f"| {r['name']} | {r['seconds']:.3f} | {r['seconds'] / blh_time:.1f}x | {r['x_rms_max_rel_err']:.1e} | {r['a10_max_rel_err']:.1e} | {r['note']} |"
        )
    for r in rows:
        r["vs_blh"] = r["seconds"] / blh_time
    strong = next((r for r in rows if r["name"].startswith("numba strong")), None)
    path = write_results(
        "compare",
        dict(
            machine=dict(
                processor=platform.processor(),
                cores=n_cores,
                ghz=cpu_ghz(),
                python=sys.version.split()[0],
            ),
            n_per_case=n,
            rows=rows,
            blh_seconds=blh_time,
            flops=flops,
            peak_gflops=peak_gflops,
            peak_measured=fma_peak is not None,
            fma_128_gflops=None if fma_peak is None else fma_peak["fma_128_gflops"],
            flop_bound_seconds=flop_bound,
            blh_over_flop_bound=blh_time / flop_bound,
            implied_ghz=peak_gflops / (n_cores * NOMINAL_FLOPS_PER_CYCLE),
            nominal_peak_gflops=nominal_peak_gflops,
            nominal_flop_bound_seconds=nominal_flop_bound,
            blh_over_nominal_flop_bound=blh_time / nominal_flop_bound,
            strong_numba_over_blh=None if strong is None else strong["seconds"] / blh_time,
            memory_100k=memory,
        ),
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The identification classes with memory against numba versions of the same fits, in one
run, on the 2000 records of paper case 1 under the paper's sweep (x_y random).

Prandtl-Ishlinskii: r = a x + sum_k w_k S_rho_k[x] + c v (16 stops on the shared grid
rho_k = k X / 16, X the largest |x| of the batch), with w_k >= 0 and a, c at least 1e-4 of
the record's secant values (docs/theory/memory.md); blh-rs ``identify_batch(...,
model="pi")``. BLH: r = k2 x + (k1 - k2) S_x_y[x] + c(regime) v by separable least squares,
x_y on a grid of 24 points over (0, max|x|] (zoomed towards 0 while its first point is the
best) refined by Brent's method to 1e-6 max|x|, the linear part by a bounded solve, then the
censoring test and the Gauss-Newton standard errors; blh-rs ``identify_batch(...,
model="blh")``. Both blh-rs fits run on every core.

Each numba contender compiles all of its fit in one ``@njit(parallel=True)`` kernel over
the records, with fastmath=True as a user after speed would: the record's path with the
turning points of its cubic Hermite interpolant located once, the stops on it, the normal
equations, a Lawson-Hanson active set on the equilibrated normal equations with its own
small Cholesky solve, and for BLH the same grid and Brent iteration (no per-record numpy
call on the search's path). The fits are checked to agree: on nmse, on the parameters
(for Prandtl-Ishlinskii on the records whose stops all saturate: elsewhere a stop's
weight and a are not identifiable apart, and the two solvers may split them
differently), and for BLH on the standard errors per unit residual (the records are
noise-free, so the residual itself is rounding).

Bouc-Wen (A = 1): r = alpha k x + (1 - alpha) k z + c v, z by RK4 in x along the path
(4 steps a monotone piece), the nonlinear parameters by Nelder-Mead from three starts in
the constraint-keeping coordinates, the linear ones by the bounded solve at each trial;
blh-rs ``identify_batch(..., model="bouc_wen")`` on the first ``--n-bouc-wen`` records (a
search costs about 0.1 s a record). The numba kernel runs the same simplex moves and tests;
the two are checked to agree on nmse and on the parameters.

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
def _cholesky_solve(g, c, idx, m):
    """Solves the m x m block g[idx][:, idx] s = c[idx]; s is None-free: returns (ok, s)."""
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            acc = g[idx[i], idx[j]]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return False, L[0]
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    s = np.empty(m)
    for i in range(m):
        acc = c[idx[i]]
        for k in range(i):
            acc -= L[i, k] * s[k]
        s[i] = acc / L[i, i]
    for i in range(m - 1, -1, -1):
        acc = s[i]
        for k in range(i + 1, m):
            acc -= L[k, i] * s[k]
        s[i] = acc / L[i, i]
    return True, s


@njit(cache=True, fastmath=True)
def _nonnegative(gram, rhs):
    """min ||A b - r|| subject to b >= 0 from the normal equations (Lawson-Hanson on the
    equilibrated Gram matrix; zero columns stay at 0). Returns (b, free)."""
    p = rhs.shape[0]
    inv = np.zeros(p)
    for j in range(p):
        if gram[j, j] > 0.0:
            inv[j] = 1.0 / np.sqrt(gram[j, j])
    g = gram * np.outer(inv, inv)
    c = rhs * inv
    y = np.zeros(p)
    free = np.zeros(p, np.bool_)
    tol = 1e-12 * max(1.0, np.max(np.abs(c)))
    idx = np.empty(p, np.int64)
    for _ in range(3 * p + 10):
        j, best = -1, tol
        for i in range(p):
            if not free[i] and inv[i] > 0.0:
                w = c[i]
                for k in range(p):
                    w -= g[i, k] * y[k]
                if w > best:
                    j, best = i, w
        if j < 0:
            break
        free[j] = True
        for _inner in range(p + 1):
            m = 0
            for k in range(p):
                if free[k]:
                    idx[m] = k
                    m += 1
            ok, s = _cholesky_solve(g, c, idx, m)
            if not ok:
                free[j] = False
                break
            if np.all(s > 0.0):
                y[:] = 0.0
                for q in range(m):
                    y[idx[q]] = s[q]
                break
            alpha, leaving = np.inf, idx[0]
            for q in range(m):
                if s[q] <= 0.0:
                    a = y[idx[q]] / (y[idx[q]] - s[q])
                    if a < alpha:
                        alpha, leaving = a, idx[q]
            for q in range(m):
                k = idx[q]
                y[k] += alpha * (s[q] - y[k])
                if k == leaving or y[k] <= 0.0:
                    y[k] = 0.0
                    free[k] = False
    return y * inv, free


@njit(cache=True, fastmath=True)
def _turning_path(x, v, dt):
    n = x.shape[0]
    values = np.empty(3 * n)
    index = np.empty(n, np.int64)
    extra = np.empty(2)
    values[0] = x[0]
    index[0] = 0
    m = 1
    for i in range(n - 1):
        k = _turning_values(x[i], v[i], x[i + 1], v[i + 1], dt, extra)
        for q in range(k):
            values[m] = extra[q]
            m += 1
        values[m] = x[i + 1]
        index[i + 1] = m
        m += 1
    return values[:m], index


@njit(cache=True, fastmath=True)
def _stop(values, index, rho, out):
    s, prev, nxt = 0.0, values[0], 0
    n = out.shape[0]
    for j in range(values.shape[0]):
        s = min(max(s + (values[j] - prev), -rho), rho)
        prev = values[j]
        if nxt < n and index[nxt] == j:
            out[nxt] = s
            nxt += 1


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
        values, index = _turning_path(x, v, dt)
        for j in range(k):
            _stop(values, index, thresholds[j], cols[j + 1])
        gram = cols @ cols.T
        rhs = cols @ r
        rms_x, rms_v, rms_r = np.sqrt(np.mean(x * x)), np.sqrt(np.mean(v * v)), np.sqrt(np.mean(r * r))
        lower = np.zeros(p)
        lower[0] = MIN_FRACTION * rms_r / rms_x
        lower[p - 1] = MIN_FRACTION * rms_r / rms_v
        # theta - lower >= 0
        theta = _nonnegative(gram, rhs - gram @ lower)[0] + lower
        res = r - theta @ cols
        params[rec] = theta
        nmse[rec] = np.sum(res * res) / np.sum((r - np.mean(r)) ** 2)
    return params, nmse


@njit(cache=True, fastmath=True)
def _blh_gram(x, v, r, z, xy):
    """Normal equations of the columns x, z, v (elastic), v (yielding) at x_y, and r^T r."""
    g = np.zeros((4, 4))
    b = np.zeros(4)
    rr = 0.0
    for i in range(x.shape[0]):
        xi, zi, vi, ri = x[i], z[i], v[i], r[i]
        g[0, 0] += xi * xi
        g[0, 1] += xi * zi
        g[1, 1] += zi * zi
        b[0] += xi * ri
        b[1] += zi * ri
        rr += ri * ri
        q = 3 if (abs(zi) >= xy and vi * zi >= 0.0) else 2
        g[0, q] += xi * vi
        g[1, q] += zi * vi
        g[q, q] += vi * vi
        b[q] += vi * ri
    for i in range(4):
        for j in range(i):
            g[i, j] = g[j, i]
    return g, b, rr


@njit(cache=True, fastmath=True)
def _blh_objective(x, v, r, values, index, z, xy):
    _stop(values, index, xy, z)
    g, b, rr = _blh_gram(x, v, r, z, xy)
    beta, _ = _nonnegative(g, b)
    ssr = rr - 2.0 * (beta @ b) + beta @ (g @ beta)
    return max(ssr, 0.0) if np.isfinite(ssr) else np.inf


@njit(cache=True, fastmath=True)
def _blh_inner(x, v, r, values, index, z, xy):
    """(beta, explicit ssr, free) at x_y, with z = S_xy[x] left in z."""
    _stop(values, index, xy, z)
    g, b, _ = _blh_gram(x, v, r, z, xy)
    beta, free = _nonnegative(g, b)
    ssr = 0.0
    for i in range(x.shape[0]):
        yielding = abs(z[i]) >= xy and v[i] * z[i] >= 0.0
        fit = beta[0] * x[i] + beta[1] * z[i] + (beta[3] if yielding else beta[2]) * v[i]
        ssr += (r[i] - fit) ** 2
    return beta, ssr, free


@njit(cache=True, fastmath=True)
def _brent(x, v, r, values, index, z, a, b, tol, max_eval):
    golden = 0.3819660112501051
    a, b = min(a, b), max(a, b)
    u0 = a + golden * (b - a)
    xm = u0
    w = vv = xm
    fx = _blh_objective(x, v, r, values, index, z, xm)
    fw = fv = fx
    evals = 1
    d = e = 0.0
    eps = np.sqrt(2.220446049250313e-16)
    while evals < max_eval:
        m = 0.5 * (a + b)
        tol1 = eps * abs(xm) + tol / 3.0
        tol2 = 2.0 * tol1
        if abs(xm - m) <= tol2 - 0.5 * (b - a):
            break
        use_golden = True
        if abs(e) > tol1:
            rr = (xm - w) * (fx - fv)
            q = (xm - vv) * (fx - fw)
            p = (xm - vv) * q - (xm - w) * rr
            q = 2.0 * (q - rr)
            if q > 0.0:
                p = -p
            else:
                q = -q
            if abs(p) < abs(0.5 * q * e) and p > q * (a - xm) and p < q * (b - xm):
                e = d
                d = p / q
                u = xm + d
                if u - a < tol2 or b - u < tol2:
                    d = tol1 if xm < m else -tol1
                use_golden = False
        if use_golden:
            e = (b - xm) if xm < m else (a - xm)
            d = golden * e
        if abs(d) >= tol1:
            u = xm + d
        elif d > 0.0:
            u = xm + tol1
        else:
            u = xm - tol1
        fu = _blh_objective(x, v, r, values, index, z, u)
        evals += 1
        if fu <= fx:
            if u < xm:
                b = xm
            else:
                a = xm
            vv, fv, w, fw, xm, fx = w, fw, xm, fx, u, fu
        else:
            if u < xm:
                a = u
            else:
                b = u
            if fu <= fw or w == xm:
                vv, fv, w, fw = w, fw, u, fu
            elif fu <= fv or vv == xm or vv == w:
                vv, fv = u, fu
    return xm, evals


@njit(cache=True, fastmath=True)
def _blh_standard_errors(x, v, r, values, index, z, xy, beta, free, ssr):
    n = x.shape[0]
    h = 1e-6 * xy
    q = 1
    for j in range(4):
        if free[j]:
            q += 1
    jac = np.empty((q, n))
    for sign in (1.0, -1.0):
        _stop(values, index, xy + sign * h, z)
        for i in range(n):
            yielding = abs(z[i]) >= xy + sign * h and v[i] * z[i] >= 0.0
            fit = beta[0] * x[i] + beta[1] * z[i] + (beta[3] if yielding else beta[2]) * v[i]
            if sign > 0.0:
                jac[0, i] = fit
            else:
                jac[0, i] = (jac[0, i] - fit) / (2.0 * h)
    _stop(values, index, xy, z)
    row = 1
    pos = np.full(5, -1)
    pos[0] = 0
    for j in range(4):
        if free[j]:
            for i in range(n):
                yielding = abs(z[i]) >= xy and v[i] * z[i] >= 0.0
                if j == 0:
                    jac[row, i] = x[i]
                elif j == 1:
                    jac[row, i] = z[i]
                elif j == 2:
                    jac[row, i] = 0.0 if yielding else v[i]
                else:
                    jac[row, i] = v[i] if yielding else 0.0
            pos[j + 1] = row
            row += 1
    gram = jac @ jac.T
    d = np.sqrt(np.diag(gram))
    cov = np.linalg.inv(gram / np.outer(d, d)) / np.outer(d, d) * (ssr / max(n - q, 1))
    full = np.zeros((5, 5))
    for a in range(5):
        for b in range(5):
            if pos[a] >= 0 and pos[b] >= 0:
                full[a, b] = cov[pos[a], pos[b]]
    var_k1 = full[1, 1] + full[2, 2] + 2.0 * full[1, 2]
    out = np.empty(5)
    for k, val in enumerate((full[0, 0], var_k1, full[1, 1], full[3, 3], full[4, 4])):
        out[k] = np.sqrt(max(val, 0.0))
    return out


@njit(parallel=True, cache=True, fastmath=True)
def blh_fit_batch(xs, vs, rs, dt, grid_points, xtol):
    """(x_y, k1, k2, c1, c2), their standard errors, nmse and censoring of every record."""
    n_rec, n = xs.shape
    params = np.empty((n_rec, 5))
    errors = np.empty((n_rec, 5))
    nmse = np.empty(n_rec)
    censored = np.empty(n_rec, np.bool_)
    for rec in prange(n_rec):
        x, v, r = xs[rec], vs[rec], rs[rec]
        values, index = _turning_path(x, v, dt)
        extent = np.max(np.abs(values))
        z = np.empty(n)
        grid = np.empty(grid_points)
        top = extent
        while True:
            # the grid over (0, top], zoomed towards 0 while its first point is the best
            best, best_value = 0, np.inf
            for i in range(grid_points):
                grid[i] = top * (i + 1) / grid_points
                f = _blh_objective(x, v, r, values, index, z, grid[i])
                if f < best_value:
                    best, best_value = i, f
            if best > 0 or grid[0] <= xtol * extent:
                break
            top = grid[1]
        xy = extent
        cens = top == extent and best == grid_points - 1
        if not cens:
            lo = 0.25 * grid[0] if best == 0 else grid[best - 1]
            hi = grid[min(best + 1, grid_points - 1)]
            found, _ = _brent(x, v, r, values, index, z, lo, hi, xtol * extent, 200)
            j_best = _blh_inner(x, v, r, values, index, z, found)[1]
            j_elastic = _blh_inner(x, v, r, values, index, z, extent)[1]
            tss = np.sum((r - np.mean(r)) ** 2)
            cens = j_elastic - j_best <= 10.0 * j_elastic / (n - 4) + 1e-18 * tss
            if not cens:
                xy = found
        beta, ssr, free = _blh_inner(x, v, r, values, index, z, xy)
        k2, dk, c1, c2 = beta[0], beta[1], beta[2], beta[3]
        params[rec] = (xy, k2 + dk, k2, c1, c2)
        nmse[rec] = ssr / np.sum((r - np.mean(r)) ** 2)
        censored[rec] = cens
        if cens:
            errors[rec] = np.nan
        else:
            errors[rec] = _blh_standard_errors(x, v, r, values, index, z, xy, beta, free, ssr)
    return params, errors, nmse, censored


@njit(cache=True, fastmath=True)
def _bouc_wen_z(values, index, beta, gamma, n_exp, substeps, out):
    """z of the Bouc-Wen law (A = 1) along the path: dz/dx = 1 - (beta sgn(dx) sgn(z) + gamma)
    |z|^n by RK4 in x, ``substeps`` steps over each monotone piece."""
    z, prev, nxt = 0.0, values[0], 0
    m = out.shape[0]
    for j in range(values.shape[0]):
        dx = values[j] - prev
        if dx != 0.0:
            s = 1.0 if dx > 0.0 else -1.0
            h = dx / substeps
            for _ in range(substeps):
                k1 = 1.0 - (beta * s * np.sign(z) + gamma) * abs(z) ** n_exp
                za = z + 0.5 * h * k1
                k2 = 1.0 - (beta * s * np.sign(za) + gamma) * abs(za) ** n_exp
                zb = z + 0.5 * h * k2
                k3 = 1.0 - (beta * s * np.sign(zb) + gamma) * abs(zb) ** n_exp
                zc = z + h * k3
                k4 = 1.0 - (beta * s * np.sign(zc) + gamma) * abs(zc) ** n_exp
                z += h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
        prev = values[j]
        if nxt < m and index[nxt] == j:
            out[nxt] = z
            nxt += 1


@njit(cache=True, fastmath=True)
def _bouc_wen_unpack(t, extent):
    exponent = 1.0 + min(np.exp(min(max(t[2], -30.0), 3.0)), 19.0)
    zu = extent * np.exp(min(max(t[0], -30.0), 30.0))
    ratio = min(max(np.tanh(t[1]), -0.999999), 0.999999)
    total = zu ** (-exponent)
    beta = total / (1.0 + ratio)
    return beta, total - beta, exponent


@njit(cache=True, fastmath=True)
def _bouc_wen_inner(t, x, v, r, values, index, extent, substeps, z):
    """(alpha k, (1 - alpha) k, c) >= 0 at the nonlinear parameters t, and the ssr."""
    beta, gamma, exponent = _bouc_wen_unpack(t, extent)
    _bouc_wen_z(values, index, beta, gamma, exponent, substeps, z)
    g = np.zeros((3, 3))
    b = np.zeros(3)
    for i in range(x.shape[0]):
        row = (x[i], z[i], v[i])
        for a in range(3):
            b[a] += row[a] * r[i]
            for c in range(a, 3):
                g[a, c] += row[a] * row[c]
    for a in range(3):
        for c in range(a):
            g[a, c] = g[c, a]
    lin, _ = _nonnegative(g, b)
    ssr = 0.0
    for i in range(x.shape[0]):
        ssr += (r[i] - (lin[0] * x[i] + lin[1] * z[i] + lin[2] * v[i])) ** 2
    return lin, (ssr if np.isfinite(ssr) else np.inf)


@njit(cache=True, fastmath=True)
def _bouc_wen_search(x0, x, v, r, values, index, extent, substeps, z, max_eval):
    """Nelder-Mead as the Rust fit runs it: step 0.5, ftol 1e-10, the same moves and tests."""
    d = 3
    simplex = np.empty((d + 1, d))
    vals = np.empty(d + 1)
    for i in range(d + 1):
        simplex[i] = x0
        if i > 0:
            simplex[i, i - 1] += 0.5
        vals[i] = _bouc_wen_inner(simplex[i], x, v, r, values, index, extent, substeps, z)[1]
    evals = d + 1
    while True:
        order = np.argsort(vals, kind="mergesort")
        simplex, vals = simplex[order].copy(), vals[order].copy()
        spread = vals[d] - vals[0]
        size = 0.0
        for i in range(1, d + 1):
            size = max(size, np.max(np.abs(simplex[i] - simplex[0])))
        if spread <= 1e-10 * max(abs(vals[0]), 2.2250738585072014e-308) and size <= 1e-7:
            return simplex[0].copy(), vals[0], evals, True
        if size <= 1e-12 or spread <= 1e-300:
            return simplex[0].copy(), vals[0], evals, True
        if evals >= max_eval:
            return simplex[0].copy(), vals[0], evals, False
        centroid = np.zeros(d)
        for i in range(d):
            centroid += simplex[i]
        centroid /= d
        worst = simplex[d].copy()
        reflected = centroid - (worst - centroid)
        fr = _bouc_wen_inner(reflected, x, v, r, values, index, extent, substeps, z)[1]
        evals += 1
        if fr < vals[0]:
            expanded = centroid - 2.0 * (worst - centroid)
            fe = _bouc_wen_inner(expanded, x, v, r, values, index, extent, substeps, z)[1]
            evals += 1
            if fe < fr:
                simplex[d], vals[d] = expanded, fe
            else:
                simplex[d], vals[d] = reflected, fr
        elif fr < vals[d - 1]:
            simplex[d], vals[d] = reflected, fr
        else:
            tc = -0.5 if fr < vals[d] else 0.5
            contracted = centroid + tc * (worst - centroid)
            fc = _bouc_wen_inner(contracted, x, v, r, values, index, extent, substeps, z)[1]
            evals += 1
            if fc < min(vals[d], fr):
                simplex[d], vals[d] = contracted, fc
            else:
                for i in range(1, d + 1):
                    simplex[i] = simplex[0] + 0.5 * (simplex[i] - simplex[0])
                    vals[i] = _bouc_wen_inner(simplex[i], x, v, r, values, index, extent, substeps, z)[1]
                    evals += 1


@njit(parallel=True, cache=True, fastmath=True)
def bouc_wen_fit_batch(xs, vs, rs, dt, starts, substeps, max_eval):
    """(k, alpha, beta, gamma, n, c), nmse and convergence of every record."""
    n_rec, n = xs.shape
    params = np.empty((n_rec, 6))
    nmse = np.empty(n_rec)
    converged = np.empty(n_rec, np.bool_)
    for rec in prange(n_rec):
        x, v, r = xs[rec], vs[rec], rs[rec]
        values, index = _turning_path(x, v, dt)
        extent = np.max(np.abs(values))
        z = np.empty(n)
        best_t, best_f, best_ok = np.zeros(3), np.inf, False
        for k in range(starts.shape[0]):
            x0 = np.array([np.log(starts[k]), 0.0, 0.0])
            t, ft, _, ok = _bouc_wen_search(x0, x, v, r, values, index, extent, substeps, z, max_eval)
            if k == 0 or ft < best_f:
                best_t, best_f, best_ok = t, ft, ok
        beta, gamma, exponent = _bouc_wen_unpack(best_t, extent)
        lin, ssr = _bouc_wen_inner(best_t, x, v, r, values, index, extent, substeps, z)
        k_total = lin[0] + lin[1]
        params[rec] = (k_total, lin[0] / k_total, beta, gamma, exponent, lin[2])
        nmse[rec] = ssr / np.sum((r - np.mean(r)) ** 2)
        converged[rec] = best_ok
    return params, nmse, converged


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--n-bouc-wen", type=int, default=200, help="records of the Bouc-Wen fits (the first ones)")
    ap.add_argument("--bouc-wen-repeats", type=int, default=2)
    args = ap.parse_args()
    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=args.n, seed=0, sink="records", fit=False)
    x, v, r = (np.ascontiguousarray(ens.records[q]) for q in ("x", "v", "r"))
    dt = 0.01
    thresholds = np.max(np.abs(x)) * np.arange(1, N_STOPS + 1) / N_STOPS
    options = blh_rs.identification.LawFitOptions(model="blh", dt=dt)

    def pi_blh():
        return blh_rs.identify_batch(x, v, r, model="pi", dt=dt, thresholds=thresholds)

    def pi_numba():
        return pi_fit_batch(x, v, r, dt, thresholds)

    def blh_blh():
        return blh_rs.identify_batch(x, v, r, model="blh", dt=dt)

    def blh_numba():
        return blh_fit_batch(x, v, r, dt, options.grid_points, options.xtol)

    bw = blh_rs.identification.LawFitOptions(model="bouc_wen", dt=dt)
    xb, vb, rb = (np.ascontiguousarray(q[: args.n_bouc_wen]) for q in (x, v, r))

    def bw_blh():
        return blh_rs.identify_batch(xb, vb, rb, model="bouc_wen", dt=dt)

    def bw_numba():
        return bouc_wen_fit_batch(xb, vb, rb, dt, np.array(bw.starts), bw.z_substeps, bw.max_evaluations)

    # compile outside the timing
    pi_fit_batch(x[:4], v[:4], r[:4], dt, thresholds)
    blh_fit_batch(x[:4], v[:4], r[:4], dt, options.grid_points, options.xtol)
    bouc_wen_fit_batch(x[:2], v[:2], r[:2], dt, np.array(bw.starts), bw.z_substeps, bw.max_evaluations)

    ours = pi_blh()
    theirs, their_nmse = pi_numba()
    assert ours.ok.all()
    # a stop the record never saturates is collinear with x: its weight and a are not
    # identifiable apart, so parameters are compared on the records where every stop is
    identifiable = ~ours.unsaturated.any(axis=1)
    scale = np.max(np.abs(ours.parameters), axis=1, keepdims=True)
    pi_param_diff = float(np.max((np.abs(theirs - ours.parameters) / scale)[identifiable]))
    pi_nmse_diff = float(np.max(np.abs(their_nmse - ours.nmse) / ours.nmse))

    ours_blh = blh_blh()
    their_params, their_errors, their_blh_nmse, their_censored = blh_numba()
    assert ours_blh.ok.all()
    assert np.array_equal(their_censored, ours_blh.censored)
    blh_param_diff = np.max(np.abs(their_params - ours_blh.parameters) / np.abs(ours_blh.parameters), axis=0)
    # noise-free records: the residual is rounding, so the errors are compared per unit of it
    per_unit = ours_blh.standard_errors / np.sqrt(ours_blh.nmse)[:, None]
    their_per_unit = their_errors / np.sqrt(their_blh_nmse)[:, None]
    blh_error_diff = float(np.nanmax(np.abs(their_per_unit - per_unit) / per_unit))
    blh_nmse_diff = float(np.max(np.abs(their_blh_nmse - ours_blh.nmse)))
    true_xy = ens.params[:, blh_rs.PARAMETER_NAMES.index("yield_displacement")]
    blh_xy_error = float(np.max(np.abs(ours_blh.parameters[:, 0] / true_xy - 1.0)))

    ours_bw = bw_blh()
    their_bw, their_bw_nmse, their_bw_converged = bw_numba()
    # a simplex search may take another path from bits that differ (fastmath, the libm
    # pow): records are compared where both reach the same nmse, and the others counted
    bw_rel_nmse = (their_bw_nmse - ours_bw.nmse) / ours_bw.nmse
    bw_same = np.abs(bw_rel_nmse) <= 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        bw_rel = np.abs(their_bw - ours_bw.parameters) / np.abs(ours_bw.parameters)
    bw_rel[ours_bw.parameters == their_bw] = 0.0  # c = 0 at its bound on some records
    bw_nmse_diff = float(np.max(np.abs(bw_rel_nmse[bw_same])))
    bw_param_diff = np.max(bw_rel[bw_same], axis=0)
    bw_converged_alike = int(np.sum(their_bw_converged == (ours_bw.status == 0)))

    # the contenders in turn, round after round: the machine's drift reaches all alike
    contenders = {"pi_blh": pi_blh, "pi_numba": pi_numba, "blh_blh": blh_blh, "blh_numba": blh_numba}
    times = {name: [] for name in contenders}
    for _ in range(args.repeats):
        for name, fn in contenders.items():
            times[name].append(best_of(fn, 1)[0])
    times |= {"bw_blh": [], "bw_numba": []}
    for _ in range(args.bouc_wen_repeats):
        for name, fn in (("bw_blh", bw_blh), ("bw_numba", bw_numba)):
            times[name].append(best_of(fn, 1)[0])
    timings = {name: (min(t), float(np.median(t))) for name, t in times.items()}
    (t_pi, med_pi), (t_pi_nb, med_pi_nb) = timings["pi_blh"], timings["pi_numba"]
    (t_blh, med_blh), (t_blh_nb, med_blh_nb) = timings["blh_blh"], timings["blh_numba"]
    (t_bw, med_bw), (t_bw_nb, med_bw_nb) = timings["bw_blh"], timings["bw_numba"]
    print(f"{args.n} records of case 1 ({os.cpu_count()} threads):")
    print(f"  Prandtl-Ishlinskii, {N_STOPS} stops: blh-rs {t_pi:.3f} s (median {med_pi:.3f} s)")
    print(f"    numba, the same fit {t_pi_nb:.3f} s (median {med_pi_nb:.3f} s), {t_pi_nb / t_pi:.1f}x blh-rs")
    print(
        f"    agreement: nmse {pi_nmse_diff:.1e} relative; parameters {pi_param_diff:.1e} of each record's "
        f"largest on the {identifiable.sum()} records whose stops all saturate"
    )
    print(f"  BLH: blh-rs {t_blh:.3f} s (median {med_blh:.3f} s)")
    print(f"    numba, the same fit {t_blh_nb:.3f} s (median {med_blh_nb:.3f} s), {t_blh_nb / t_blh:.1f}x blh-rs")
    print(
        f"    agreement: parameters {np.array2string(blh_param_diff, precision=1)} relative "
        f"(x_y, k1, k2, c1, c2); nmse {blh_nmse_diff:.1e}; standard errors per unit residual "
        f"{blh_error_diff:.1e}; x_y within {blh_xy_error:.1e} of the truth"
    )
    print(f"  Bouc-Wen, the first {args.n_bouc_wen} records: blh-rs {t_bw:.3f} s (median {med_bw:.3f} s)")
    print(f"    numba, the same fit {t_bw_nb:.3f} s (median {med_bw_nb:.3f} s), {t_bw_nb / t_bw:.1f}x blh-rs")
    print(
        f"    agreement: the same nmse (within 1e-9) on {bw_same.sum()} records, there to {bw_nmse_diff:.1e} "
        f"and the parameters to {np.array2string(bw_param_diff, precision=1)} relative (k, alpha, beta, gamma, "
        f"n, c); elsewhere numba's search ends lower on {np.sum(bw_rel_nmse < -1e-9)}, blh-rs's on "
        f"{np.sum(bw_rel_nmse > 1e-9)}; converged alike on {bw_converged_alike}"
    )
    path = write_results(
        "compare_memory_fits",
        dict(
            n_records=args.n,
            n_stops=N_STOPS,
            threads=os.cpu_count(),
            rows=[
                dict(name="blh-rs identify_batch(model='pi')", seconds=t_pi, median_seconds=med_pi),
                dict(name="numba, the same Prandtl-Ishlinskii fit", seconds=t_pi_nb, median_seconds=med_pi_nb),
                dict(name="blh-rs identify_batch(model='blh')", seconds=t_blh, median_seconds=med_blh),
                dict(name="numba, the same BLH fit", seconds=t_blh_nb, median_seconds=med_blh_nb),
                dict(name="blh-rs identify_batch(model='bouc_wen')", seconds=t_bw, median_seconds=med_bw),
                dict(name="numba, the same Bouc-Wen fit", seconds=t_bw_nb, median_seconds=med_bw_nb),
            ],
            numba_over_blh=t_pi_nb / t_pi,
            max_parameter_difference=pi_param_diff,
            identifiable_records=int(identifiable.sum()),
            max_nmse_difference=pi_nmse_diff,
            blh=dict(
                numba_over_blh=t_blh_nb / t_blh,
                max_parameter_difference=dict(zip(ours_blh.parameter_names, map(float, blh_param_diff))),
                max_nmse_difference=blh_nmse_diff,
                max_nmse=float(ours_blh.nmse.max()),
                max_standard_error_difference=blh_error_diff,
                max_yield_displacement_error=blh_xy_error,
                censored=int(ours_blh.censored.sum()),
            ),
            bouc_wen=dict(
                n_records=args.n_bouc_wen,
                numba_over_blh=t_bw_nb / t_bw,
                same_nmse=int(bw_same.sum()),
                numba_lower=int(np.sum(bw_rel_nmse < -1e-9)),
                blh_lower=int(np.sum(bw_rel_nmse > 1e-9)),
                max_nmse_difference=bw_nmse_diff,
                max_parameter_difference=dict(zip(ours_bw.parameter_names, map(float, bw_param_diff))),
                converged=int((ours_bw.status == 0).sum()),
                converged_alike=bw_converged_alike,
            ),
        ),
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The OpenSees contender of benches/chain.py, run by it in OpenSees's own environment.

Each building is a 1-D model: one node a floor (one DOF, its mass) on a fixed base node;
story i is a zeroLength element of a Parallel material, Steel01 (Fy = k1 x_y, E0 = k1,
b = k2 / k1: the bilinear law with kinematic hardening, isotropic hardening off, which is
the BLH element) and Viscous (c, alpha = 1). The ground motion is a UniformExcitation of
the record (Path time series, linear between samples); Newmark average acceleration with
`substeps` steps per output step, Newton iterations on the displacement increment
(NormDispIncr 1e-12). Story forces come from the elements, so the fit reads what the
model carries. Then the Chebyshev 3 x 3 fit of each story by numpy lstsq, as a user
writes it.

Usage (from benches/chain.py): python opensees_chain.py IN.npz OUT.npz
"""

import sys
import time

import numpy as np

try:
    import openseespy.opensees as ops
except Exception:  # the wheel's own BLAS may need LD_LIBRARY_PATH (see README)
    from openseespylinux import opensees as ops


def building(masses, stories, ag, dt_rec, substeps, n_out, dt_out):
    ops.wipe()
    ops.model("basic", "-ndm", 1, "-ndf", 1)
    n = len(masses)
    ops.node(0, 0.0)
    ops.fix(0, 1)
    for i in range(n):
        ops.node(i + 1, 0.0)
        ops.mass(i + 1, masses[i])
    for i, (_, xy, k1, k2, c1, _) in enumerate(stories):
        ops.uniaxialMaterial("Steel01", 10 * i + 1, k1 * xy, k1, k2 / k1)
        ops.uniaxialMaterial("Viscous", 10 * i + 2, c1, 1.0)
        ops.uniaxialMaterial("Parallel", 10 * i + 3, 10 * i + 1, 10 * i + 2)
        ops.element("zeroLength", i + 1, i, i + 1, "-mat", 10 * i + 3, "-dir", 1)
    ops.timeSeries("Path", 1, "-dt", dt_rec, "-values", *ag)
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", 1e-12, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    drift = np.zeros((n, n_out))
    dvel = np.zeros((n, n_out))
    force = np.zeros((n, n_out))
    h = dt_out / substeps
    for k in range(1, n_out):
        if ops.analyze(substeps, h) != 0:
            raise RuntimeError(f"OpenSees failed at t = {k * dt_out}")
        x = [ops.nodeDisp(i + 1, 1) for i in range(n)]
        v = [ops.nodeVel(i + 1, 1) for i in range(n)]
        for i in range(n):
            drift[i, k] = x[i] - (x[i - 1] if i else 0.0)
            dvel[i, k] = v[i] - (v[i - 1] if i else 0.0)
            force[i, k] = ops.eleResponse(i + 1, "force")[1]
    return drift, dvel, force


def chebyshev_fit(x, v, r, order=(3, 3)):
    xm, xh = 0.5 * (x.max() + x.min()), 0.5 * (x.max() - x.min())
    vm, vh = 0.5 * (v.max() + v.min()), 0.5 * (v.max() - v.min())
    a = np.polynomial.chebyshev.chebvander2d((x - xm) / xh, (v - vm) / vh, order)
    c = np.linalg.lstsq(a, r, rcond=None)[0]
    return float(np.sqrt(np.mean((r - a @ c) ** 2) / np.var(r)))


def main(path_in, path_out):
    d = np.load(path_in)
    params, masses, ag = d["params"], d["masses"], d["ag"]
    dt, substeps, n_out = float(d["dt"]), int(d["substeps"]), int(d["n_out"])
    peaks, eps = [], []
    t_sim = t_fit = 0.0
    for stories in params:
        t0 = time.perf_counter()
        drift, dvel, force = building(masses, stories, ag, dt, substeps, n_out, dt)
        t1 = time.perf_counter()
        eps.append([chebyshev_fit(drift[i], dvel[i], force[i]) for i in range(len(masses))])
        t_fit += time.perf_counter() - t1
        t_sim += t1 - t0
        peaks.append(np.abs(drift).max(axis=1))
    np.savez(path_out, peaks=np.array(peaks), eps=np.array(eps), t_sim=t_sim, t_fit=t_fit, version=ops.version())


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])

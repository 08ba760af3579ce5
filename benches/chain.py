"""Same-run timing of the chain workload: 2000 uncertain three-story BLH buildings (the
`three_story_frame` preset, every story's k1 and x_y scaled by truncated-normal factors,
CV 0.1, adjacent stories correlated at 0.5) under the shipped Northridge record scaled to
PGA 4 m/s^2, 20 s at dt = 0.01 s, simulated and every story identified (Chebyshev 3 x 3
surface from the floor accelerations).

blh-rs runs at its default step (w_max h <= 0.1: 5 RK4 steps per output step for these
buildings, the step at which tests/test_chain.py matches an independent event-driven
scipy integration to 6e-8 of the peak drift), on 1 and 2 threads, best of 3.

The contender is OpenSees (openseespy from PyPI; benches/opensees_chain.py has the model:
Steel01 + Viscous stories, Newmark average acceleration, Newton), at the same 5 steps per
output step and at 20, timed on --opensees-samples buildings and scaled to N (its cost per
building is flat), per process; 2 processes would halve its wall time on 2 cores, so the
table gives that figure too.

Accuracy against a converged reference (blh-rs at w_max h <= 0.00625, 69 steps per
output step, converged to ~1e-9): the largest relative error over the buildings and
stories of the peak drift, and the largest difference of eps.

Run:  python benches/chain.py [--n 2000] [--opensees-samples 20]
          [--opensees-python /path/to/venv/bin/python]
Writes docs/results/chain.json (benches/provenance.py) and prints the table. Not a test:
nothing asserts a time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import blh_rs
import numpy as np
from provenance import write_results

HERE = Path(__file__).resolve().parent
DT, DURATION, PGA = 0.01, 20.0, 4.0


def workload(n: int, **kw):
    frame = blh_rs.three_story_frame()
    law = blh_rs.TruncatedNormal(1.0, 0.1, lower=0.6, upper=1.4)
    rho = 0.5 ** np.abs(np.subtract.outer(np.arange(3), np.arange(3)))
    motion = blh_rs.northridge().scaled(pga=PGA)
    return blh_rs.run_chain_ensemble(
        frame,
        motion,
        random={"k1": law, "yield_displacement": law},
        correlation=rho,
        n=n,
        seed=0,
        duration=DURATION,
        dt=DT,
        identify=True,
        **kw,
    )


def best(f, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def opensees(python: str, params: np.ndarray, substeps: int) -> dict:
    frame = blh_rs.three_story_frame()
    motion = blh_rs.northridge().scaled(pga=PGA)
    t = np.arange(round(DURATION / DT) + 1) * DT
    ag = blh_rs._core.evaluate_load(motion, t)
    with tempfile.TemporaryDirectory() as tmp:
        src, out = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        np.savez(src, params=params, masses=np.array(frame.masses), ag=ag, dt=DT, substeps=substeps, n_out=t.size)
        lib = Path(python).absolute().parent.parent / "lib"  # the venv, not its base interpreter
        env = dict(os.environ)
        # the openseespylinux wheel ships its BLAS beside the module
        env["LD_LIBRARY_PATH"] = ":".join(str(p) for p in lib.glob("python3*/site-packages/openseespylinux/lib"))
        subprocess.run([python, str(HERE / "opensees_chain.py"), src, out], check=True, env=env)
        d = np.load(out)
        return {k: d[k] for k in d.files}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--opensees-samples", type=int, default=20)
    ap.add_argument("--opensees-python", default=None, help="a Python with openseespy installed")
    args = ap.parse_args()

    t2, ens = best(lambda: workload(args.n, sink="summaries", n_threads=2))
    t1, _ = best(lambda: workload(args.n, sink="summaries", n_threads=1), repeat=1)
    m = args.opensees_samples
    ref = workload(m, sink="summaries", n_threads=2, max_mode_step=0.00625)
    rows = [
        dict(
            contender=f"blh-rs, {ens.substeps} steps/output step, 2 threads",
            seconds=t2,
            peak_error=float(np.max(np.abs(ens.peak_drift[:m] / ref.peak_drift - 1))),
            eps_error=float(np.max(np.abs(ens.eps[:m] - ref.eps))),
        ),
        dict(contender="blh-rs, 1 thread", seconds=t1),
    ]
    if args.opensees_python:
        for substeps in (ens.substeps, 20):
            d = opensees(args.opensees_python, ens.params[:m], substeps)
            scale = args.n / m
            rows.append(
                dict(
                    contender=f"OpenSees {d['version']}, {substeps} steps/output step, 1 process",
                    seconds=float((d["t_sim"] + d["t_fit"]) * scale),
                    simulation_seconds=float(d["t_sim"] * scale),
                    fit_seconds=float(d["t_fit"] * scale),
                    seconds_2_processes=float((d["t_sim"] + d["t_fit"]) * scale / 2),
                    peak_error=float(np.max(np.abs(d["peaks"] / ref.peak_drift - 1))),
                    eps_error=float(np.max(np.abs(d["eps"] - ref.eps))),
                )
            )
    print(f"{args.n} three-story buildings x {DURATION:g} s at dt {DT}, simulated and identified")
    for r in rows:
        extra = "".join(f"  {k} {r[k]:.3g}" for k in ("seconds_2_processes", "peak_error", "eps_error") if k in r)
        print(f"  {r['contender']:<52} {r['seconds']:8.3f} s{extra}")
    print(f"  2-thread speed-up of blh-rs: {t1 / t2:.2f}x")
    path = write_results(
        "chain",
        dict(
            n=args.n,
            opensees_samples=m,
            substeps=int(ens.substeps),
            speedup_2_threads=t1 / t2,
            rows=rows,
            python=sys.version.split()[0],
        ),
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

"""Convergence of the event-locating RK4 on the reference case (run: python
benches/convergence.py): the paper's sweep at dt = 0.01 s, max |x - x_ref| / max |x_ref|
against a 256-substep solution, the observed order and the energy residual, per substep
count. Writes docs/results/convergence.json (the table of docs/guide/accuracy.md).
"""

import math

import blh_rs
import numpy as np
from provenance import write_results


def run(substeps: int) -> blh_rs.Record:
    options = blh_rs.IntegratorOptions(substeps=substeps)
    return blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper(), duration=5.0, dt=0.01, options=options)


def main() -> None:
    exact = run(256)
    peak = np.abs(exact.x).max()
    rows, prev = [], None
    for s in (1, 2, 4, 8, 16):
        r = run(s)
        err = float(np.abs(r.x - exact.x).max() / peak)
        summary = r.summary
        residual = summary.input_work - (
            summary.kinetic_energy + summary.stored_energy + summary.viscous_energy + summary.hysteretic_energy
        )
        rows.append(
            dict(
                substeps=s,
                step=0.01 / s,
                x_error=err,
                order=None if prev is None else math.log2(prev / err),
                energy_residual=abs(residual) / summary.input_work,
            )
        )
        prev = err
    path = write_results("convergence", dict(reference_substeps=256, rows=rows))
    for row in rows:
        print(row)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

"""The accuracy figures of docs/theory/chain.md (run: python benches/chain_accuracy.py).

- the error of the default step and its neighbours: the three-story preset under the
  Northridge record at PGA 4 m/s^2 (20 s, dt = 0.01 s) against a run at w_max h <= 0.00625;
- the preset under a harmonic ground motion against the independent event-driven scipy
  integration of tests/test_chain.py (the same oracle the test uses);
- one story under the paper's sweep against the single oscillator's default path;
- each story's eps beside its law's alone under the same drift history.
Writes docs/results/chain_accuracy.json.
"""

import importlib.util
from pathlib import Path

import blh_rs
import numpy as np
from provenance import write_results

ROOT = Path(__file__).resolve().parent.parent


def _scipy_oracle():
    spec = importlib.util.spec_from_file_location("test_chain", ROOT / "tests" / "test_chain.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module._scipy_chain


def mode_step_table() -> list[dict]:
    frame = blh_rs.three_story_frame()
    acc = blh_rs.northridge().scaled(pga=4.0)
    ref = blh_rs.simulate_chain(frame, acc, duration=20.0, max_mode_step=0.00625)
    peak = np.abs(ref.drift).max()
    e_ref = ref.hysteretic_energy[:, -1].sum()
    rows = []
    for step in (0.025, 0.05, 0.1, 0.2, 0.4):
        r = blh_rs.simulate_chain(frame, acc, duration=20.0, max_mode_step=step)
        rows.append(
            dict(
                max_mode_step=step,
                substeps=r.substeps,
                drift_error=float(np.abs(r.drift - ref.drift).max() / peak),
                energy_error=float(abs(r.hysteretic_energy[:, -1].sum() / e_ref - 1)),
            )
        )
    return [dict(reference_substeps=ref.substeps), *rows]


def scipy_reference() -> dict:
    frame = blh_rs.three_story_frame()
    ag = blh_rs.Harmonic(6.0, 2 * np.pi / 0.6)
    t_out = np.round(np.arange(501) * 0.01, 12)
    _, d_ref, switches = _scipy_oracle()(frame.masses, frame.stories, ag, t_out)
    rec = blh_rs.simulate_chain(frame, ag, duration=5.0)
    return dict(
        drift_error=float(np.abs(rec.drift - d_ref).max() / np.abs(d_ref).max()),
        substeps=rec.substeps,
        switches=len(switches),
        same_order=[e[1] for e in rec.events] == [i for _, i in switches],
        max_switch_time_difference=float(
            np.max(np.abs(np.array([e[0] for e in rec.events]) - [s for s, _ in switches]))
        ),
    )


def one_story() -> dict:
    p = blh_rs.BLHParams()
    load = blh_rs.SweptSine.paper()
    sdof = blh_rs.simulate(p, load, duration=5.0)
    rec = blh_rs.simulate_chain(blh_rs.Chain((p.mass,), (p,)), floor_forces=[load], duration=5.0)
    return dict(x_difference=float(np.abs(rec.x[0] - sdof.x).max() / np.abs(sdof.x).max()))


def story_eps() -> dict:
    frame = blh_rs.three_story_frame()
    rec = blh_rs.simulate_chain(frame, blh_rs.KanaiTajimi(pga=8.0, duration=10.0, seed=3))
    stories = [f.eps for f in blh_rs.identify_chain(rec, frame.masses)]
    alone = [f.eps for f in blh_rs.element_fits(rec, frame)]
    return dict(
        story=stories, element=alone, max_relative_difference=float(np.max(np.abs(np.divide(stories, alone) - 1)))
    )


def main() -> None:
    table = mode_step_table()
    out = dict(
        reference_substeps=table[0]["reference_substeps"],
        mode_steps=table[1:],
        scipy=scipy_reference(),
        one_story=one_story(),
        story_eps=story_eps(),
    )
    path = write_results("chain_accuracy", out)
    print(out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

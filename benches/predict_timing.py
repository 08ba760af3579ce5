"""Predicting 2000 identified models of case 1 under 20 s loads.

Run: python benches/predict_timing.py [--repeat 3]
Times blh_rs.simulate_identified (2000 models, dt = 0.01 s, 2 RK4 substeps, 2 threads) for
a Kanai-Tajimi ground motion, band-limited noise and a linear chirp, in both surface forms.
"""

import argparse
import time

import blh_rs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    res = blh_rs.run_ensemble(blh_rs.paper_case(1), n=2000, seed=0)
    loads = {
        "Kanai-Tajimi, pga 1 m/s^2": blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, seed=1), mass=1.0),
        "band-limited noise": blh_rs.BandLimitedNoise(0.3, 3.1, 12.6, seed=1),
        "linear chirp": blh_rs.SweptSine(phase="chirp"),
    }
    for name, load in loads.items():
        for form in ("physical", "chebyshev"):
            ts = []
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                out = blh_rs.simulate_identified(res, load, duration=20.0, form=form)
                ts.append(time.perf_counter() - t0)
            print(f"{name:<28} {form:<10} best {min(ts):6.3f} s   diverged {out.n_diverged}")


if __name__ == "__main__":
    main()

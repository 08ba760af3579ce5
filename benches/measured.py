"""Timing of the measured-data path (run: python benches/measured.py).

- conditioning 2000 measured records of 5 s: one `condition` call per Measurement, and
  one `condition_batch` call (the same arithmetic on (n, T) arrays);
- identifying the conditioned records against identifying the clean ones;
- the 4-level noise study (2000 samples x 1 draw + 200 x 10 nested), Chebyshev and PI;
- the Bouc-Wen class apart (its fit is a nonlinear search): 20 samples, nested 5 x 3.
Best of 3 for the short stages; one run for each study. Writes docs/results/measured.json
(the timings and the noise study's rows, which docs/theory/noise.md quotes).
"""

import time

import blh_rs
import numpy as np
from blh_rs.uq import noise
from provenance import write_results


def best(f, repeat=3):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main():
    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=2000, seed=0, sink="records")
    tests = [
        blh_rs.add_noise(
            blh_rs.Measurement.from_channels(
                t=ens.t,
                acceleration=(ens.records["a"][i], "m/s^2"),
                force=(ens.f, "N"),
                displacement=(ens.records["x"][i], "m"),
                mass=1.0,
            ),
            snr_db=40,
            seed=i,
        )
        for i in range(2000)
    ]
    per_object = best(lambda: [blh_rs.condition(m, method="displacement") for m in tests])
    batch = best(lambda: blh_rs.condition_batch(tests, method="displacement"))
    x, v, r = noise._measure(ens.records, ens.f, 0.01, 40.0, 1, 11)
    cx, cv, cr = noise._measure(ens.records, ens.f, 0.01, float("inf"), 1, 11)
    noisy_fit = best(lambda: blh_rs.identify_batch(x, v, r))
    clean_fit = best(lambda: blh_rs.identify_batch(cx, cv, cr))
    t0 = time.perf_counter()
    st = noise.noise_study(blh_rs.paper_case(1), models=("chebyshev", "prandtl_ishlinskii"))
    study = time.perf_counter() - t0
    t0 = time.perf_counter()
    noise.noise_study(blh_rs.paper_case(1), n=20, nested=(5, 3), models=("bouc_wen",))
    bouc_wen = time.perf_counter() - t0
    print(f"conditioning 2000 records, one condition() each: {per_object:.3f} s")
    print(f"conditioning 2000 records, condition_batch:       {batch:.3f} s")
    print(f"identifying 2000 noisy records: {noisy_fit:.3f} s; clean: {clean_fit:.3f} s")
    print(f"noise study, 4 levels, Chebyshev + PI: {study:.2f} s")
    print(f"noise study, 4 levels, Bouc-Wen, 20 samples, nested 5 x 3: {bouc_wen:.1f} s")
    assert np.isfinite(x).all()

    def by_snr(rows):
        return {("inf" if np.isinf(r["snr_db"]) else f"{r['snr_db']:g}"): r for r in rows}

    write_results(
        "measured",
        dict(
            seconds=dict(
                condition_each=per_object,
                condition_batch=batch,
                identify_noisy=noisy_fit,
                identify_clean=clean_fit,
                noise_study=study,
                noise_study_bouc_wen=bouc_wen,
            ),
            noise=dict(
                C10=by_snr(st.table("C10")),
                eps_chebyshev=by_snr([r for r in st.table("eps") if r["model"] == "chebyshev"]),
                eps_pi=by_snr([r for r in st.table("eps") if r["model"] == "prandtl_ishlinskii"]),
                ridge_chebyshev=by_snr([r for r in st.ridge if r["model"] == "chebyshev"]),
                ridge_pi=by_snr([r for r in st.ridge if r["model"] == "prandtl_ishlinskii"]),
            ),
        ),
    )


if __name__ == "__main__":
    main()

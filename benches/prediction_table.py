"""The prediction example of docs/guide/prediction.md (run: python benches/prediction_table.py):
`blh-rs predict --case 3 --load quake --n 500` as an API call. Case 3 identified under the
paper's sweep, predicted under a 20 s Kanai-Tajimi ground motion of PGA 1 m/s^2 (seed 0)
by the four predictors, each compared with the true BLH ensemble. Writes
docs/results/prediction_table.json.
"""

import blh_rs
from provenance import write_results


def main() -> None:
    quake = blh_rs.BaseExcitation(blh_rs.KanaiTajimi(pga=1.0, duration=20.01, seed=0))
    pred = blh_rs.predict(blh_rs.paper_case(3), quake, n=500, seed=0, duration=20.0)
    rows = {
        name: dict(
            mean_error=c.mean_error,
            std_error=c.std_error,
            coverage=c.coverage,
            ks_xrms=c.ks_xrms,
            true_simulations=c.true_simulations,
            divergent_fraction=c.divergent_fraction,
        )
        for name, c in pred.comparisons.items()
    }
    path = write_results("prediction_table", dict(case=3, pga=1.0, n=500, predictors=rows))
    for name, r in rows.items():
        print(name, r)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

"""The figures the theory pages and guides quote from the test suite's experiments
(run: python benches/tested_figures.py [--only SECTION ...]).

Each experiment is defined once, in the test module that asserts its bounds; this script
runs the same functions and writes what they measured to docs/results/tested_SECTION.json,
so that the pages quote the measured values (with provenance) and the tests keep the bounds.
The campaign section (200 simulated campaigns) takes a few minutes; the others seconds.
"""

import argparse
import sys
from pathlib import Path

import blh_rs
import numpy as np
from provenance import write_results
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import test_campaign
import test_galerkin
import test_measurement
import test_model_classes
import test_prediction


def measurement() -> dict:
    drift = test_measurement.drift_removal_errors()
    del drift["baseline_record"]
    offset = test_measurement.residual_offset_kept()
    return dict(
        drift_removal=drift,
        residual_offset={k: v for k, v in offset.items() if k != "drift"},
        mass_elastic=test_measurement.mass_estimates(),
        mass_yielding=test_measurement.mass_estimates(n_tests=4, amplitude=test_measurement.YIELDING_AMPLITUDE),
    )


def campaign() -> dict:
    prediction = test_campaign.campaign_prediction()
    del prediction["statistics"]
    return dict(bca_coverage=test_campaign.bca_coverage(), prediction=prediction)


def prediction() -> dict:
    return dict(
        self_prediction=test_prediction.self_prediction_errors(),
        galerkin_random_stiffness=test_galerkin.random_stiffness_errors(),
    )


def memory() -> dict:
    return dict(
        stop_grid=test_model_classes.stop_grid_placement(blh_rs.simulate()),
        bouc_wen_recovery=test_model_classes.bouc_wen_recovery(),
    )


def sampling() -> dict:
    """The realized moments of the paper's truncated normal (CV 0.5, bound at 1 % of the
    mean) from scipy's closed form, and the same from blh-rs's own draws."""
    cv, bound = 0.5, 0.01
    a = (bound - 1.0) / cv
    law = stats.truncnorm(a, np.inf, loc=1.0, scale=cv)
    case2 = blh_rs.sample_parameters(blh_rs.paper_case(2), 200_000, seed=0)
    k1 = case2[:, blh_rs.PARAMETER_NAMES.index("k1")]
    k2_nominal = blh_rs.BLHParams().k2
    k1_nominal = blh_rs.BLHParams().k1
    return dict(
        standardized_bound=a,
        mean=float(law.mean()),
        std=float(law.std()),
        cv=float(law.std() / law.mean()),
        rejected_fraction=float(stats.norm.cdf(a)),
        k1_below_k2_closed_form=float(law.cdf(k2_nominal / k1_nominal)),
        k1_below_k2_drawn=float(np.mean(k1 < k2_nominal)),
        draws=case2.shape[0],
        drawn_mean=float(k1.mean() / k1_nominal),
        drawn_std=float(k1.std() / k1_nominal),
    )


SECTIONS = dict(measurement=measurement, campaign=campaign, prediction=prediction, memory=memory, sampling=sampling)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=sorted(SECTIONS), default=sorted(SECTIONS))
    args = ap.parse_args()
    for name in args.only:
        path = write_results(f"tested_{name}", SECTIONS[name]())
        print("wrote", path)


if __name__ == "__main__":
    main()

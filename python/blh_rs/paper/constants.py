"""Constants of the paper's study (the cases, the tables' quantities, the sensitivity
grid and the PCE degrees), in one leaf module that the study, its figures and its
report all read."""

from __future__ import annotations

from ..ensemble import PAPER_CASES

__all__ = [
    "CASE_PARAMETERS",
    "PCE_DEGREES",
    "PCE_TARGETS",
    "SENSITIVITY_DT",
    "SENSITIVITY_DURATION",
    "TABLE5_QUANTITIES",
]

#: Random parameters of each case (docs/theory/sampling.md, the paper's Table 1).
CASE_PARAMETERS: dict[int, tuple[str, ...]] = PAPER_CASES

#: Quantities of the paper's Table 5 and how to read them from an ensemble.
TABLE5_QUANTITIES = ("x_rms", "r_rms", "eps", "a00", "a10", "a01", "a30", "a03")

#: The output steps and durations of the sensitivity study (the paper's Tables 2-4 setting).
SENSITIVITY_DT = (0.005, 0.01, 0.02)
SENSITIVITY_DURATION = (5.0, 10.0)

PCE_TARGETS = ("a10", "a01", "a30")
PCE_DEGREES = (1, 2, 3, 4, 5, 6)

"""The bad-input table, built from the API itself: every public entry point of
``blh_rs`` (functions and constructors) has rows, one per input class that applies to it
(wrong type, out of range, non-finite, wrong shape, contradictory, huge), and a new entry
point without rows fails. Each row asserts the exception type and that the message names
the argument. The command line is included; the Rust core has its own table
(rust/blh/tests/bad_inputs.rs)."""

import functools
import math

import blh_rs
import numpy as np
import pytest
from blh_rs import cli, pce
from blh_rs._result import ItemResults, SingleResult

E = blh_rs.InvalidArgumentError
T = blh_rs.ArgumentTypeError  # also a TypeError
ID = blh_rs.IdentificationError
SF = blh_rs.StudyFileError
MF = blh_rs.ModelFileError


@functools.cache
def rec():
    return blh_rs.simulate(duration=2.0)


@functools.cache
def ens():
    return blh_rs.run_ensemble(blh_rs.paper_case(1), n=6, duration=2.0)


def case1():
    return blh_rs.paper_case(1)


def _chain():
    return blh_rs.Chain((1.0, 1.0), (blh_rs.BLHParams(), blh_rs.BLHParams()))


@functools.cache
def _chain_record():
    return blh_rs.simulate_chain(_chain(), blh_rs.Harmonic(1.0, 3.0), duration=1.0)


def _measured(test="force"):
    t = np.arange(200) * 0.01
    a = np.sin(3 * t)
    if test == "force":
        return blh_rs.Measurement.from_channels(t=t, acceleration=(a, "m/s^2"), force=(np.cos(t), "N"), mass=1.0)
    return blh_rs.Measurement.from_channels(t=t, acceleration=(a, "m/s^2"), base_acceleration=(a / 2, "m/s^2"))


def _rows():
    r = rec
    return {
        "BLHParams": [
            ("wrong type", lambda: blh_rs.BLHParams(k1="big"), T, ["k1", "real number"]),
            ("out of range", lambda: blh_rs.BLHParams(mass=-1.0), E, ["mass", "> 0"]),
            ("non-finite", lambda: blh_rs.BLHParams(c2=math.nan), E, ["c2", "finite"]),
            ("huge int", lambda: blh_rs.BLHParams(k1=10**400), E, ["k1", "too large"]),
            ("wrong shape", lambda: blh_rs.BLHParams.from_array([1, 2, 3]), E, ["a", "6 values"]),
        ],
        "SweptSine": [
            ("wrong type", lambda: blh_rs.SweptSine(phase=3), T, ["phase", "str"]),
            ("unknown name", lambda: blh_rs.SweptSine(phase="linear"), E, ["phase", '"chirp"']),
            ("out of range", lambda: blh_rs.SweptSine(sweep_period=0.0), E, ["sweep_period", "> 0"]),
            (
                "non-finite phase",
                lambda: blh_rs.simulate(load=blh_rs.SweptSine(sweep_period=1e-300)),
                E,
                ["sweep_period", "precision"],
            ),
        ],
        "Harmonic": [
            ("wrong type", lambda: blh_rs.Harmonic("1", 2.0), T, ["amplitude", "real number"]),
            ("out of range", lambda: blh_rs.Harmonic(1.0, -2.0), E, ["omega", ">= 0"]),
            ("non-finite", lambda: blh_rs.Harmonic(math.inf, 2.0), E, ["amplitude", "finite"]),
        ],
        "SampledForce": [
            ("wrong type", lambda: blh_rs.SampledForce("abc", [1, 2, 3]), E, ["times", "numeric"]),
            ("wrong shape", lambda: blh_rs.SampledForce([0, 1, 2], [0, 1]), E, ["values", "length"]),
            ("non-finite", lambda: blh_rs.SampledForce([0, 1, 2], [0, math.nan, 2]), E, ["values", "finite"]),
            ("contradictory", lambda: blh_rs.SampledForce([0, 2, 1], [0, 1, 2]), E, ["times", "increasing"]),
            ("out of range dt", lambda: blh_rs.SampledForce.uniform(-0.1, [1, 2, 3]), E, ["dt", "> 0"]),
            ("outside record", lambda: blh_rs.SampledForce([0, 1], [0, 1]).force([2.0]), E, ["t = 2", "record"]),
        ],
        "BaseExcitation": [
            ("wrong type", lambda: blh_rs.BaseExcitation("quake"), T, ["ground_acceleration", "Load"]),
            ("out of range", lambda: blh_rs.BaseExcitation(blh_rs.ZeroLoad(), mass=-1.0), E, ["mass", "> 0"]),
        ],
        "ZeroLoad": [
            ("arity", lambda: blh_rs.ZeroLoad(1.0), TypeError, ["argument"]),
        ],
        "Load": [
            ("abstract", lambda: blh_rs.Load().force([0.0]), TypeError, ["expected a blh_rs load"]),
        ],
        "BandLimitedNoise": [
            ("wrong type", lambda: blh_rs.BandLimitedNoise(1.0, 1.0, 2.0, n_components=2.5), T, ["n_components"]),
            ("out of range", lambda: blh_rs.BandLimitedNoise(1.0, 2.0, 1.0), E, ["omega_high", "omega_low"]),
            ("huge", lambda: blh_rs.BandLimitedNoise(1e308, 1.0, 2.0), E, ["std", "finite"]),
            (
                "huge seed",
                lambda: blh_rs.BandLimitedNoise(1.0, 1.0, 2.0, seed=2**64),
                E,
                ["seed", "18446744073709551615]"],
            ),
        ],
        "KanaiTajimi": [
            ("wrong type", lambda: blh_rs.KanaiTajimi("big"), T, ["pga", "real number"]),
            ("out of range", lambda: blh_rs.KanaiTajimi(1.0, omega_g=1000.0), E, ["omega_g", "dt"]),
            ("contradictory", lambda: blh_rs.KanaiTajimi(1.0, duration=0.001), E, ["duration", ">= dt"]),
            ("negative realization", lambda: blh_rs.KanaiTajimi(1.0, realization=-1), E, ["realization", "[0, "]),
        ],
        "Distribution": [
            ("abstract", lambda: blh_rs.Distribution().moments(), TypeError, ["expected a blh_rs distribution"]),
        ],
        "TruncatedNormal": [
            ("wrong type", lambda: blh_rs.TruncatedNormal(1.0, 1.0, method=1), T, ["method", "str"]),
            ("out of range", lambda: blh_rs.TruncatedNormal(1.0, 0.0), E, ["std", "> 0"]),
            ("contradictory", lambda: blh_rs.TruncatedNormal(1.0, 1.0, lower=2.0, upper=1.0), E, ["lower", "upper"]),
            ("unknown name", lambda: blh_rs.TruncatedNormal(0.0, 1.0, method="ziggurat"), E, ["method", "inverse_cdf"]),
        ],
        "Uniform": [
            ("wrong type", lambda: blh_rs.Uniform("a", 2.0), TypeError, ["low"]),
            ("contradictory", lambda: blh_rs.Uniform(2.0, 1.0), E, ["high", "> low"]),
            ("non-finite", lambda: blh_rs.Uniform(0.0, math.inf), E, ["high", "finite"]),
        ],
        "LogNormal": [
            ("out of range", lambda: blh_rs.LogNormal(-1.0, 0.5), E, ["median", "> 0"]),
            ("huge", lambda: blh_rs.LogNormal(1.0, 40.0), E, ["sigma_log", "finite"]),
        ],
        "IntegratorOptions": [
            ("wrong type", lambda: blh_rs.IntegratorOptions(substeps=2.0), T, ["substeps", "integer"]),
            ("out of range", lambda: blh_rs.IntegratorOptions(substeps=0), E, ["substeps", "[1, "]),
            ("huge", lambda: blh_rs.IntegratorOptions(max_events=2**70), E, ["max_events", "18446744073709551615]"]),
        ],
        "NormalizationRanges": [
            ("wrong type", lambda: blh_rs.NormalizationRanges("a", 1, 0, 1), T, ["x_mid", "real number"]),
            ("out of range", lambda: blh_rs.NormalizationRanges(0, -1, 0, 1), E, ["x_half", "> 0"]),
            ("non-finite", lambda: blh_rs.NormalizationRanges(0, 1, math.nan, 1), E, ["v_mid", "finite"]),
        ],
        "SurfaceFitOptions": [
            ("wrong type", lambda: blh_rs.SurfaceFitOptions(basis=3), T, ["basis", "str"]),
            (
                "unknown name",
                lambda: blh_rs._core.fit_surface(r().x, r().v, r().r, options=blh_rs.SurfaceFitOptions(basis="x")),
                E,
                ["basis", '"chebyshev"'],
            ),
        ],
        "LawFitOptions": [
            ("wrong type", lambda: blh_rs.LawFitOptions(model=3, dt=0.01), T, ["model", "str"]),
            ("unknown name", lambda: blh_rs.LawFitOptions(model="spring", dt=0.01), E, ["model", "bouc_wen"]),
        ],
        "EnsembleCase": [
            ("wrong type", lambda: blh_rs.EnsembleCase({"k1": blh_rs.Uniform(1, 2)}, base="nominal"), T, ["base"]),
            ("wrong type of laws", lambda: blh_rs.EnsembleCase([1, 2]), T, ["random", "mapping"]),
            ("unknown name", lambda: blh_rs.EnsembleCase({"k3": blh_rs.Uniform(1, 2)}), E, ["k3", "k1"]),
            (
                "contradictory",
                lambda: blh_rs.EnsembleCase({"xy": blh_rs.Uniform(0.01, 0.02), "x_y": blh_rs.Uniform(0.01, 0.02)}),
                E,
                ["xy", "x_y", "once"],
            ),
        ],
        "paper_case": [
            ("wrong type", lambda: blh_rs.paper_case(1, nominal="reference"), T, ["nominal", "BLHParams"]),
            ("out of range", lambda: blh_rs.paper_case(5), E, ["case", "1, 2, 3, 4"]),
            ("out of range cv", lambda: blh_rs.paper_case(1, cv=-0.5), E, ["cv", "> 0"]),
            ("out of range fraction", lambda: blh_rs.paper_case(1, lower_fraction=1.5), E, ["lower_fraction"]),
        ],
        "sample_parameters": [
            ("wrong type", lambda: blh_rs.sample_parameters("case 1", 3), T, ["case", "EnsembleCase"]),
            ("out of range", lambda: blh_rs.sample_parameters(case1(), 0), E, ["n", "[1, "]),
            ("huge", lambda: blh_rs.sample_parameters(case1(), 2**62), E, ["n", "GiB"]),
        ],
        "simulate": [
            ("wrong type", lambda: blh_rs.simulate("params"), T, ["params", "BLHParams"]),
            ("wrong type load", lambda: blh_rs.simulate(load="sine"), T, ["load", "Load"]),
            ("wrong type options", lambda: blh_rs.simulate(options="fast"), T, ["options", "IntegratorOptions"]),
            ("out of range", lambda: blh_rs.simulate(duration=-1.0), E, ["duration", "> 0"]),
            ("non-finite", lambda: blh_rs.simulate(dt=math.nan), E, ["dt", "finite"]),
            ("contradictory", lambda: blh_rs.simulate(duration=1.0, dt=2.0), E, ["dt", "<= duration"]),
            ("huge", lambda: blh_rs.simulate(duration=1e300, dt=1e-300), E, ["dt", "more memory"]),
        ],
        "run_ensemble": [
            ("wrong type", lambda: blh_rs.run_ensemble(case1(), n=2, options="fast"), T, ["options"]),
            ("wrong type progress", lambda: blh_rs.run_ensemble(case1(), n=2, progress=3), T, ["progress", "callable"]),
            ("out of range start", lambda: blh_rs.run_ensemble(case1(), n=2, start=-1), E, ["start", "[0, "]),
            ("huge chunk", lambda: blh_rs.run_ensemble(case1(), n=2, chunk_size=2**64), E, ["chunk_size"]),
            ("huge n", lambda: blh_rs.run_ensemble(case1(), n=2**62), E, ["invalid n", "GiB"]),
            ("wrong shape", lambda: blh_rs.run_ensemble(np.ones((3, 5))), E, ["params", "(n, 6)"]),
            ("unknown name", lambda: blh_rs.run_ensemble(case1(), n=2, sink="zarr"), E, ["sink", "summaries"]),
            ("contradictory", lambda: blh_rs.run_ensemble([blh_rs.BLHParams()], n=2), E, ["n", "exceeds"]),
        ],
        "accumulate_ensemble": [
            ("wrong type", lambda: blh_rs.accumulate_ensemble("case", n=10), T, ["parameters", "EnsembleCase"]),
            ("out of range", lambda: blh_rs.accumulate_ensemble(case1(), n=10, block_size=0), E, ["block_size"]),
            ("out of range q", lambda: blh_rs.accumulate_ensemble(case1(), n=10, quantiles=(2.0,)), E, ["quantiles"]),
            ("wrong type client", lambda: blh_rs.accumulate_ensemble(case1(), n=10, client=3), E, ["client"]),
        ],
        "identify": [
            ("wrong type", lambda: blh_rs.identify(r().x, r().v, r().r, model=3), T, ["model", "str"]),
            ("wrong shape", lambda: blh_rs.identify(r().x, r().v[:-1], r().r), E, ["v", "length"]),
            (
                "non-finite",
                lambda: blh_rs.identify(np.where(np.arange(201) == 9, np.nan, r().x), r().v, r().r),
                E,
                ["x[9]"],
            ),
            ("out of range", lambda: blh_rs.identify(r().x, r().v, r().r, order=(3, 11)), E, ["order_v", "[0, 10]"]),
            (
                "contradictory ranges",
                lambda: blh_rs.identify(r().x, r().v, r().r, ranges=(1, 0, -1, 1)),
                E,
                ["ranges", "below"],
            ),
            ("huge", lambda: blh_rs.identify(r().x, r().v, 1e300 * r().r), E, ["r", "rescale"]),
            ("tiny", lambda: blh_rs.identify(1e-310 * r().x, r().v, r().r), ID, ["zero range of x"]),
            ("unknown name", lambda: blh_rs.identify(r().x, r().v, r().r, basis="legendre"), E, ["basis", "chebyshev"]),
        ],
        "identify_batch": [
            ("wrong type", lambda: blh_rs.identify_batch([r().x], [r().v], [r().r], basis=1), T, ["basis", "str"]),
            ("wrong shape", lambda: blh_rs.identify_batch(r().x, r().v, r().r), E, ["x", "2-dimensional"]),
        ],
        "select_order": [
            (
                "out of range",
                lambda: blh_rs.select_order(r().x, r().v, r().r, holdout_fraction=1.5),
                E,
                ["holdout_fraction"],
            ),
        ],
        "select_n_stops": [
            ("wrong type", lambda: blh_rs.select_n_stops(r().x, r().v, r().r, dt="0.01"), T, ["dt", "real number"]),
        ],
        "select_ridge": [
            (
                "out of range",
                lambda: blh_rs.select_ridge(r().x, r().v, r().r, candidates=(-1.0,)),
                E,
                ["candidates", ">= 0"],
            ),
            ("wrong type", lambda: blh_rs.select_ridge(r().x, r().v, r().r, folds=2.5), T, ["folds", "integer"]),
            (
                "not a linear class",
                lambda: blh_rs.select_ridge(r().x, r().v, r().r, model="blh", dt=0.01),
                E,
                ["model", "linear classes"],
            ),
            ("missing dt", lambda: blh_rs.select_ridge(r().x, r().v, r().r, model="pi"), E, ["dt", "sampling step"]),
            (
                "hold-out out of range",
                lambda: blh_rs.select_ridge(r().x, r().v, r().r, model="pi", dt=0.01, holdout_fraction=0.95),
                E,
                ["holdout_fraction", "(0, 0.9)"],
            ),
        ],
        "threshold_grid": [
            ("wrong type", lambda: blh_rs.threshold_grid(2.5, 0.1), T, ["n_stops", "integer"]),
            ("out of range", lambda: blh_rs.threshold_grid(0, 0.1), E, ["n_stops", "[1, "]),
        ],
        "simulate_identified": [
            ("wrong type", lambda: blh_rs.simulate_identified(ens(), "sine"), T, ["load", "Load"]),
            ("wrong type models", lambda: blh_rs.simulate_identified("models", blh_rs.ZeroLoad()), E, ["models"]),
            (
                "unknown name",
                lambda: blh_rs.simulate_identified(ens(), blh_rs.ZeroLoad(), realizations="each"),
                E,
                ["realizations"],
            ),
        ],
        "compare": [
            ("wrong shape", lambda: blh_rs.compare(np.zeros(5), np.zeros((2, 5))), E, ["truth", "2-dimensional"]),
            (
                "contradictory",
                lambda: blh_rs.compare(np.zeros((3, 5)), np.zeros((2, 4))),
                E,
                ["predicted", "like the truth"],
            ),
        ],
        "predict": [
            ("wrong type", lambda: blh_rs.predict(case1(), "quake"), T, ["load", "Load"]),
            (
                "unknown name",
                lambda: blh_rs.predict(case1(), blh_rs.ZeroLoad(), predictors=("oracle",)),
                E,
                ["predictors"],
            ),
        ],
        "save_model": [
            ("wrong type", lambda: blh_rs.save_model("fit", "/tmp/x.json"), E, ["fit"]),
        ],
        "load_model": [
            ("missing", lambda: blh_rs.load_model("/nonexistent/model.json"), MF, ["/nonexistent/model.json"]),
        ],
        "load_study": [
            ("missing", lambda: blh_rs.load_study("/nonexistent/study.npz"), SF, ["/nonexistent/study.npz", "no such"]),
        ],
        "Accelerogram": [
            ("unknown unit", lambda: blh_rs.Accelerogram.from_values(0.01, [0, 1, 0], unit="gal"), E, ["unit", "g"]),
            ("out of range dt", lambda: blh_rs.Accelerogram.from_values(-0.01, [0, 1, 0], unit="g"), E, ["dt", "> 0"]),
            ("wrong type", lambda: blh_rs.Accelerogram([0, 1], [0, 1], unit=9.81), T, ["unit", "str"]),
        ],
        "Measurement": [
            ("unknown test", lambda: blh_rs.Measurement(np.arange(10.0), np.zeros(10), "shake"), E, ["test", "force"]),
            ("missing channel", lambda: blh_rs.Measurement(np.arange(10.0), np.zeros(10), "force"), E, ["force"]),
            (
                "no unit",
                lambda: blh_rs.Measurement.from_channels(dt=0.01, acceleration=np.zeros(10)),
                E,
                ["acceleration", "(values, unit)"],
            ),
            (
                "wrong shape",
                lambda: blh_rs.Measurement.from_channels(
                    dt=0.01, acceleration=(np.zeros(10), "g"), force=(np.zeros(9), "N")
                ),
                E,
                ["force", "length"],
            ),
            (
                "non-uniform t",
                lambda: blh_rs.Measurement(
                    np.r_[0, np.cumsum(np.arange(1, 10.0))], np.zeros(10), "base", base_acceleration=np.zeros(10)
                ),
                E,
                ["t", "uniformly"],
            ),
        ],
        "add_noise": [
            ("wrong type", lambda: blh_rs.add_noise("m", snr_db=20), T, ["measurement", "Measurement"]),
            ("non-finite", lambda: blh_rs.add_noise(_measured(), snr_db=math.nan), E, ["snr_db"]),
        ],
        "condition": [
            ("unknown method", lambda: blh_rs.condition(_measured(), method="magic"), E, ["method", "baseline"]),
            (
                "out of range",
                lambda: blh_rs.condition(_measured(), method="highpass", highpass_hz=1e6),
                E,
                ["highpass_hz", "Nyquist"],
            ),
            ("no displacement", lambda: blh_rs.condition(_measured(), method="displacement"), E, ["displacement"]),
        ],
        "condition_batch": [
            ("empty", lambda: blh_rs.condition_batch([]), E, ["measurements", "non-empty"]),
            ("mixed", lambda: blh_rs.condition_batch([_measured(), _measured("base")]), E, ["measurements", "shares"]),
        ],
        "estimate_mass": [
            ("base test", lambda: blh_rs.estimate_mass(_measured(test="base")), E, ["base-driven", "r / m"]),
        ],
        "read_at2": [
            (
                "missing",
                lambda: blh_rs.read_at2("/nonexistent/x.AT2"),
                blh_rs.MeasurementFileError,
                ["/nonexistent/x.AT2"],
            ),
        ],
        "northridge": [
            ("arity", lambda: blh_rs.northridge("other"), TypeError, ["argument"]),
        ],
        "read_csv": [
            (
                "missing",
                lambda: blh_rs.read_csv("/nonexistent/x.csv"),
                blh_rs.MeasurementFileError,
                ["/nonexistent/x.csv"],
            ),
        ],
        "read_npz": [
            (
                "missing",
                lambda: blh_rs.read_npz("/nonexistent/x.npz"),
                blh_rs.MeasurementFileError,
                ["/nonexistent/x.npz"],
            ),
        ],
        "Chain": [
            ("wrong type", lambda: blh_rs.Chain((1.0,), ("story",)), E, ["stories", "BLHParams"]),
            ("contradictory", lambda: blh_rs.Chain((1.0, 2.0), (blh_rs.BLHParams(),)), E, ["stories", "2 floors"]),
            ("out of range", lambda: blh_rs.Chain((-1.0,), (blh_rs.BLHParams(),)), E, ["masses", "> 0"]),
        ],
        "simulate_chain": [
            ("wrong type", lambda: blh_rs.simulate_chain("building"), T, ["chain", "Chain"]),
            ("no load", lambda: blh_rs.simulate_chain(_chain()), E, ["base_acceleration"]),
            (
                "wrong shape",
                lambda: blh_rs.simulate_chain(_chain(), floor_forces=[None]),
                E,
                ["floor_forces", "2 floors"],
            ),
        ],
        "identify_chain": [
            ("wrong type", lambda: blh_rs.identify_chain("record", (1.0,)), T, ["record", "ChainRecord"]),
        ],
        "element_fits": [
            ("wrong type", lambda: blh_rs.element_fits(_chain_record(), "frame"), E, ["chain", "Chain"]),
            ("wrong record", lambda: blh_rs.element_fits("record", _chain()), T, ["record", "ChainRecord"]),
        ],
        "element_force": [
            (
                "wrong type",
                lambda: blh_rs.element_force("p", [0.0, 1.0], [0.0, 1.0], dt=0.01),
                T,
                ["params", "BLHParams"],
            ),
            (
                "shape mismatch",
                lambda: blh_rs.element_force(blh_rs.BLHParams(), [0.0, 1.0], [0.0], dt=0.01),
                E,
                ["v", "shape"],
            ),
            (
                "bad dt",
                lambda: blh_rs.element_force(blh_rs.BLHParams(), [0.0, 1.0], [0.0, 1.0], dt=-1.0),
                E,
                ["dt", "> 0"],
            ),
            (
                "not finite",
                lambda: blh_rs.element_force(blh_rs.BLHParams(), [0.0, np.nan], [0.0, 1.0], dt=0.01),
                E,
                ["x", "finite"],
            ),
        ],
        "run_chain_ensemble": [
            ("wrong type", lambda: blh_rs.run_chain_ensemble(_chain(), "quake", random={}), T, ["base_acceleration"]),
            (
                "bad sink",
                lambda: blh_rs.run_chain_ensemble(_chain(), blh_rs.Harmonic(1, 1), random={}, sink="disk"),
                E,
                ["sink", "summaries"],
            ),
            (
                "params of the wrong shape",
                lambda: blh_rs.run_chain_ensemble(_chain(), blh_rs.Harmonic(1, 1), params=np.ones((4, 3, 6))),
                E,
                ["params", "(n, 2, 6)"],
            ),
            (
                "params and random",
                lambda: blh_rs.run_chain_ensemble(
                    _chain(),
                    blh_rs.Harmonic(1, 1),
                    params=np.ones((4, 2, 6)),
                    random={"k1": blh_rs.TruncatedNormal(1.0, 0.1, lower=0.5, upper=1.5)},
                ),
                E,
                ["random", "not both"],
            ),
            (
                "bad mode step",
                lambda: blh_rs.run_chain_ensemble(_chain(), blh_rs.Harmonic(1, 1), random={}, max_mode_step=0.0),
                E,
                ["max_mode_step", "(0, 2]"],
            ),
            (
                "contradictory",
                lambda: blh_rs.run_chain_ensemble(_chain(), blh_rs.Harmonic(1, 1), random={}, correlation=np.eye(3)),
                E,
                ["correlation", "(2, 2)"],
            ),
            (
                "not positive definite",
                lambda: blh_rs.run_chain_ensemble(
                    _chain(), blh_rs.Harmonic(1, 1), random={}, correlation=[[1.0, 2.0], [2.0, 1.0]]
                ),
                E,
                ["correlation", "positive definite"],
            ),
        ],
        "story_forces": [
            ("wrong shape", lambda: blh_rs.story_forces(_chain_record(), [[1.0]]), E, ["masses", "1-dimensional"]),
            ("law-count mismatch", lambda: blh_rs.story_forces(_chain_record(), [1.0]), E, ["masses", "2 floors"]),
            (
                "floor forces of the wrong shape",
                lambda: blh_rs.story_forces(_chain_record(), [1.0, 1.0], floor_forces=np.zeros((2, 7))),
                E,
                ["floor_forces", "(2, 101)"],
            ),
        ],
        "three_story_frame": [
            ("arity", lambda: blh_rs.three_story_frame(3), TypeError, ["argument"]),
        ],
        "write_report": [
            ("wrong type", lambda: blh_rs.write_report("study", "/tmp"), E, ["study"]),
        ],
    }


ROWS = _rows()

#: result types and their parts are built by the package, not by callers
BUILT_BY_THE_PACKAGE = {"Events", "Summary"}


def _entry_points():
    out = []
    for name in blh_rs.__all__:
        obj = getattr(blh_rs, name)
        if not callable(obj) or (isinstance(obj, type) and issubclass(obj, BaseException)):
            continue
        if isinstance(obj, type) and issubclass(obj, (ItemResults, SingleResult)):
            continue
        out.append(name)
    return out


def test_every_public_entry_point_has_rows():
    missing = sorted(set(_entry_points()) - set(ROWS) - BUILT_BY_THE_PACKAGE)
    assert not missing, f"entry points without bad-input rows: {missing}"
    assert sum(len(v) for v in ROWS.values()) >= 120


CASES = [(f"{ep}: {label}", call, exc, words) for ep, rows in ROWS.items() for label, call, exc, words in rows]


@pytest.mark.parametrize("label, call, exc, words", CASES, ids=[c[0] for c in CASES])
def test_each_bad_input_gets_a_typed_error_naming_the_argument(label, call, exc, words):
    with pytest.raises(exc) as info:
        call()
    msg = str(info.value)
    for w in words:
        assert w in msg, f"{label}: {w!r} not in {msg!r}"
    if exc is not TypeError:
        assert isinstance(info.value, blh_rs.BlhError)


def test_type_errors_are_both_type_errors_and_argument_errors():
    with pytest.raises(TypeError) as info:
        blh_rs.simulate(load="quake")
    assert isinstance(info.value, blh_rs.InvalidArgumentError) and info.value.parameter == "load"


STUDY_FILES = {
    "empty": b"",
    "random bytes": bytes(range(256)) * 4,
    "truncated archive": b"PK\x03\x04" + b"\x00" * 40,
}


@pytest.mark.parametrize("kind", sorted(STUDY_FILES))
def test_a_study_file_that_cannot_be_read_is_one_error_naming_the_file(tmp_path, kind):
    path = tmp_path / "study.npz"
    path.write_bytes(STUDY_FILES[kind])
    with pytest.raises(SF, match=r"study\.npz") as info:
        blh_rs.load_study(path)
    assert info.value.path == str(path)


def test_a_foreign_array_or_an_archive_without_provenance_is_refused(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(SF, match=r"single \.npy array"):
        blh_rs.load_study(tmp_path / "a.npy")
    np.savez(tmp_path / "b.npz", a=np.zeros(2))
    with pytest.raises(SF, match="no provenance"):
        blh_rs.load_study(tmp_path / "b.npz")
    np.savez(tmp_path / "c.npz", a=np.array([object()], dtype=object), provenance=np.array("{}"))
    with pytest.raises(SF, match="objects"):
        blh_rs.load_study(tmp_path / "c.npz")


def test_pce_entry_points_name_their_arguments():
    with pytest.raises(E, match="n_nodes"):
        pce.nisp(case1(), "a10", n_nodes=2.5)
    with pytest.raises(E, match=r"n_nodes = 3: must be an integer in \[5, "):
        pce.nisp(case1(), "a10", degree=4, n_nodes=3)
    with pytest.raises(E, match=r"invalid i = 5: must be an integer in \[0, 3\]"):
        ens().coefficient(5, 5)
    with pytest.raises(E, match=r"invalid i = -1"):
        ens().coefficient(-1, 0)
    with pytest.raises(E, match=r"invalid degree = -5"):
        pce.ChaosBasis((pce.OrthogonalFamily.hermite(),), -5)
    with pytest.raises(E, match=r"invalid max_degree = -5: must be an integer in \[0, 20\]"):
        pce.OrthogonalFamily.hermite(max_degree=-5)
    with pytest.raises(E, match=r"invalid target 'a44': the fit's orders are \(3, 3\)"):
        pce.from_ensemble(case1(), ens(), "a44")
    # fewer samples than terms: the degree is what to lower (the paper's error-vs-degree
    # table then shows NaN there instead of failing)
    with pytest.raises(E, match=r"invalid degree = 6: 6 usable samples for 7 expansion terms") as err:
        pce.from_ensemble(case1(), ens(), "a10", degree=6)
    assert err.value.parameter == "degree"
    # a one-name string is one predictor, not its letters
    with pytest.raises(E, match="'oracle' is not one of"):
        blh_rs.predict(case1(), blh_rs.ZeroLoad(), predictors="oracle")


def test_blocks_are_made_lazily_so_a_huge_n_starts_at_once():
    seen = []

    def stop(done, n):
        seen.append((done, n))
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        blh_rs.accumulate_ensemble(case1(), n=2**62, block_size=4, duration=0.5, progress=stop)
    assert seen == [(4, 2**62)]


CLI_ROWS = [
    (["paper", "--n", "1000000000000"], ["n = 1000000000000"]),
    (["paper", "--n", "-3"], ["n"]),
    (["paper", "--cases", "7"], ["case"]),
    (["predict", "--n", "abc"], ["--n", "abc"]),
    (["predict", "--pga", "nan"], ["pga"]),
    (["predict", "--record", "/nonexistent/quake.AT2"], ["/nonexistent/quake.AT2"]),
    (["predict", "--scale-pga", "2.0"], ["--scale-pga", "--record"]),
]


@pytest.mark.parametrize("argv, words", CLI_ROWS, ids=[" ".join(a) for a, _ in CLI_ROWS])
def test_the_command_line_answers_bad_input_in_one_line(argv, words, tmp_path, capsys):
    rc = cli.main([*argv, "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) <= 2 and "Traceback" not in err, err
    for w in words:
        assert w in err, f"{w!r} not in {err!r}"
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.tmp-*"))

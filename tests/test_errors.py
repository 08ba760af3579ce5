"""Bad input everywhere: the exception type, the argument named, the allowed range."""

import math

import blh_rs
import numpy as np
import pytest
from blh_rs import BLHParams, Harmonic, SampledForce, SweptSine, identify, paper_case, run_ensemble, simulate

X = np.sin(np.linspace(0, 9, 300)) * 0.02 + np.linspace(0, 0.01, 300)
V = np.cos(np.linspace(0, 7, 300)) * 0.1
R = 40 * X + V

E = blh_rs.InvalidArgumentError
ID = blh_rs.IdentificationError

CASES = [
    # (label, callable, exception, words the message must contain)
    ("mass zero", lambda: BLHParams(mass=0.0), E, ["mass", "> 0"]),
    ("mass negative", lambda: BLHParams(mass=-1.0), E, ["mass", "> 0"]),
    ("mass nan", lambda: BLHParams(mass=math.nan), E, ["mass", "finite"]),
    ("x_y zero", lambda: BLHParams(yield_displacement=0.0), E, ["yield_displacement", "> 0"]),
    ("x_y inf", lambda: BLHParams(yield_displacement=math.inf), E, ["yield_displacement", "finite"]),
    ("k1 zero", lambda: BLHParams(k1=0.0), E, ["k1", "> 0"]),
    ("k2 negative", lambda: BLHParams(k2=-1.0), E, ["k2", ">= 0"]),
    ("c1 negative", lambda: BLHParams(c1=-0.1), E, ["c1", ">= 0"]),
    ("c2 nan", lambda: BLHParams(c2=math.nan), E, ["c2", "finite"]),
    ("param string", lambda: BLHParams(k1="big"), E, ["k1", "real number"]),
    ("duration zero", lambda: simulate(duration=0.0), E, ["duration", "> 0"]),
    ("duration negative", lambda: simulate(duration=-5.0), E, ["duration", "> 0"]),
    ("dt zero", lambda: simulate(dt=0.0), E, ["dt", "> 0"]),
    ("dt negative", lambda: simulate(dt=-0.01), E, ["dt", "> 0"]),
    ("dt nan", lambda: simulate(dt=math.nan), E, ["dt", "finite"]),
    ("dt above record", lambda: simulate(duration=1.0, dt=2.0), E, ["dt", "<= duration"]),
    ("substeps zero", lambda: blh_rs.IntegratorOptions(substeps=0), E, ["substeps", "[1, "]),
    ("max_events zero", lambda: blh_rs.IntegratorOptions(max_events=0), E, ["max_events", "[1, "]),
    ("absurd grid", lambda: simulate(duration=1e9, dt=1e-6), E, ["GiB"]),
    (
        "sampled short",
        lambda: simulate(load=SampledForce([0, 1, 2], [0, 1, 0]), duration=5.0),
        blh_rs.LoadCoverageError,
        ["load", "[0, 5.0]"],
    ),
    (
        "sampled late start",
        lambda: simulate(load=SampledForce([0.5, 9], [0, 1]), duration=5),
        blh_rs.LoadCoverageError,
        ["0.5"],
    ),
    ("sampled not increasing", lambda: SampledForce([0, 2, 1], [0, 1, 2]), E, ["times", "strictly increasing"]),
    ("sampled length mismatch", lambda: SampledForce([0, 1, 2], [0, 1]), E, ["values", "length"]),
    ("sampled nan", lambda: SampledForce([0, 1, 2], [0, math.nan, 2]), E, ["values", "finite"]),
    ("sampled one point", lambda: SampledForce([0], [1]), E, ["times", "at least 2"]),
    ("sampled complex", lambda: SampledForce([0, 1], [1j, 2]), E, ["values", "complex"]),
    ("sweep period zero", lambda: SweptSine(sweep_period=0.0), E, ["sweep_period", "> 0"]),
    ("sweep phase unknown", lambda: SweptSine(phase="linear"), E, ["phase", "chirp"]),
    ("harmonic omega negative", lambda: Harmonic(1.0, -2.0), E, ["omega", ">= 0"]),
    ("fit length mismatch", lambda: identify(X, V[:-1], R), E, ["v", "length"]),
    ("fit nan", lambda: identify(np.where(np.arange(300) == 9, np.nan, X), V, R), E, ["x[9]", "finite"]),
    ("fit inf", lambda: identify(X, V, np.where(np.arange(300) == 4, np.inf, R)), E, ["r[4]", "finite"]),
    ("fit complex", lambda: identify(X + 0j, V, R), E, ["x", "complex"]),
    ("fit strings", lambda: identify(["a"] * 300, V, R), E, ["x", "numeric"]),
    ("fit 2d", lambda: identify(X.reshape(30, 10), V, R), E, ["x", "1-dimensional"]),
    ("fit empty", lambda: identify([], [], []), ID, ["too few points"]),
    ("fit too few", lambda: identify(X[:12], V[:12], R[:12]), ID, ["too few points", "12"]),
    ("fit zero x range", lambda: identify(np.zeros(300), V, R), ID, ["zero range of x"]),
    ("fit zero v range", lambda: identify(X, np.ones(300), R), ID, ["zero range of v"]),
    ("fit constant r", lambda: identify(X, V, np.ones(300)), ID, ["zero range of r"]),
    ("order negative", lambda: identify(X, V, R, order=-1), E, ["order_x", "[0, 10]"]),
    ("order above cap", lambda: identify(X, V, R, order=(3, 11)), E, ["order_v", "[0, 10]"]),
    ("order float", lambda: identify(X, V, R, order=2.5), E, ["order"]),
    ("basis unknown", lambda: identify(X, V, R, basis="legendre"), E, ["basis", "chebyshev"]),
    ("rank policy unknown", lambda: identify(X, V, R, rank_deficient="ignore"), E, ["rank_deficient", "min_norm"]),
    ("ranges zero", lambda: identify(X, V, R, ranges=(0, 0, -1, 1)), ID, ["zero range of x"]),
    ("rcond above 1", lambda: identify(X, V, R, rcond=2.0), E, ["rcond", "[0, 1)"]),
    ("case unknown", lambda: paper_case(5), E, ["case", "1, 2, 3, 4"]),
    ("n zero", lambda: run_ensemble(paper_case(1), n=0), E, ["n", "[1, "]),
    ("n negative", lambda: run_ensemble(paper_case(1), n=-3), E, ["n", "[1, "]),
    ("seed negative", lambda: run_ensemble(paper_case(1), n=2, seed=-1), E, ["seed", "[0, "]),
    ("seed too big", lambda: run_ensemble(paper_case(1), n=2, seed=2**64), E, ["seed", "18446744073709551615]"]),
    ("sink unknown", lambda: run_ensemble(paper_case(1), n=2, sink="zarr"), E, ["sink", "summaries"]),
    ("threads negative", lambda: run_ensemble(paper_case(1), n=2, n_threads=-1), E, ["n_threads", "[0, "]),
    ("explicit wrong columns", lambda: run_ensemble(np.ones((3, 5))), E, ["params", "(n, 6)"]),
    ("explicit range beyond", lambda: run_ensemble([BLHParams()], n=2), E, ["n", "exceeds"]),
    ("random name unknown", lambda: blh_rs.EnsembleCase({"k3": blh_rs.Uniform(1, 2)}), E, ["k3", "yield_displacement"]),
    ("distribution std zero", lambda: blh_rs.TruncatedNormal(1.0, 0.0), E, ["std", "> 0"]),
    (
        "distribution bounds crossed",
        lambda: blh_rs.TruncatedNormal(1.0, 1.0, lower=2.0, upper=1.0),
        E,
        ["lower", "upper"],
    ),
    (
        "rejection hopeless",
        lambda: blh_rs.TruncatedNormal(0.0, 1.0, lower=9.0, method="rejection"),
        blh_rs.SamplingError,
        ["acceptance"],
    ),
    ("method unknown", lambda: blh_rs.TruncatedNormal(0.0, 1.0, method="ziggurat"), E, ["method", "inverse_cdf"]),
    (
        "records memory absurd",
        lambda: run_ensemble(paper_case(1), n=10**7, sink="records", duration=100.0),
        E,
        ["GiB", "records"],
    ),
]


@pytest.mark.parametrize("label, call, exc, words", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_named(label, call, exc, words):
    with pytest.raises(exc) as info:
        call()
    msg = str(info.value)
    for w in words:
        assert w in msg, f"{label}: {w!r} not in {msg!r}"
    assert isinstance(info.value, blh_rs.BlhError)


def test_the_table_is_large_enough():
    assert len(CASES) >= 40


def test_argument_errors_are_value_errors():
    with pytest.raises(ValueError):
        BLHParams(k1=-1)
    with pytest.raises(blh_rs.InvalidArgumentError) as info:
        BLHParams(k2=-2.0)
    err = info.value
    assert err.parameter == "k2" and err.value == -2.0 and err.kind == "invalid_parameter"


def test_event_guard_is_a_simulation_error():
    with pytest.raises(blh_rs.SimulationError, match="event limit of 2"):
        simulate(options=blh_rs.IntegratorOptions(max_events=2))


# --- the typed boundary: the core reads the package's objects by attribute name ---


def test_the_core_refuses_a_wrong_object_with_a_type_error_naming_the_argument():
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(TypeError, match=r"(?s)expected a blh_rs load.*got str.*'load'"):
        blh_rs._core.evaluate_load("quake", t)
    with pytest.raises(TypeError, match=r"(?s)expected a blh_rs distribution.*got float.*'distribution'"):
        blh_rs._core.distribution_moments(3.0)
    with pytest.raises(TypeError, match=r"(?s)expected BLHParams, got tuple.*'params'"):
        blh_rs._core.validate_params((1.0, 0.02, 39.5, 3.9, 0.01, 0.01))


def test_each_named_option_is_parsed_once_by_the_core_and_refused_with_the_allowed_names():
    rec = simulate(duration=2.0)
    spec = blh_rs.SurfaceFitOptions(basis="cubic")
    with pytest.raises(blh_rs.InvalidArgumentError, match=r'unknown basis "cubic": use "chebyshev" or "power"') as e:
        blh_rs._core.fit_surface(rec.x, rec.v, rec.r, options=spec)
    assert e.value.parameter == "basis"
    fit = identify(rec.x, rec.v, rec.r)
    with pytest.raises(blh_rs.InvalidArgumentError, match=r'use "chebyshev", "normalized" or "physical"'):
        fit.predict(rec.x, rec.v, form="taylor")
    # the names the Python layer offers are the core's
    assert tuple(blh_rs._core.BASES) == ("chebyshev", "power")
    assert blh_rs.identification.MODEL_CLASSES == tuple(blh_rs._core.MODEL_CLASSES)


def test_constants_and_tables_have_one_source_in_the_core():
    assert blh_rs.K0 == blh_rs._core.K0 == pytest.approx(4 * math.pi**2, rel=1e-15)
    assert blh_rs.PARAMETER_NAMES == ("mass", "yield_displacement", "k1", "k2", "c1", "c2")
    assert blh_rs.PARAMETER_ALIASES["x_y"] == "yield_displacement"
    assert blh_rs.STATUS_NAMES == {0: "ok", 1: "parameters", 2: "simulation", 3: "fit", 4: "not_converged"}
    assert blh_rs.PAPER_CASES[4] == ("yield_displacement", "k1", "k2")
    # the Python case and the core's case draw the same laws
    case = paper_case(4)
    assert tuple(case.random) == blh_rs.PAPER_CASES[4]
    assert all(d.std == pytest.approx(0.5 * d.mean) for d in case.random.values())

"""Chain-like structures (docs/theory/chain.md): shear buildings of n floors with a BLH
law in every story, simulated from rest under a base acceleration and/or floor forces."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from ._arrays import as_count, as_finite_float, as_float_array, check_fields, checked
from ._result import ItemResults, SingleResult
from .exceptions import InvalidArgumentError
from .loads import Load, record_end, resolve_duration
from .params import BLHParams

__all__ = [
    "Chain",
    "ChainEnsemble",
    "ChainRecord",
    "element_fits",
    "identify_chain",
    "run_chain_ensemble",
    "shear_frame",
    "simulate_chain",
    "story_forces",
    "three_story_frame",
]


@dataclass(frozen=True, eq=False)
class Chain:
    """n floors with ``masses`` [kg] (lowest first) and the ``stories`` below them: story i
    joins floor i - 1 (the base for i = 0) to floor i, a BLH law of its drift (its
    ``mass`` field is not used: the floors carry the masses)."""

    masses: tuple
    stories: tuple

    def __post_init__(self) -> None:
        check_fields(self)
        m = as_float_array("masses", self.masses, min_length=1)
        if not np.all(np.isfinite(m) & (m > 0)):
            raise InvalidArgumentError("invalid masses: every floor mass must be finite and > 0", parameter="masses")
        stories = tuple(self.stories)
        if len(stories) != m.size:
            raise InvalidArgumentError(
                f"invalid stories: {len(stories)} stories for {m.size} floors (one story below each floor)",
                parameter="stories",
            )
        for s in stories:
            if not isinstance(s, BLHParams):
                raise InvalidArgumentError(
                    f"invalid stories: each story is a BLHParams, got {type(s).__name__}", parameter="stories"
                )
        object.__setattr__(self, "masses", tuple(float(x) for x in m))
        object.__setattr__(self, "stories", stories)

    @property
    def n_floors(self) -> int:
        return len(self.masses)


@dataclass(frozen=True, eq=False)
class ChainRecord(SingleResult):
    """A simulated chain: ``t`` (T,); per floor ``x``, ``v`` (relative to the base),
    ``a_abs`` (absolute acceleration) and per story ``drift``, ``story_force``,
    ``viscous_energy``, ``hysteretic_energy``, all (n, T); ``input_work`` (T,); ``events``
    as (t, story, kind code); the RK4 ``substeps`` the highest mode asked for; the
    ``energy_residual`` [J] at the end."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a_abs: np.ndarray
    drift: np.ndarray
    story_force: np.ndarray
    viscous_energy: np.ndarray
    hysteretic_energy: np.ndarray
    input_work: np.ndarray
    events: list
    substeps: int
    energy_residual: float
    status: int = 0
    message: str = "ok"

    @property
    def drift_velocity(self) -> np.ndarray:
        """Story drift velocities d_i' = v_i - v_{i-1} [m/s], (n, T)."""
        return np.diff(self.v, axis=0, prepend=0.0)


def _floor_forces(chain: Chain, floor_forces) -> list:
    """One load or None per floor, checked."""
    forces = [None] * chain.n_floors if floor_forces is None else list(floor_forces)
    if len(forces) != chain.n_floors:
        raise InvalidArgumentError(
            f"invalid floor_forces: {len(forces)} for {chain.n_floors} floors", parameter="floor_forces"
        )
    for f in forces:
        if f is not None and not isinstance(f, Load):
            raise InvalidArgumentError(
                f"invalid floor_forces: each is a blh_rs load or None, got {type(f).__name__}", parameter="floor_forces"
            )
    return forces


def _chain_duration(base_acceleration, forces: list, duration) -> float:
    """The duration [s]: the shortest record's by default (warning, as for one oscillator,
    when a given one leaves out most of a record's Arias intensity)."""
    if base_acceleration is None and all(f is None for f in forces):
        raise InvalidArgumentError(
            "invalid load: give a base_acceleration, floor_forces, or both", parameter="base_acceleration"
        )
    if base_acceleration is not None and not isinstance(base_acceleration, Load):
        raise InvalidArgumentError(
            f"invalid base_acceleration: must be a blh_rs load, got {type(base_acceleration).__name__}",
            parameter="base_acceleration",
        )
    records = [x for x in [base_acceleration, *forces] if x is not None]
    if duration is None:
        ends = [e for e in (record_end(x) for x in records) if e is not None]
        duration = min(ends) if ends else 5.0
    else:
        for x in records:
            resolve_duration(x, duration)
    duration = as_finite_float("duration", duration)
    if not (duration > 0 and math.isfinite(duration)):
        raise InvalidArgumentError(f"invalid duration = {duration}: must be finite and > 0", parameter="duration")
    return duration


@checked
def simulate_chain(
    chain: Chain,
    base_acceleration: Load | None = None,
    *,
    floor_forces=None,
    duration: float | None = None,
    dt: float = 0.01,
    min_substeps: int = 2,
    max_mode_step: float = _core.MAX_MODE_STEP,
    max_events: int = 1_000_000,
) -> ChainRecord:
    """Simulate a chain from rest under a base acceleration a_g(t) [m/s^2] (a ground
    motion: ``Accelerogram``, ``KanaiTajimi``, ``Harmonic``, ...) and/or ``floor_forces``
    (a sequence of one load or None per floor). The duration defaults to a record's.

    The internal RK4 step is dt / substeps, with substeps at least ``min_substeps`` and
    enough that w_max h <= ``max_mode_step`` for the chain's highest elastic mode
    (docs/theory/chain.md has the measured error of each choice)."""
    forces = _floor_forces(chain, floor_forces)
    duration = _chain_duration(base_acceleration, forces, duration)
    d = _core.simulate_chain(
        masses=list(chain.masses),
        stories=list(chain.stories),
        base_acceleration=base_acceleration,
        floor_forces=forces,
        duration=duration,
        dt=as_finite_float("dt", dt),
        min_substeps=as_count("min_substeps", min_substeps, minimum=1, maximum=1_000_000),
        max_mode_step=as_finite_float("max_mode_step", max_mode_step),
        max_events=as_count("max_events", max_events, minimum=1),
    )
    return ChainRecord(
        t=np.asarray(d["t"]),
        x=d["x"],
        v=d["v"],
        a_abs=d["a_abs"],
        drift=d["drift"],
        story_force=d["story_force"],
        viscous_energy=d["viscous_energy"],
        hysteretic_energy=d["hysteretic_energy"],
        input_work=np.asarray(d["input_work"]),
        events=list(d["events"]),
        substeps=int(d["substeps"]),
        energy_residual=float(d["energy_residual"]),
    )


# --- identification, ensembles and a preset -----------------------------------------


def story_forces(record: ChainRecord, masses, floor_forces=None) -> np.ndarray:
    """Story forces (n, T) from the floors' absolute accelerations, as a test measures
    them: r_i = -sum_{j >= i} m_j a_abs_j + sum_{j >= i} f_j (the forces applied to
    the floors above story i, ``floor_forces`` (n, T) if any)."""
    m = as_float_array("masses", masses)[:, None]
    if m.shape[0] != record.a_abs.shape[0]:
        raise InvalidArgumentError(
            f"invalid masses: {m.shape[0]} for the record's {record.a_abs.shape[0]} floors", parameter="masses"
        )
    total = -m * record.a_abs
    if floor_forces is not None:
        f = as_float_array("floor_forces", floor_forces, ndim=2)
        if f.shape != total.shape:
            raise InvalidArgumentError(
                f"invalid floor_forces: shape {f.shape}, need {total.shape} (floors, times of the record)",
                parameter="floor_forces",
            )
        total = total + f
    return np.cumsum(total[::-1], axis=0)[::-1]


@checked
def identify_chain(record: ChainRecord, masses, *, floor_forces=None, model: str = "chebyshev", **options) -> list:
    """Identify every story as a law of its drift and drift velocity, with the story
    forces from the floor accelerations (:func:`story_forces`); ``options`` go to
    :func:`blh_rs.identify` (``dt`` is set for the classes with memory)."""
    from .identification import identify

    r = story_forces(record, masses, floor_forces)
    dt = float(record.t[1] - record.t[0])
    dv = record.drift_velocity
    extra = {} if model == "chebyshev" else {"dt": dt}
    return [identify(record.drift[i], dv[i], r[i], model=model, **extra, **options) for i in range(r.shape[0])]


def element_fit(story: BLHParams, drift, drift_velocity, dt: float, **options):
    """One story's law tested alone along a drift history (displacement-controlled,
    :func:`blh_rs.element_force`) and identified (``options`` go to
    :func:`blh_rs.identify`)."""
    from .identification import identify
    from .simulation import element_force

    return identify(drift, drift_velocity, element_force(story, drift, drift_velocity, dt=dt), **options)


@checked
def element_fits(record: ChainRecord, chain: Chain, **options) -> list:
    """Each story's law tested alone along the drift history it had in the chain
    (displacement-controlled, :func:`blh_rs.element_force`) and identified as
    :func:`identify_chain` identifies the story (Chebyshev class; ``options`` go to
    :func:`blh_rs.identify`): the single-element fits whose eps the story's eps is
    compared with. A surface's error depends on the law and the drift history only, so
    the two agree as far as the story force measured from the floor accelerations is the
    law's force."""
    if not isinstance(chain, Chain):
        raise InvalidArgumentError(f"invalid chain: must be a Chain, got {type(chain).__name__}", parameter="chain")
    dt = float(record.t[1] - record.t[0])
    dv = record.drift_velocity
    return [element_fit(story, record.drift[i], dv[i], dt, **options) for i, story in enumerate(chain.stories)]


#: The three-story preset (see :func:`three_story_frame`).
STORY_HEIGHT = 4.0


def approximate_period(height: float) -> float:
    """ASCE 7-16 Eq. 12.8-7, T_a = C_t h^x for steel moment frames: C_t = 0.0724 and
    x = 0.8 with h in m (0.028 with h in ft)."""
    return 0.0724 * height**0.8


def shear_frame(n_stories: int) -> Chain:
    """The preset of :func:`three_story_frame` for any number of stories: floor masses
    1.0e5 kg (the roof 0.8e5), stiffnesses falling linearly from 1 to 0.55 up the height,
    the fundamental period of ASCE 7-16 Eq. 12.8-7 for steel moment frames of height
    4 n m, the same yield drift, hardening and damping."""
    n_stories = as_count("n_stories", n_stories, minimum=1, maximum=100)
    masses = np.full(n_stories, 1.0e5)
    masses[-1] = 0.8e5
    shape = np.linspace(1.0, 0.55, n_stories) if n_stories > 1 else np.ones(1)
    return _frame(masses, shape, approximate_period(STORY_HEIGHT * n_stories))


def _frame(masses: np.ndarray, shape: np.ndarray, period: float) -> Chain:
    target = 2 * np.pi / period

    def w1(scale):
        k = scale * shape
        kmat = np.diag(k + np.r_[k[1:], 0.0]) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
        s = 1 / np.sqrt(masses)
        return np.sqrt(np.linalg.eigvalsh(s[:, None] * kmat * s[None, :]).min())

    k = (target / w1(1.0)) ** 2 * shape
    zeta = 0.05
    stories = tuple(
        BLHParams(
            k1=ki,
            k2=0.05 * ki,
            yield_displacement=0.005 * STORY_HEIGHT,
            c1=2 * zeta * ki / target,
            c2=2 * zeta * ki / target,
        )
        for ki in k
    )
    return Chain(tuple(masses), stories)


def three_story_frame() -> Chain:
    """A three-story steel moment frame, one bay of a office building:
    floor masses 1.0e5, 1.0e5 and 0.8e5 kg (about 8 kPa of seismic weight on 12 x 10 m
    floors, the roof lighter); story stiffnesses in the ratio 1 : 0.8 : 0.55 up the height,
    scaled so that the fundamental period is 0.53 s, the approximate period of ASCE 7-16
    Eq. 12.8-7 for steel moment frames (C_t = 0.0724 in m, 0.028 in ft; x = 0.8) of
    height 12 m (:func:`approximate_period`); yield at a
    drift ratio of 0.5 % of the 4 m story height (0.02 m), the usual first-yield drift of
    steel moment frames; post-yield stiffness 5 % (strain hardening); story dampers
    c_i = 2 zeta k_i / w_1 with zeta = 0.05 (stiffness-proportional, 5 % in the first mode).
    """
    return _frame(np.array([1.0e5, 1.0e5, 0.8e5]), np.array([1.0, 0.8, 0.55]), approximate_period(3 * STORY_HEIGHT))


@dataclass(frozen=True, eq=False)
class ChainEnsemble(ItemResults):
    """An ensemble of chains (docs/theory/chain.md).

    ``params`` (n, n_stories, 6) are the sampled story rows (mass, yield_displacement, k1,
    k2, c1, c2); per sample and story (n, n_stories): ``peak_drift`` and
    ``residual_drift`` [m], ``hysteretic_energy`` [J], ``n_events``; ``drift_mean`` and
    ``drift_std`` (n_stories, T) over the samples that ran; with ``identify``, the
    Chebyshev ``coefficients`` (n, n_stories, I + 1, J + 1) [N] of each story's surface
    r_i(d_i, d_i') identified from the floor accelerations, and their ``eps``; with
    ``sink="records"``, ``drift``, ``drift_velocity``, ``story_force`` and ``a_abs``
    (n, n_stories, T). ``substeps`` is the RK4 count per output step every sample ran
    at (the highest mode over the samples asks for it). NaN marks a failed sample."""

    t: np.ndarray
    params: np.ndarray
    status: np.ndarray
    messages: list
    substeps: int
    peak_drift: np.ndarray
    residual_drift: np.ndarray
    hysteretic_energy: np.ndarray
    n_events: np.ndarray
    drift_mean: np.ndarray
    drift_std: np.ndarray
    coefficients: np.ndarray | None = None
    eps: np.ndarray | None = None
    drift: np.ndarray | None = None
    drift_velocity: np.ndarray | None = None
    story_force: np.ndarray | None = None
    a_abs: np.ndarray | None = None


def _splitmix(z: np.ndarray) -> np.ndarray:
    """The SplitMix64 finalizer on uint64 (wrapping arithmetic): a bijection whose
    outputs of consecutive inputs pass BigCrush, so hashing a key gives a counter-based
    stream."""
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _stream_normals(seed: int, story: int, parameter: int, samples: np.ndarray) -> np.ndarray:
    """One standard normal per sample from the stream keyed (seed, story, parameter,
    sample): the key is hashed (SplitMix64) into a 53-bit uniform in (0, 1), mapped by the
    normal quantile. A sample's draw depends on its key alone, never on the range it is
    run in, and integer hashing gives the same uniforms on every machine."""
    from scipy.special import ndtri

    with np.errstate(over="ignore"):
        key = _splitmix(np.array([seed], dtype=np.uint64))
        key = _splitmix(key ^ np.uint64(story))
        key = _splitmix(key ^ np.uint64(parameter))
        h = _splitmix(key ^ np.asarray(samples, dtype=np.uint64))
    u = ((h >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0**-53
    return ndtri(u)


@checked
def run_chain_ensemble(
    chain: Chain,
    base_acceleration: Load | None = None,
    *,
    random: dict | None = None,
    params=None,
    n: int = 200,
    seed: int = 0,
    start: int = 0,
    correlation=None,
    floor_forces=None,
    duration: float | None = None,
    dt: float = 0.01,
    identify: bool = False,
    order=(3, 3),
    sink: str = "records",
    min_substeps: int = 2,
    max_mode_step: float = _core.MAX_MODE_STEP,
    chunk_size: int = 256,
    n_threads: int = 0,
    progress=None,
) -> ChainEnsemble:
    """Simulate n chains whose story parameters are random, in parallel in the Rust core.

    ``random`` maps a parameter name ("k1", "yield_displacement", ...) to a
    TruncatedNormal of the factor applied to every story's nominal value; the stories'
    factors are joined by a Gaussian copula with the (n_stories x n_stories)
    ``correlation`` (None: independent). Draws come from streams keyed by (seed, story,
    parameter, sample), so a sample is the same whatever range it runs in; every sample
    runs at one substep count on one shared load table, and the results are the same
    bits for any ``n_threads`` and ``chunk_size``.

    Parameters
    ----------
    params : array_like, shape (n, n_stories, 6), optional
        Explicit story rows (mass, yield_displacement, k1, k2, c1, c2) instead of
        sampled ones, e.g. buildings rebuilt from identified stories; ``n`` follows from
        them and ``random`` must be empty.
    identify : bool
        Identify each story's Chebyshev surface of ``order`` from the floor absolute
        accelerations (story forces r_i = -sum_{j >= i} m_j a_abs_j plus the applied
        floor forces), in the same pass.
    sink : {"records", "summaries"}
        Keep the (n, n_stories, T) histories, or only the per-story summaries, the drift
        moments and the fits.
    chunk_size : int
        Samples per call into the core; progress is reported and Ctrl-C answered between
        chunks.
    """
    from scipy.stats import norm, truncnorm

    from .distributions import TruncatedNormal
    from .identification import SurfaceFitOptions
    from .params import PARAMETER_NAMES

    n = as_count("n", n, minimum=1, maximum=10**6)
    start = as_count("start", start)
    chunk_size = as_count("chunk_size", chunk_size, minimum=1)
    if sink not in ("records", "summaries"):
        raise InvalidArgumentError(f"invalid sink = {sink!r}: must be 'records' or 'summaries'", parameter="sink")
    if random is not None and not isinstance(random, dict):
        raise InvalidArgumentError(
            "invalid random: must be a dict of parameter name -> TruncatedNormal", parameter="random"
        )
    ns = chain.n_floors
    corr = np.eye(ns) if correlation is None else as_float_array("correlation", correlation, ndim=2)
    if corr.shape != (ns, ns) or not np.allclose(corr, corr.T) or not np.allclose(np.diag(corr), 1.0):
        raise InvalidArgumentError(
            f"invalid correlation: must be a symmetric ({ns}, {ns}) matrix with a unit diagonal",
            parameter="correlation",
        )
    try:
        lower = np.linalg.cholesky(corr)
    except np.linalg.LinAlgError:
        raise InvalidArgumentError("invalid correlation: must be positive definite", parameter="correlation") from None
    forces = _floor_forces(chain, floor_forces)
    duration = _chain_duration(base_acceleration, forces, duration)
    random = {} if random is None else random
    if params is not None:
        if random:
            raise InvalidArgumentError(
                "invalid random: give random factors or explicit params, not both", parameter="random"
            )
        params = as_float_array("params", params, ndim=3)
        if params.shape[1:] != (ns, 6) or params.shape[0] == 0:
            raise InvalidArgumentError(
                f"invalid params: shape {params.shape}, need (n, {ns}, 6) story rows", parameter="params"
            )
        # each row is validated by the core, which names the parameter out of range
        n = params.shape[0]
    samples = np.arange(start, start + n)
    if params is None:
        params = np.array([[s.as_tuple() for s in chain.stories]] * n)  # (n, ns, 6)
    for p_name, law in random.items():
        if p_name not in PARAMETER_NAMES or not isinstance(law, TruncatedNormal):
            raise InvalidArgumentError(
                f"invalid random: {p_name!r} must name a parameter and map to a TruncatedNormal factor",
                parameter="random",
            )
        col = PARAMETER_NAMES.index(p_name)
        xi = np.column_stack([_stream_normals(seed, i, col, samples) for i in range(ns)])  # (n, ns)
        u = norm.cdf(xi @ lower.T)
        a, b = law.germ_bounds
        factor = law.mean + law.std * truncnorm.ppf(u, a, b)
        params[:, :, col] *= factor
    fit = SurfaceFitOptions.build(order=order) if identify else None
    d = _core.run_chain_ensemble(
        masses=list(chain.masses),
        stories=np.ascontiguousarray(params),
        base_acceleration=base_acceleration,
        floor_forces=forces,
        duration=as_finite_float("duration", duration),
        dt=as_finite_float("dt", dt),
        min_substeps=as_count("min_substeps", min_substeps, minimum=1, maximum=10_000),
        max_mode_step=as_finite_float("max_mode_step", max_mode_step),
        max_events=1_000_000,
        fit=fit,
        keep_records=sink == "records",
        n_threads=as_count("n_threads", n_threads, maximum=4096),
        chunk_size=chunk_size,
        progress=progress,
    )
    m = d["drift_moments"]
    coefficients = None
    if identify:
        coefficients = d["coefficients"].reshape(n, ns, fit.order[0] + 1, fit.order[1] + 1)
    t = np.arange(round(duration / dt) + 1) * dt
    return ChainEnsemble(
        t=t[: m[0].mean().size],
        params=params,
        status=d["status"],
        messages=d["messages"],
        substeps=d["substeps"],
        peak_drift=d["peak_drift"],
        residual_drift=d["residual_drift"],
        hysteretic_energy=d["hysteretic_energy"],
        n_events=d["n_events"],
        drift_mean=np.stack([x.mean() for x in m]),
        drift_std=np.stack([x.std() for x in m]),
        coefficients=coefficients,
        eps=d.get("eps"),
        drift=d.get("drift"),
        drift_velocity=d.get("drift_velocity"),
        story_force=d.get("story_force"),
        a_abs=d.get("a_abs"),
    )

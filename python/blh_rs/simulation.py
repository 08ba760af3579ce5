"""Single simulations: :func:`simulate` and the :class:`Record` it returns, and the
element alone under a displacement history (:func:`element_force`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from ._arrays import as_count, as_finite_float, as_float_array, check_fields, checked
from ._result import SingleResult
from .exceptions import ArgumentTypeError, InvalidArgumentError
from .loads import Load, SweptSine, for_mass, resolve_duration
from .params import BLHParams

__all__ = ["Events", "IntegratorOptions", "Record", "Summary", "element_force", "simulate"]


@dataclass(frozen=True)
class IntegratorOptions:
    """Internal step control of the event-locating RK4 integrator.

    Parameters
    ----------
    substeps : int
        RK4 steps per output interval (internal step = dt / substeps). The default 2
        keeps the reference case converged to 7e-9 relative at dt = 0.01 s.
    max_steps : int or None
        Bound on internal steps per record (None: 10 x (the regular steps + the load's
        knots inside the record) + 100000).
    max_events : int
        Bound on regime switches per record (a guard against chatter).
    """

    substeps: int = 2
    max_steps: int | None = None
    max_events: int = 100_000

    def __post_init__(self) -> None:
        check_fields(self)
        as_count("substeps", self.substeps, minimum=1, maximum=1_000_000)
        if self.max_steps is not None:
            as_count("max_steps", self.max_steps, minimum=1)
        as_count("max_events", self.max_events, minimum=1)


@dataclass(frozen=True)
class Summary:
    """Scalar summaries of a record (RMS values on the output grid)."""

    x_rms: float
    v_rms: float
    r_rms: float
    #: max ``|x|`` over the output samples and the event points [m]
    peak_x: float
    n_yield_events: int
    n_events: int
    #: integral of f v dt [J]
    input_work: float
    viscous_energy: float
    hysteretic_energy: float
    kinetic_energy: float
    stored_energy: float
    n_steps: int

    @property
    def energy_residual(self) -> float:
        """Input work minus kinetic, stored, viscous and hysteretic energy [J]."""
        return self.input_work - self.kinetic_energy - self.stored_energy - self.viscous_energy - self.hysteretic_energy


@dataclass(frozen=True, eq=False)
class Events:
    """Regime switches located inside steps: time [s], state, and kind
    (+1 / -1: yield in that direction, 0: unloading)."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    z: np.ndarray
    kind: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True, eq=False)
class Record(SingleResult):
    """A simulated response on the uniform output grid ``t_i = i dt``.

    Arrays have shape (n_samples,): time ``t`` [s], displacement ``x`` [m], velocity
    ``v`` [m/s], acceleration ``a`` [m/s^2], restoring force ``r = f - m a`` [N], load
    ``f`` [N], internal variable ``z`` (elastic deformation) [m], ``regime`` (0 elastic,
    +1 / -1 yielding) and the cumulative energies [J].
    """

    params: BLHParams
    load: Load
    dt: float
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    r: np.ndarray
    f: np.ndarray
    z: np.ndarray
    regime: np.ndarray
    input_work: np.ndarray
    viscous_energy: np.ndarray
    hysteretic_energy: np.ndarray
    events: Events
    summary: Summary
    #: 0 (a failed simulation raises)
    status: int = 0
    message: str = "ok"

    @property
    def yielding(self) -> np.ndarray:
        """Boolean mask of samples in the yielding regime."""
        return self.regime != 0

    @property
    def hysteretic_force(self) -> np.ndarray:
        """k2 x + (k1 - k2) z [N], the restoring force without the viscous part."""
        p = self.params
        return p.k2 * self.x + (p.k1 - p.k2) * self.z

    def __len__(self) -> int:
        return len(self.t)


def _record_from_dict(d: dict, params: BLHParams, load: Load, dt: float) -> Record:
    events = Events(d["event_t"], d["event_x"], d["event_v"], d["event_z"], d["event_kind"])
    keys = ("t", "x", "v", "a", "r", "f", "z", "regime", "input_work", "viscous_energy", "hysteretic_energy")
    return Record(
        params=params, load=load, dt=dt, **{k: d[k] for k in keys}, events=events, summary=Summary(**d["summary"])
    )


@checked
def simulate(
    params: BLHParams | None = None,
    load: Load | None = None,
    *,
    duration: float | None = None,
    dt: float = 0.01,
    options: IntegratorOptions | None = None,
) -> Record:
    """Simulate one BLH oscillator from rest.

    Parameters
    ----------
    params : BLHParams, optional
        The oscillator (default: the paper's nominal system).
    load : Load, optional
        The excitation (default: ``SweptSine.paper()``).
    duration : float, optional
        Record length [s], > 0. Default: the load's record when the load is one (a
        sampled force, an accelerogram, a base excitation by one), else 5 s.
    dt : float
        Output step [s], 0 < dt <= duration. Samples are at ``i * dt`` for
        ``i = 0..floor(duration / dt)``.
    options : IntegratorOptions, optional
        Internal step control and guards.

    Returns
    -------
    Record
        Arrays on the output grid, the located events and the summaries.

    Examples
    --------
    >>> import blh_rs
    >>> rec = blh_rs.simulate()
    >>> rec.x.shape
    (501,)
    """
    params = BLHParams() if params is None else params
    load = SweptSine.paper() if load is None else load
    if not isinstance(params, BLHParams):
        raise InvalidArgumentError(f"invalid params: must be a BLHParams, got {type(params).__name__}")
    if not isinstance(load, Load):
        raise InvalidArgumentError(
            f"invalid load: must be a blh_rs load (SweptSine, Harmonic, SampledForce, ...), got {type(load).__name__}"
        )
    options = IntegratorOptions() if options is None else options
    load = for_mass(load, params.mass)
    duration = resolve_duration(load, duration)
    dt = as_finite_float("dt", dt)
    d = _core.simulate(params=params, load=load, duration=duration, dt=dt, options=options)
    return _record_from_dict(d, params, load, dt)


@checked
def element_force(params: BLHParams, x, v, *, dt: float) -> np.ndarray:
    """The force [N] of a BLH element driven along a displacement history from rest: a
    displacement-controlled test, no oscillator integrated.

    Parameters
    ----------
    params : BLHParams
        The element (its ``mass`` is not used).
    x, v : array_like, shape (n,)
        Displacement [m] and velocity [m/s] sampled at step ``dt``.
    dt : float
        Sampling step [s]. The element's z is the stop operator of the Hermite
        interpolant of (x, v), with the turning points between samples located
        (docs/theory/memory.md); a sample is yielding (damping c2) where ``|z|`` = x_y and
        the motion is outward.

    Returns
    -------
    ndarray, shape (n,)
    """
    if not isinstance(params, BLHParams):
        raise ArgumentTypeError(f"invalid params: must be a BLHParams, got {type(params).__name__}")
    x = as_float_array("x", x)
    v = as_float_array("v", v)
    if v.shape != x.shape:
        raise InvalidArgumentError(f"invalid v: shape {v.shape} differs from x's {x.shape}", parameter="v")
    return _core.element_force(params, x, v, as_finite_float("dt", dt))

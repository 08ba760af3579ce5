"""External loads f(t) [N] (docs/theory/model.md).

Every load is a small frozen dataclass, validated by the Rust core when constructed,
picklable, and callable: ``load.force(t)`` evaluates f at an array of times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from . import _core
from ._arrays import as_finite_float, as_float_array, check_fields
from .exceptions import InvalidArgumentError
from .params import K0

__all__ = [
    "BandLimitedNoise",
    "BaseExcitation",
    "Harmonic",
    "KanaiTajimi",
    "Load",
    "SampledForce",
    "SweptSine",
    "ZeroLoad",
]


class Load:
    """Base class of loads. The core reads a load by its ``kind`` and its fields."""

    #: the name by which the core knows the load's law
    kind: ClassVar[str]

    def force(self, t) -> np.ndarray:
        """f(t) [N] at the times ``t`` [s] (array-like, any shape)."""
        t = np.asarray(t, dtype=float)
        return _core.evaluate_load(self, np.ascontiguousarray(t.ravel())).reshape(t.shape)

    def _validate(self) -> None:
        _core.validate_load(self)


@dataclass(frozen=True)
class SweptSine(Load):
    """Swept sine ``f(t) = amplitude * sin(phi(t))``.

    Parameters
    ----------
    amplitude : float
        f0 [N].
    omega_start, omega_end : float
        Circular frequency at t = 0 and after ``sweep_period`` [rad/s].
    sweep_period : float
        T_s [s], > 0. The phase law is used as written for all t.
    phase : {"chirp", "paper"}
        ``"chirp"``: phi = w_l t + (w_u - w_l) t^2 / (2 T_s) (instantaneous frequency
        linear). ``"paper"``: phi = w(t) t with w(t) = w_l + (w_u - w_l) t / T_s; its
        instantaneous frequency rises twice as fast, and it is the convention that
        reproduces the paper's tables.
    """

    kind: ClassVar[str] = "swept_sine"

    amplitude: float = 0.02 * K0
    omega_start: float = 0.9 * 2 * math.pi
    omega_end: float = 1.1 * 2 * math.pi
    sweep_period: float = 10.0
    phase: str = "chirp"

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("amplitude", "omega_start", "omega_end", "sweep_period"):
            object.__setattr__(self, name, as_finite_float(name, getattr(self, name)))
        self._validate()

    @classmethod
    def paper(cls, phase: str = "paper") -> SweptSine:
        """The paper's sweep: f0 = 0.02 k0, 0.9 to 1.1 w_n (w_n = 2 pi) over T_s = 10 s."""
        return cls(phase=phase)


@dataclass(frozen=True)
class Harmonic(Load):
    """Harmonic load ``f(t) = amplitude * sin(omega t + phase)`` (amplitude [N], omega [rad/s], phase [rad])."""

    kind: ClassVar[str] = "harmonic"

    amplitude: float
    omega: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("amplitude", "omega", "phase"):
            object.__setattr__(self, name, as_finite_float(name, getattr(self, name)))
        self._validate()


@dataclass(frozen=True, eq=False)
class SampledForce(Load):
    """A sampled force record, linearly interpolated; the integrator stops at its knots.

    Parameters
    ----------
    times : array_like, shape (n,)
        Strictly increasing times [s]; must cover the simulated span [0, duration].
    values : array_like, shape (n,)
        Force values [N].
    """

    kind: ClassVar[str] = "sampled"

    times: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        check_fields(self)
        freeze_record(self)
        self._validate()

    @classmethod
    def from_record(cls, record, *, mass: float) -> SampledForce:
        """The force f = -mass a_g(t) [N] of a recorded ground acceleration (an
        ``Accelerogram``, in m/s^2) on a structure of ``mass`` [kg], on the record's knots
        (``BaseExcitation(record)`` is the same load, with the mass from the oscillator)."""
        if getattr(record, "unit", None) is None or not hasattr(record, "values"):
            raise InvalidArgumentError(
                f"invalid record: must be an Accelerogram (read_at2, Accelerogram.from_values), got {type(record).__name__}",
                parameter="record",
            )
        mass = as_finite_float("mass", mass)
        if not (mass > 0 and math.isfinite(mass)):
            raise InvalidArgumentError(f"invalid mass = {mass}: must be finite and > 0", parameter="mass")
        return cls(record.times, -mass * record.values)

    @classmethod
    def uniform(cls, dt: float, values) -> SampledForce:
        """A record sampled every ``dt`` [s] from t = 0."""
        values = as_float_array("values", values, min_length=2)
        dt = as_finite_float("dt", dt)
        if not (dt > 0 and math.isfinite(dt)):
            raise InvalidArgumentError(f"invalid dt = {dt}: must be finite and > 0", parameter="dt")
        return cls(np.arange(values.shape[0]) * dt, values)

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, SampledForce)
            and np.array_equal(self.times, other.times)
            and np.array_equal(self.values, other.values)
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class BaseExcitation(Load):
    """Ground acceleration a_g(t) [m/s^2] as the equivalent force ``f = -mass * a_g(t)``.

    ``mass`` [kg] defaults to None: the mass of the oscillator it drives (the simulation
    fills it in). A mass that differs from the oscillator's is refused, since the force
    would then not be the one the ground motion exerts.
    """

    kind: ClassVar[str] = "base"

    ground_acceleration: Load
    mass: float | None = None

    def __post_init__(self) -> None:
        check_fields(self)
        if self.mass is None:
            _core.validate_load(self.ground_acceleration)
            return
        object.__setattr__(self, "mass", as_finite_float("mass", self.mass))
        self._validate()

    def with_mass(self, mass: float) -> BaseExcitation:
        """The same ground motion acting on a mass ``mass`` [kg]."""
        return BaseExcitation(self.ground_acceleration, mass)

    def force(self, t) -> np.ndarray:
        if self.mass is None:
            raise InvalidArgumentError(
                "invalid load: a BaseExcitation without a mass has no force until it drives an oscillator; "
                "use .with_mass(m)",
                parameter="mass",
            )
        return super().force(t)


def freeze_record(record) -> None:
    """Sets a sampled record's ``times`` and ``values`` (a frozen dataclass's fields) to
    read-only float64 arrays, checked (at least two times)."""
    t = as_float_array("times", record.times, min_length=2)
    v = as_float_array("values", record.values)
    t.setflags(write=False)
    v.setflags(write=False)
    object.__setattr__(record, "times", t)
    object.__setattr__(record, "values", v)


def for_mass(load: Load, mass: float) -> Load:
    """``load`` as it acts on an oscillator of ``mass`` [kg]: a base excitation without a
    mass takes this one; one with a different mass is refused."""
    if isinstance(load, BaseExcitation):
        if load.mass is None:
            return load.with_mass(mass)
        if not math.isclose(load.mass, mass, rel_tol=1e-12):
            raise InvalidArgumentError(
                f"invalid load: BaseExcitation(mass={load.mass}) drives an oscillator of mass {mass}; "
                "leave its mass out (it takes the oscillator's) or make them equal",
                parameter="mass",
            )
    return load


def record_end(load: Load) -> float | None:
    """The end [s] of the record a load is (a sampled force, an accelerogram, a base
    excitation by one), or None for a load defined at every t."""
    if isinstance(load, BaseExcitation):
        return record_end(load.ground_acceleration)
    if isinstance(load, KanaiTajimi):
        return load.duration
    times = getattr(load, "times", None)
    return float(times[-1]) if times is not None else None


def resolve_duration(load: Load, duration: float | None, default: float = 5.0) -> float:
    """The simulated duration: the given one, else the record's end for a record (else
    ``default``). Warns when a given duration leaves out more than 5 % of an
    accelerogram's Arias intensity."""
    end = record_end(load)
    if duration is None:
        return end if end is not None else default
    duration = as_finite_float("duration", duration)
    ground = load.ground_acceleration if isinstance(load, BaseExcitation) else load
    # Arias intensity is a ground motion's measure: only for accelerograms (they carry a unit)
    if end is not None and duration < end and getattr(ground, "unit", None) is not None:
        t, a = ground.times, ground.values
        total = float(np.trapezoid(a * a, t))
        kept = float(np.trapezoid((a * a)[t <= duration], t[t <= duration])) if np.any(t <= duration) else 0.0
        if total > 0 and kept < 0.95 * total:
            import warnings

            warnings.warn(
                f"duration = {duration} s keeps {kept / total:.0%} of the record's Arias intensity (it ends at "
                f"{end} s); leave duration out to simulate the whole record",
                stacklevel=3,
            )
    return duration


@dataclass(frozen=True)
class ZeroLoad(Load):
    """No load (the oscillator stays exactly at rest)."""

    kind: ClassVar[str] = "zero"


@dataclass(frozen=True)
class BandLimitedNoise(Load):
    """Band-limited Gaussian noise f(t) [N] by spectral representation:

    ``f(t) = std * sqrt(2 / N) * sum_k cos(w_k t + phi_k)``, with ``w_k`` the midpoints of N
    equal bands over [omega_low, omega_high] [rad/s] and ``phi_k`` uniform phases from the
    random stream (seed, "band_limited_noise", realization). Variance std^2, flat spectrum
    over the band, Gaussian as N grows; smooth, so the integrator keeps its order.
    """

    kind: ClassVar[str] = "band_limited_noise"

    std: float
    omega_low: float
    omega_high: float
    n_components: int = 200
    seed: int = 0
    realization: int = 0

    def __post_init__(self) -> None:
        check_fields(self)
        from ._arrays import as_count, as_seed

        for name in ("std", "omega_low", "omega_high"):
            object.__setattr__(self, name, as_finite_float(name, getattr(self, name)))
        as_count("n_components", self.n_components, minimum=1, maximum=100_000)
        as_seed(self.seed)
        as_count("realization", self.realization, minimum=0, maximum=2**64 - 1)
        self._validate()


@dataclass(frozen=True)
class KanaiTajimi(Load):
    """Earthquake-like ground acceleration a_g(t) [m/s^2]: unit white noise (piecewise
    constant over ``dt``, from the stream (seed, "kanai_tajimi", realization)) through the
    Kanai-Tajimi filter ``x'' + 2 zeta_g omega_g x' + omega_g^2 x = -n(t)``,
    ``a_g = -(2 zeta_g omega_g x' + omega_g^2 x)``, under the envelope (t / t_rise)^2 up to
    t_rise, 1 up to t_strong, then exp(-decay (t - t_strong)), scaled to max ``|a_g|`` = pga.
    The record is linearly interpolated (the integrator stops at its knots). Use
    ``BaseExcitation(KanaiTajimi(...), mass)`` to load a structure with f = -m a_g.
    """

    kind: ClassVar[str] = "kanai_tajimi"

    pga: float
    omega_g: float = 15.6
    zeta_g: float = 0.6
    t_rise: float = 2.0
    t_strong: float = 8.0
    decay: float = 0.5
    duration: float = 20.0
    dt: float = 0.005
    seed: int = 0
    realization: int = 0

    def __post_init__(self) -> None:
        check_fields(self)
        from ._arrays import as_count, as_seed

        for name in ("pga", "omega_g", "zeta_g", "t_rise", "t_strong", "decay", "duration", "dt"):
            object.__setattr__(self, name, as_finite_float(name, getattr(self, name)))
        as_seed(self.seed)
        as_count("realization", self.realization, minimum=0, maximum=2**64 - 1)
        self._validate()

"""Chain-like structures (docs/theory/chain.md): shear buildings of n floors with a BLH
law in every story, simulated from rest under a base acceleration and/or floor forces."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from ._arrays import as_count, as_finite_float, as_float_array, check_fields, checked
from ._result import SingleResult
from .exceptions import InvalidArgumentError
from .loads import Load, record_end, resolve_duration
from .params import BLHParams

__all__ = ["Chain", "ChainRecord", "simulate_chain"]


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


@checked
def simulate_chain(
    chain: Chain,
    base_acceleration: Load | None = None,
    *,
    floor_forces=None,
    duration: float | None = None,
    dt: float = 0.01,
    min_substeps: int = 2,
    max_events: int = 1_000_000,
) -> ChainRecord:
    """Simulate a chain from rest under a base acceleration a_g(t) [m/s^2] (a ground
    motion: ``Accelerogram``, ``KanaiTajimi``, ``Harmonic``, ...) and/or ``floor_forces``
    (a sequence of one load or None per floor). The duration defaults to a record's."""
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
    if base_acceleration is None and all(f is None for f in forces):
        raise InvalidArgumentError(
            "invalid load: give a base_acceleration, floor_forces, or both", parameter="base_acceleration"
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
    d = _core.simulate_chain(
        masses=list(chain.masses),
        stories=list(chain.stories),
        base_acceleration=base_acceleration,
        floor_forces=forces,
        duration=duration,
        dt=as_finite_float("dt", dt),
        min_substeps=as_count("min_substeps", min_substeps, minimum=1, maximum=1_000_000),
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

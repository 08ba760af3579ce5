"""Physical parameters of the bilinear hysteretic oscillator (docs/theory/model.md)."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from . import _core
from ._arrays import as_finite_float, as_float_array, check_fields
from .exceptions import InvalidArgumentError

__all__ = ["K0", "PARAMETER_NAMES", "BLHParams"]

#: Nominal stiffness scale of the paper, k0 = (2 pi)^2 N/m.
K0: float = _core.K0

#: Names in the order of :meth:`BLHParams.as_array` and of ensemble ``params`` columns.
PARAMETER_NAMES: tuple[str, ...] = tuple(_core.PARAMETER_NAMES)

#: Other names accepted for a parameter (``"x_y"`` for ``"yield_displacement"``).
PARAMETER_ALIASES: dict[str, str] = dict(_core.PARAMETER_ALIASES)


@dataclass(frozen=True)
class BLHParams:
    """Damped bilinear hysteretic oscillator ``m a + r(x, v, z) = f(t)``.

    The defaults are the paper's nominal ("reference") system.

    Parameters
    ----------
    mass : float
        m [kg], > 0.
    yield_displacement : float
        x_y [m], > 0; first yield from rest at force k1 x_y.
    k1 : float
        Stiffness in the elastic range [N/m], > 0.
    k2 : float
        Stiffness in the yielded range [N/m], >= 0 (0: elastic-perfectly plastic).
        k2 > k1 is accepted but the element is then not passive.
    c1, c2 : float
        Viscous damping while elastic / yielding [N s/m], >= 0.
    """

    mass: float = 1.0
    yield_displacement: float = 0.02
    k1: float = K0
    k2: float = 0.1 * K0
    c1: float = 0.01
    c2: float = 0.01

    def __post_init__(self) -> None:
        check_fields(self)
        for f in fields(self):
            object.__setattr__(self, f.name, as_finite_float(f.name, getattr(self, f.name), allowed="see BLHParams"))
        _core.validate_params(self)

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        return (self.mass, self.yield_displacement, self.k1, self.k2, self.c1, self.c2)

    def as_array(self) -> np.ndarray:
        """``[m, x_y, k1, k2, c1, c2]`` as a float64 array of shape (6,)."""
        return np.array(self.as_tuple())

    @classmethod
    def from_array(cls, a) -> BLHParams:
        """Parameters from ``[m, x_y, k1, k2, c1, c2]`` (exactly six values)."""
        a = as_float_array("a", a)
        if a.shape != (6,):
            raise InvalidArgumentError(
                f"invalid a: needs the 6 values ({', '.join(PARAMETER_NAMES)}), got {a.shape[0]}", parameter="a"
            )
        return cls(*map(float, a))

    def replace(self, **changes) -> BLHParams:
        """A copy with some fields changed (validated)."""
        return replace(self, **changes)

    @property
    def yield_force(self) -> float:
        """First yield force k1 x_y [N]."""
        return self.k1 * self.yield_displacement

"""Distributions of random parameters (docs/theory/sampling.md). Draws happen in the Rust core, keyed by
(seed, parameter name, sample index); these classes only describe the law."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from . import _core
from ._arrays import as_finite_float, check_fields
from .exceptions import InvalidArgumentError

__all__ = ["Distribution", "LogNormal", "TruncatedNormal", "Uniform"]


class Distribution:
    """Base class of distributions. The core reads one by its ``kind`` and its fields."""

    #: the name by which the core knows the law
    kind: ClassVar[str]

    def moments(self) -> tuple[float, float]:
        """Exact (mean, standard deviation) of the distribution actually sampled."""
        return _core.distribution_moments(self)


@dataclass(frozen=True)
class TruncatedNormal(Distribution):
    """Gaussian N(mean, std^2) restricted to [lower, upper].

    ``method="inverse_cdf"`` (default) draws by the inverse CDF of the truncated law: one
    uniform per draw, exact, never hangs. ``method="rejection"`` redraws until inside, as
    the paper did; an acceptance probability below 1e-6 is refused.
    """

    kind: ClassVar[str] = "truncated_normal"

    mean: float
    std: float
    lower: float = -math.inf
    upper: float = math.inf
    method: str = "inverse_cdf"

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("mean", "std", "lower", "upper"):
            object.__setattr__(self, name, as_finite_float(name, getattr(self, name)))
        if self.method not in ("inverse_cdf", "rejection"):
            raise InvalidArgumentError(f"invalid method = {self.method!r}: must be 'inverse_cdf' or 'rejection'")
        _core.distribution_moments(self)

    @classmethod
    def paper(
        cls, mean: float, *, cv: float = 0.5, lower_fraction: float = 0.01, method: str = "inverse_cdf"
    ) -> TruncatedNormal:
        """The paper's law: CV 0.5, truncated below at 1 % of the mean."""
        return cls(mean, cv * abs(mean), lower_fraction * mean, math.inf, method)

    @property
    def germ_bounds(self) -> tuple[float, float]:
        """The truncation bounds of the standardized germ xi = (p - mean) / std."""
        return ((self.lower - self.mean) / self.std, (self.upper - self.mean) / self.std)


@dataclass(frozen=True)
class Uniform(Distribution):
    """Uniform on [low, high]."""

    kind: ClassVar[str] = "uniform"

    low: float
    high: float

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("low", "high"):
            object.__setattr__(self, name, as_finite_float(name, getattr(self, name)))
        _core.distribution_moments(self)


@dataclass(frozen=True)
class LogNormal(Distribution):
    """Lognormal with the given median and standard deviation of log."""

    kind: ClassVar[str] = "lognormal"

    median: float
    sigma_log: float

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("median", "sigma_log"):
            object.__setattr__(self, name, as_finite_float(name, getattr(self, name)))
        _core.distribution_moments(self)

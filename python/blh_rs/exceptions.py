"""Exception hierarchy of blh_rs.

Every error raised by the package derives from :class:`BlhError`. Errors caused by the
caller's arguments also derive from :class:`ValueError`, so ``except ValueError`` works
as with numpy and scipy. Each instance raised from the Rust core carries ``kind`` (a
short machine-readable name) and, where it applies, structured fields such as
``parameter``, ``allowed``, ``rank``, ``n_coef`` or ``t``.
"""

from __future__ import annotations

__all__ = [
    "ArgumentTypeError",
    "BlhError",
    "CancelledError",
    "DivergenceError",
    "IdentificationError",
    "InternalError",
    "InvalidArgumentError",
    "LoadCoverageError",
    "MeasurementFileError",
    "ModelFileError",
    "RankDeficientError",
    "SamplingError",
    "SimulationError",
    "StudyFileError",
]


class BlhError(Exception):
    """Base class of every blh_rs error."""

    kind: str = "error"


class InvalidArgumentError(BlhError, ValueError):
    """An argument is outside its allowed range, of the wrong shape or type;
    ``parameter`` names it where it is known."""

    kind = "invalid_argument"

    def __init__(self, message: str = "", *, parameter: str | None = None) -> None:
        super().__init__(message)
        if parameter is not None:
            self.parameter = parameter


class ArgumentTypeError(InvalidArgumentError, TypeError):
    """An argument of the wrong type (also a ``TypeError``); ``parameter`` names it."""

    kind = "argument_type"


class LoadCoverageError(InvalidArgumentError):
    """A sampled load does not cover the simulated time span."""

    kind = "load_coverage"


class IdentificationError(BlhError):
    """The restoring-force fit cannot be computed from this record."""

    kind = "identification"


class RankDeficientError(IdentificationError):
    """The design matrix has lower rank than the number of coefficients (``rank``, ``n_coef``)."""

    kind = "rank_deficient"


class SimulationError(BlhError):
    """The integrator stopped (step or event guard)."""

    kind = "simulation"


class DivergenceError(SimulationError):
    """The response diverged (non-finite or outside the allowed region) at time ``t``."""

    kind = "diverged"


class SamplingError(BlhError):
    """Random parameters cannot be drawn as asked (e.g. hopeless rejection sampling)."""

    kind = "sampling"


class ModelFileError(BlhError):
    """A model file that cannot be read: missing, truncated, foreign or of an unknown
    version. ``path`` names the file."""

    kind = "model_file"

    def __init__(self, message: str, *, path: str = "") -> None:
        super().__init__(message)
        self.path = path


class MeasurementFileError(BlhError):
    """A measurement or accelerogram file that cannot be read; ``path`` names it and
    ``line`` the line (1-based) where that is known."""

    kind = "measurement_file"

    def __init__(self, message: str, *, path: str = "", line: int | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.line = line


class StudyFileError(BlhError):
    """A study file that cannot be read: missing, truncated, foreign or incomplete;
    ``path`` names it."""

    kind = "study_file"

    def __init__(self, message: str, *, path: str = "") -> None:
        super().__init__(message)
        self.path = path


class CancelledError(BlhError):
    """A run was cancelled."""

    kind = "cancelled"


class InternalError(BlhError):
    """A bug in blh_rs (a Rust panic caught at the boundary). Please report it."""

    kind = "internal"

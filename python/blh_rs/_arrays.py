"""The one place where user arrays are checked and converted to float64."""

from __future__ import annotations

import numpy as np

from .exceptions import InvalidArgumentError

# absurd sizes are refused before numpy allocates anything
MAX_ELEMENTS = 1 << 31


def as_float_array(name: str, value, *, ndim: int = 1, min_length: int = 0) -> np.ndarray:
    """Return ``value`` as a C-contiguous float64 array of ``ndim`` dimensions.

    Anything numpy converts to float64 without loss of meaning is accepted (lists,
    integer and boolean arrays, strided views); complex, object and string data are
    refused with an :class:`InvalidArgumentError` naming ``name``.
    """
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InvalidArgumentError(f"invalid {name}: cannot be read as an array ({exc})") from None
    if arr.dtype.kind == "c":
        raise InvalidArgumentError(
            f"invalid {name}: complex values are not accepted (dtype {arr.dtype}); pass the real part explicitly"
        )
    if arr.dtype.kind not in "biuf":
        raise InvalidArgumentError(f"invalid {name}: must be numeric (float64-convertible), got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise InvalidArgumentError(f"invalid {name}: must be {ndim}-dimensional, got shape {arr.shape}")
    if arr.size > MAX_ELEMENTS:
        raise InvalidArgumentError(f"invalid {name}: {arr.size} elements exceed the limit of {MAX_ELEMENTS}")
    if ndim == 1 and arr.shape[0] < min_length:
        raise InvalidArgumentError(f"invalid {name}: needs at least {min_length} values, got {arr.shape[0]}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def as_finite_float(name: str, value, *, allowed: str = "finite") -> float:
    """A Python float from a real scalar, or an InvalidArgumentError naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidArgumentError(f"invalid {name} = {value!r}: must be a real number ({allowed})")
    return float(value)


def as_count(name: str, value, *, minimum: int = 0, maximum: int | None = None) -> int:
    """An int in [minimum, maximum], or an InvalidArgumentError naming ``name`` and the range."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InvalidArgumentError(f"invalid {name} = {value!r}: must be an integer >= {minimum}")
    value = int(value)
    if value < minimum or (maximum is not None and value > maximum):
        hi = "" if maximum is None else f" and <= {maximum}"
        raise InvalidArgumentError(f"invalid {name} = {value}: must be an integer >= {minimum}{hi}")
    return value


def as_seed(value) -> int:
    """A seed in [0, 2**64)."""
    return as_count("seed", value, minimum=0, maximum=2**64 - 1)

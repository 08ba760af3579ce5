"""The one place where user inputs are checked: arrays converted to float64, scalars and
counts, and the types of every public entry point's arguments (:func:`checked`,
:func:`check_fields`), read from their annotations."""

from __future__ import annotations

import collections.abc
import dataclasses
import functools
import inspect
import types
import typing

import numpy as np

from .exceptions import ArgumentTypeError, InvalidArgumentError

#: The core's unsigned integers hold [0, 2**64).
U64_MAX = 2**64 - 1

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
        raise ArgumentTypeError(
            f"invalid {name} = {value!r}: must be a real number ({allowed}), got {type(value).__name__}",
            parameter=name,
        )
    try:
        return float(value)
    except OverflowError:
        raise InvalidArgumentError(f"invalid {name} = {value}: too large for a float", parameter=name) from None


def as_count(name: str, value, *, minimum: int = 0, maximum: int | None = None) -> int:
    """An int in [minimum, maximum] (maximum defaults to the core's 2**64 - 1, so no
    integer reaches the core out of its range), or an InvalidArgumentError naming ``name``
    and the range."""
    maximum = U64_MAX if maximum is None else maximum
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ArgumentTypeError(
            f"invalid {name} = {value!r}: must be an integer in [{minimum}, {maximum}], got {type(value).__name__}",
            parameter=name,
        )
    value = int(value)
    if value < minimum or value > maximum:
        raise InvalidArgumentError(
            f"invalid {name} = {value}: must be an integer in [{minimum}, {maximum}]", parameter=name
        )
    return value


def as_seed(value) -> int:
    """A seed in [0, 2**64)."""
    return as_count("seed", value, minimum=0, maximum=2**64 - 1)


# --- argument types, from annotations -------------------------------------------------


def _describe(hint) -> str:
    """The expected type in words: "a Load", "an IntegratorOptions or None", "a str"."""
    args = [a for a in typing.get_args(hint)] if _is_union(hint) else [hint]
    words = []
    for a in args:
        if a is type(None):
            continue
        origin = typing.get_origin(a) or a
        if origin in (collections.abc.Callable,):
            words.append("a callable")
        else:
            name = getattr(origin, "__name__", str(origin))
            words.append(("an " if name[:1].lower() in "aeiou" else "a ") + name)
    text = " or ".join(words)
    return text + (" or None" if type(None) in args else "")


def _is_union(hint) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType)


def _checkable(hint) -> tuple | None:
    """The runtime types an annotation asks for, or None when the function converts the
    value itself (numbers, arrays, sequences, mappings and unannotated arguments)."""
    args = typing.get_args(hint) if _is_union(hint) else (hint,)
    out = []
    for a in args:
        origin = typing.get_origin(a) or a
        if a is type(None):
            out.append(type(None))
        elif origin is collections.abc.Callable:
            out.append(collections.abc.Callable)
        elif origin is str:
            out.append(str)
        elif isinstance(origin, type) and origin.__module__.startswith("blh_rs"):
            out.append(origin)
        else:
            return None  # converted (and checked) by the function itself
    return tuple(out) or None


def check_value(name: str, value, hint) -> None:
    """Raises :class:`ArgumentTypeError` naming ``name`` when ``value`` is not of the
    package type, str or callable that ``hint`` asks for."""
    want = _checkable(hint)
    if want is None:
        return
    for t in want:
        if t is collections.abc.Callable and callable(value):
            return
        if t is not collections.abc.Callable and isinstance(value, t):
            return
    raise ArgumentTypeError(
        f"invalid {name} = {value!r:.80}: must be {_describe(hint)}, got {type(value).__name__}", parameter=name
    )


@functools.cache
def _hints(obj) -> dict:
    return typing.get_type_hints(obj)


def checked(fn):
    """Checks the types of ``fn``'s arguments against its annotations at every call
    (package types, str and callables; numbers and arrays are converted inside ``fn``)."""
    sig = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            bound = sig.bind(*args, **kwargs)
        except TypeError as exc:
            raise ArgumentTypeError(f"{fn.__name__}(): {exc}") from None
        hints = _hints(fn)
        for name, value in bound.arguments.items():
            if name in hints and sig.parameters[name].kind not in (
                inspect.Parameter.VAR_POSITIONAL,
                inspect.Parameter.VAR_KEYWORD,
            ):
                check_value(name, value, hints[name])
        return fn(*args, **kwargs)

    return wrapper


def check_fields(obj) -> None:
    """:func:`check_value` for every field of a dataclass instance (from ``__post_init__``)."""
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        if f.name in hints:
            check_value(f.name, getattr(obj, f.name), hints[f.name])

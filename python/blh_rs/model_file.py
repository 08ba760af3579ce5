"""Versioned model files: an identified model (any class) with its units and provenance,
as JSON that round-trips exactly (floats are written with ``repr``, which reads back to
the same bits).

Layout (version 1)::

    {"format": "blh-rs-model", "version": 1, "class": "prandtl_ishlinskii",
     "parameters": {"a": ..., "w_1": ..., "c": ...}, "units": {"a": "N/m", ...},
     "thresholds": [...], "mass": 1.0,
     "fit": {"nmse": ..., "eps": ..., "status": 0, "message": "ok", ...},
     "provenance": {"blh_rs": "0.1.0", "git_commit": "...", "created": "...", ...}}

The Chebyshev class stores its basis, orders, coefficients (numpy's ``chebvander2d``
layout) and normalization ranges instead of named parameters.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os

import numpy as np

from . import _core
from ._arrays import checked
from .exceptions import InvalidArgumentError, ModelFileError
from .identification import LawFit, NormalizationRanges, RestoringForceFit

__all__ = ["FORMAT", "VERSION", "load_model", "save_model"]

FORMAT = "blh-rs-model"
VERSION = 1

_UNITS = {
    "blh": {"yield_displacement": "m", "k1": "N/m", "k2": "N/m", "c1": "N s/m", "c2": "N s/m"},
    "bouc_wen": {"k": "N/m", "alpha": "1", "beta": "1/m^n", "gamma": "1/m^n", "n": "1", "c": "N s/m"},
}


def _units(model: str, names) -> dict:
    if model == "prandtl_ishlinskii":
        return {n: ("N s/m" if n == "c" else "N/m") for n in names}
    return {n: _UNITS[model][n] for n in names}


def _float(value) -> float | str:
    # JSON has no inf or NaN: they are written as strings and read back
    value = float(value)
    return value if math.isfinite(value) else repr(value)


@checked
def save_model(fit, path, *, provenance: dict | None = None) -> str:
    """Write ``fit`` (a :class:`LawFit` or :class:`RestoringForceFit`) to ``path`` as a
    versioned JSON model file; returns the path. ``provenance`` adds user fields (the
    test, the specimen, ...) to the recorded version, commit and time."""
    prov = {
        "blh_rs": _core.__version__,
        "git_commit": _core.GIT_COMMIT,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    if provenance is not None:
        if not isinstance(provenance, dict):
            raise InvalidArgumentError(f"invalid provenance: must be a dict, got {type(provenance).__name__}")
        prov.update({str(k): v for k, v in provenance.items()})
    if isinstance(fit, LawFit):
        doc = {
            "class": fit.model,
            "parameters": {n: _float(v) for n, v in zip(fit.parameter_names, fit.parameters)},
            "standard_errors": {n: _float(v) for n, v in zip(fit.parameter_names, fit.standard_errors)},
            "units": _units(fit.model, fit.parameter_names),
            "thresholds": [_float(t) for t in fit.thresholds],
            "mass": _float(fit.mass),
            "identified_range": None if fit.identified_range is None else [_float(v) for v in fit.identified_range],
            "fit": {
                "nmse": _float(fit.nmse),
                "eps": _float(fit.eps),
                "censored": bool(fit.censored),
                "unsaturated": [bool(u) for u in fit.unsaturated],
                "status": int(fit.status),
                "message": fit.message,
            },
        }
    elif isinstance(fit, RestoringForceFit):
        doc = {
            "class": "chebyshev",
            "basis": fit.basis,
            "order": list(fit.order),
            "coefficients": [[_float(c) for c in row] for row in fit.coefficients],
            "ranges": [_float(v) for v in fit.ranges.as_tuple()],
            "units": {"coefficients": "N", "ranges": "m, m, m/s, m/s (x_mid, x_half, v_mid, v_half)"},
            "fit": {"nmse": _float(fit.nmse), "eps": _float(fit.eps), "rank": int(fit.rank), "method": fit.method},
        }
    else:
        raise InvalidArgumentError(f"invalid fit: must be a LawFit or RestoringForceFit, got {type(fit).__name__}")
    doc = {"format": FORMAT, "version": VERSION, **doc, "provenance": prov}
    path = os.fspath(path)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    return path


def _read_float(path, where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ModelFileError(f"model file {path}: {where} is not a number ({value!r})", path=path)
    try:
        return float(value)
    except ValueError:
        raise ModelFileError(f"model file {path}: {where} is not a number ({value!r})", path=path) from None


@checked
def load_model(path):
    """Read a model file written by :func:`save_model`: a :class:`LawFit` or a
    :class:`RestoringForceFit` with the same parameters, bit for bit (the provenance stays
    in the file; read it with :mod:`json`).

    Raises
    ------
    ModelFileError
        The file is missing, empty, truncated, not JSON, not a blh-rs model, of a newer
        version, or has a missing or malformed field; the message names the file and the field.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as exc:
        raise ModelFileError(f"model file {path}: cannot be read ({exc.strerror})", path=path) from None
    except UnicodeDecodeError:
        raise ModelFileError(f"model file {path}: not a text (JSON) file", path=path) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"model file {path}: not valid JSON (line {exc.lineno}: {exc.msg})", path=path) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ModelFileError(f'model file {path}: not a blh-rs model file (no "format": "{FORMAT}")', path=path)
    version = doc.get("version")
    if version != VERSION:
        raise ModelFileError(
            f"model file {path}: version {version!r} is not supported (this blh-rs reads {VERSION})", path=path
        )

    def field(name, kind):
        if name not in doc:
            raise ModelFileError(f"model file {path}: the field {name!r} is missing", path=path)
        value = doc[name]
        if not isinstance(value, kind):
            raise ModelFileError(f"model file {path}: the field {name!r} has the wrong type", path=path)
        return value

    model = field("class", str)
    fit = field("fit", dict)
    if model == "chebyshev":
        coef = np.array(
            [[_read_float(path, "coefficients", c) for c in row] for row in field("coefficients", list)], dtype=float
        )
        order = tuple(int(o) for o in field("order", list))
        ranges = NormalizationRanges(*[_read_float(path, "ranges", v) for v in field("ranges", list)])
        if coef.shape != (order[0] + 1, order[1] + 1):
            raise ModelFileError(f"model file {path}: coefficients of shape {coef.shape} for orders {order}", path=path)
        p = coef.size
        return RestoringForceFit(
            basis=field("basis", str),
            order=order,
            coefficients=coef,
            ranges=ranges,
            rank=int(fit.get("rank", p)),
            condition=float("nan"),
            singular_values=np.full(p, np.nan),
            covariance=np.full((p, p), np.nan),
            residual_variance=float("nan"),
            nmse=_read_float(path, "fit.nmse", fit.get("nmse", "nan")),
            eps=_read_float(path, "fit.eps", fit.get("eps", "nan")),
            n_points=0,
            min_norm=False,
            method=str(fit.get("method", "file")),
        )
    if model not in ("blh", "prandtl_ishlinskii", "bouc_wen"):
        raise ModelFileError(f"model file {path}: unknown model class {model!r}", path=path)
    params = field("parameters", dict)
    thresholds = [_read_float(path, "thresholds", t) for t in field("thresholds", list)]
    names = tuple(_core.parameter_names(model, len(thresholds)))
    if tuple(params) != names:
        raise ModelFileError(f"model file {path}: parameters {tuple(params)} where {model} has {names}", path=path)
    errors = doc.get("standard_errors", {})
    return LawFit(
        model=model,
        parameter_names=names,
        parameters=np.array([_read_float(path, f"parameters.{n}", params[n]) for n in names]),
        standard_errors=np.array([_read_float(path, f"standard_errors.{n}", errors.get(n, "nan")) for n in names]),
        nmse=_read_float(path, "fit.nmse", fit.get("nmse", "nan")),
        eps=_read_float(path, "fit.eps", fit.get("eps", "nan")),
        censored=bool(fit.get("censored", False)),
        unsaturated=np.array(fit.get("unsaturated", [False] * len(thresholds)), dtype=bool),
        thresholds=np.array(thresholds),
        mass=_read_float(path, "mass", field("mass", (int, float, str))),
        status=int(fit.get("status", 0)),
        message=str(fit.get("message", "")),
        identified_range=None
        if doc.get("identified_range") is None
        else tuple(_read_float(path, "identified_range", v) for v in doc["identified_range"]),
    )

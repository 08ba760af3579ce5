"""The noise study (docs/theory/noise.md): how measurement noise moves the identified
models. Every sample of a case is simulated, "measured" with noise at each signal-to-noise
ratio (acceleration, force and displacement channels), conditioned like a measured test
(v from the noisy displacement by the Savitzky-Golay derivative), identified, and compared
with the fit of its clean record, which is the ground truth here.

A nested design separates the two spreads: n2 samples with k noise draws each give the
noise-induced variance (within a sample) and the parameter-induced variance (between the
samples' means).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._arrays import as_count, as_finite_float, checked
from .._result import SingleResult
from ..ensemble import EnsembleCase, run_ensemble
from ..exceptions import InvalidArgumentError
from ..identification import MODEL_CLASSES, identify_batch, select_ridge
from ..measurement import _channel_noise, _savgol_velocity

__all__ = ["NoiseStudy", "noise_study"]


@dataclass(frozen=True, eq=False)
class NoiseStudy(SingleResult):
    """Rows of the noise study, one per (snr_db, model, parameter): ``bias`` and
    ``scatter`` (mean and std over the samples of the noisy minus the clean value),
    ``spread`` (the clean values' std over the samples, the parameter-induced spread),
    and from the nested design ``noise_std`` (within a sample) and ``parameter_std``
    (between the samples' means). ``ridge`` rows (snr_db, model, ridge, plain_rms_error,
    ridge_rms_error) compare the plain and the ridge fit of each linear class: RMS error of
    the penalized coefficients against the clean fit."""

    rows: list
    ridge: list
    options: dict
    status: int = 0
    message: str = "ok"

    def table(self, parameter: str) -> list[dict]:
        """The rows of one parameter (e.g. "C10", "eps", "k" of a class), by SNR."""
        return [r for r in self.rows if r["parameter"] == parameter]


def _measure(records: dict, f: np.ndarray, dt: float, snr_db: float, seed: int, window: int):
    """x, v, r of noisy measurements of records (n, T): noise on x, a and f, v from the
    noisy x, r = f - m a (unit mass)."""
    if math.isinf(snr_db):
        x, a, ff = records["x"], records["a"], np.broadcast_to(f, records["x"].shape)
    else:
        x = records["x"] + _channel_noise(records["x"], snr_db, seed, 0)
        a = records["a"] + _channel_noise(records["a"], snr_db, seed, 1)
        ff = f + _channel_noise(np.broadcast_to(f, records["x"].shape), snr_db, seed, 2)
    v = _savgol_velocity(x, dt, window)
    return np.ascontiguousarray(x), np.ascontiguousarray(v), np.ascontiguousarray(ff - a)


def _ridge_rows(snr_db, models, clean, fit, x, v, r, dt) -> list[dict]:
    """Plain against ridge fits of the linear classes at one noise level: the ridge is
    chosen by cross-validation on the noisy records (Chebyshev: 5 blocks of the first;
    Prandtl-Ishlinskii: forward hold-out over up to 20), and each fit is scored by the RMS
    error of its penalized coefficients against the clean fits (Chebyshev coefficients [N],
    stop weights [N/m])."""
    out = []
    for m in (m for m in ("chebyshev", "prandtl_ishlinskii") if m in models):
        if m == "chebyshev":
            choice = select_ridge(x[0], v[0], r[0])

            def penalized(f):
                return f.chebyshev.reshape(f.chebyshev.shape[0], -1)
        else:
            pick = np.linspace(0, x.shape[0] - 1, min(x.shape[0], 20)).round().astype(int)
            choice = select_ridge(x[pick], v[pick], r[pick], model=m, dt=dt, thresholds=clean[m].thresholds)

            def penalized(f):
                return f.parameters[:, 1:-1]

        plain = fit(m, x, v, r)
        ridged = fit(m, x, v, r, ridge=choice["ridge"])
        n = x.shape[0]
        truth = penalized(clean[m])[:n]
        ok = plain.ok & ridged.ok & clean[m].ok[:n]

        def rms(f, ok=ok, truth=truth, penalized=penalized):
            return float(np.sqrt(np.mean((penalized(f)[ok] - truth[ok]) ** 2)))

        out.append(
            dict(
                snr_db=snr_db,
                model=m,
                ridge=choice["ridge"],
                plain_rms_error=rms(plain),
                ridge_rms_error=rms(ridged),
            )
        )
    return out


def _params(fits, model: str):
    if model == "chebyshev":
        n = fits.chebyshev.shape[0]
        ox, ov = fits.order
        names = [f"C{i}{j}" for i in range(ox + 1) for j in range(ov + 1)]
        return names, fits.chebyshev.reshape(n, -1)
    return list(fits.parameter_names), fits.parameters


@checked
def noise_study(
    case: EnsembleCase,
    *,
    snr_db=(math.inf, 40.0, 30.0, 20.0),
    n: int = 2000,
    nested=(200, 10),
    models=("chebyshev",),
    seed: int = 0,
    smoothing_window: int = 11,
    n_threads: int = 0,
) -> NoiseStudy:
    """Bias and scatter of the identified parameters and of eps at each SNR [dB] (``inf``:
    noise-free), for each model class in ``models``, against each sample's clean fit; the
    nested design (n2 samples x k draws) separates the noise- and parameter-induced spread;
    the linear classes (Chebyshev, Prandtl-Ishlinskii) also get a ridge fit, its weight
    chosen by cross-validation (:func:`blh_rs.select_ridge`)."""
    levels = [as_finite_float("snr_db", s) for s in snr_db]
    n = as_count("n", n, minimum=2, maximum=10**6)
    n2, k = (as_count("nested", x, minimum=2, maximum=10**5) for x in nested)
    window = as_count("smoothing_window", smoothing_window, minimum=5, maximum=101)
    window += 1 - window % 2
    for m in models:
        if m not in MODEL_CLASSES:
            raise InvalidArgumentError(
                f"invalid models: {m!r} is not one of {', '.join(MODEL_CLASSES)}", parameter="models"
            )
    ens = run_ensemble(case, n=max(n, n2), seed=seed, sink="records", n_threads=n_threads)
    dt = float(ens.t[1] - ens.t[0])
    kw = dict(dt=dt, n_threads=n_threads)

    clean_x, clean_v, clean_r = _measure(ens.records, ens.f, dt, math.inf, seed, window)
    clean = {}

    def fit(model, x, v, r, **extra):
        if model == "prandtl_ishlinskii" and model in clean:
            # the clean fits' stop grid, so that w_k means the same stop in every fit
            extra.setdefault("thresholds", clean[model].thresholds)
        return identify_batch(x, v, r, model=model, **({} if model == "chebyshev" else kw), **extra)

    for m in models:
        clean[m] = fit(m, clean_x, clean_v, clean_r)
    rows, ridge_rows = [], []
    for s in levels:
        x, v, r = _measure({q: a[:n] for q, a in ens.records.items()}, ens.f, dt, s, seed + 1, window)
        for m in models:
            noisy = fit(m, x, v, r)
            names, p_noisy = _params(noisy, m)
            _, p_clean = _params(clean[m], m)
            p_clean = p_clean[:n]
            ok = noisy.ok & clean[m].ok[:n]
            # nested: n2 samples x k draws
            draws = []
            # noise-free draws are all the clean fit: one stands for k
            for j in range(1 if math.isinf(s) else k):
                xx, vv, rr = _measure({q: a[:n2] for q, a in ens.records.items()}, ens.f, dt, s, seed + 100 + j, window)
                draws.append(_params(fit(m, xx, vv, rr), m)[1])
            nested_p = np.stack(draws, axis=1)  # (n2, k, p)
            for c, name in enumerate(names):
                err = (p_noisy[:, c] - p_clean[:, c])[ok]
                rows.append(
                    dict(
                        snr_db=s,
                        model=m,
                        parameter=name,
                        bias=float(err.mean()),
                        scatter=float(err.std(ddof=1)),
                        spread=float(p_clean[ok, c].std(ddof=1)),
                        noise_std=0.0
                        if math.isinf(s)
                        else float(np.sqrt(np.nanmean(np.nanvar(nested_p[:, :, c], axis=1, ddof=1)))),
                        parameter_std=float(np.nanstd(np.nanmean(nested_p[:, :, c], axis=1), ddof=1)),
                    )
                )
            e_err = (noisy.eps - clean[m].eps[:n])[ok]
            rows.append(
                dict(
                    snr_db=s,
                    model=m,
                    parameter="eps",
                    bias=float(e_err.mean()),
                    scatter=float(e_err.std(ddof=1)),
                    spread=float(clean[m].eps[:n][ok].std(ddof=1)),
                    noise_std=float("nan"),
                    parameter_std=float("nan"),
                )
            )
        if not math.isinf(s):
            ridge_rows += _ridge_rows(s, models, clean, fit, x, v, r, dt)
    options = dict(snr_db=levels, n=n, nested=(n2, k), models=tuple(models), seed=seed, smoothing_window=window)
    return NoiseStudy(rows, ridge_rows, options)

"""One function per figure of the paper study (the paper's Figs. 2-12).

Each takes the study arrays (``PaperStudy.arrays()`` or ``load_study(path)``) and an
optional ``fig`` (multi-panel figures) or ``ax`` (single panels), so figures compose in
notebooks. Rows are cases where the paper's layout has them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..params import PARAMETER_NAMES
from ..uq import stats

__all__ = [
    "FigureWorkers",
    "coefficient_histograms",
    "eps_pdf",
    "excitation_and_response",
    "identified_vs_exact",
    "mean_sigma_bands",
    "mean_std_histories",
    "paper_figures",
    "parameter_samples",
    "pce_error_vs_degree",
    "pce_pdfs",
    "render_paper_figures",
    "restoring_force_surface",
    "rms_contribution_histograms",
    "sobol_indices",
    "xrms_pdf",
    "xrms_probability",
]

LABELS = {
    "yield_displacement": "$x_y$ [m]",
    "k1": "$k_1$ [N/m]",
    "k2": "$k_2$ [N/m]",
    "x_rms": "$x_{RMS}$ [m]",
    "r_rms": "$r_{RMS}$ [N]",
    "eps": r"$\epsilon = \sqrt{nmse}$",
    "a10": "$a_{10}$ [N/m]",
    "a01": "$a_{01}$ [N s/m]",
    "a30": "$a_{30}$ [N/m$^3$]",
    "a03": "$a_{03}$ [N s$^3$/m$^3$]",
}
CASE_COLORS = {1: "C0", 2: "C1", 3: "C2", 4: "C3"}


def _plt():
    import matplotlib.pyplot as plt

    return plt


def _fig(fig, nrows, ncols, size, **kw):
    plt = _plt()
    if fig is None:
        fig = plt.figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _filled_histogram(ax, values, *, bins: int, range=None, **style):
    """A density histogram drawn as one filled outline. ax.hist draws one patch per bin,
    and adding and drawing those patches was most of the time of the histogram grids."""
    density, edges = np.histogram(values, bins=bins, range=range, density=True)
    return ax.stairs(density, edges, fill=True, **style)


def _cases(a) -> list[int]:
    return sorted(int(k[4:].split("/")[0]) for k in a if k.startswith("case") and k.endswith("/params"))


def _ok(a, k):
    return a[f"case{k}/status"] == 0


def excitation_and_response(a, *, fig=None):
    """Fig. 2: the excitation f(t), the reference r(t), phase plot v-x, hysteresis r-x."""
    fig, ax = _fig(fig, 2, 2, (10, 7))
    t = a["reference/t"]
    ax[0, 0].plot(t, a["reference/f"], lw=1)
    ax[0, 0].set(xlabel="t [s]", ylabel="f [N]", title="excitation (swept sine)")
    ax[0, 1].plot(t, a["reference/r"], lw=1, color="C3")
    ax[0, 1].set(xlabel="t [s]", ylabel="r [N]", title="restoring force, reference case")
    ax[1, 0].plot(a["reference/x"], a["reference/v"], lw=0.8)
    ax[1, 0].set(xlabel="x [m]", ylabel="v [m/s]", title="phase plot")
    ax[1, 1].plot(a["reference/x"], a["reference/r"], lw=0.8, color="C3")
    ax[1, 1].set(xlabel="x [m]", ylabel="r [N]", title="hysteresis")
    for x in ax.flat:
        x.grid(alpha=0.3)
    return fig


def parameter_samples(a, *, fig=None):
    """Fig. 3: per random parameter: value vs sample index, histogram with the
    moment-matched Gaussian, normal probability plot."""
    cases = _cases(a)
    rows = []
    for name, k in (("yield_displacement", 1), ("k1", 2), ("k2", 3)):
        src = k if k in cases else (4 if 4 in cases else None)
        if src is not None:
            rows.append((name, src))
    fig, ax = _fig(fig, len(rows), 3, (12, 3.2 * len(rows)))
    for r, (name, k) in enumerate(rows):
        col = a[f"case{k}/params"][:, PARAMETER_NAMES.index(name)]
        ax[r, 0].plot(col, ".", ms=2)
        ax[r, 0].set(xlabel="sample index", ylabel=LABELS[name], title=f"{LABELS[name]} (case {k})")
        dens, edges, pdf = stats.gaussian_histogram(col, bins=40)
        ax[r, 1].stairs(dens, edges, fill=True, alpha=0.5)
        ax[r, 1].plot(0.5 * (edges[1:] + edges[:-1]), pdf, "k-", lw=1.2, label="Gaussian, same moments")
        ax[r, 1].set(xlabel=LABELS[name], ylabel="pdf")
        ax[r, 1].legend(fontsize=8)
        osm, osr, (slope, icpt, _) = stats.normal_probability(col)
        ax[r, 2].plot(osm, osr, ".", ms=2)
        ax[r, 2].plot(osm, slope * osm + icpt, "k-", lw=1)
        ax[r, 2].set(xlabel="standard normal quantile", ylabel=LABELS[name], title="normal probability plot")
    for x in ax.flat:
        x.grid(alpha=0.3)
    return fig


def xrms_probability(a, *, fig=None):
    """Fig. 4: x_RMS per sample, sorted, on normal probability paper, per case."""
    cases = _cases(a)
    fig, ax = _fig(fig, 1, len(cases), (3.6 * len(cases), 3.4))
    for c, k in enumerate(cases):
        osm, osr, (slope, icpt, _) = stats.normal_probability(a[f"case{k}/x_rms"], _ok(a, k))
        ax[0, c].plot(osm, osr, ".", ms=2, color=CASE_COLORS[k])
        ax[0, c].plot(osm, slope * osm + icpt, "k-", lw=1)
        ax[0, c].set(title=f"case {k}", xlabel="standard normal quantile", ylabel=LABELS["x_rms"] if c == 0 else None)
        ax[0, c].grid(alpha=0.3)
    return fig


def _pdf_overlay(a, key, ax, label):
    for k in _cases(a):
        v = a[f"case{k}/{key}"][_ok(a, k)]
        ax.hist(v, bins=50, density=True, histtype="step", lw=1.4, color=CASE_COLORS[k], label=f"case {k}")
    ax.set(xlabel=label, ylabel="pdf")
    ax.legend()
    ax.grid(alpha=0.3)


def xrms_pdf(a, *, ax=None):
    """Fig. 5: pdf of x_RMS for the cases."""
    if ax is None:
        _, ax = _plt().subplots(figsize=(6, 4), layout="constrained")
    _pdf_overlay(a, "x_rms", ax, LABELS["x_rms"])
    ax.set_title("pdf of $x_{RMS}$")
    return ax.figure


def mean_std_histories(a, quantity="r", *, fig=None):
    """Figs. 6, 7: ensemble mean and standard deviation of r(t) or x(t); the
    single-parameter cases overlaid, case 4 dashed."""
    fig, ax = _fig(fig, 2, 1, (9, 6), sharex=True)
    t = a["reference/t"]
    unit = "N" if quantity == "r" else "m"
    for k in _cases(a):
        ls = "--" if k == 4 else "-"
        ax[0, 0].plot(t, a[f"case{k}/history/{quantity}/mean"], ls, lw=1, color=CASE_COLORS[k], label=f"case {k}")
        ax[1, 0].plot(t, a[f"case{k}/history/{quantity}/std"], ls, lw=1, color=CASE_COLORS[k], label=f"case {k}")
    ax[0, 0].plot(t, a[f"reference/{quantity}"], color="0.5", lw=0.8, alpha=0.7, label="reference")
    ax[0, 0].set(ylabel=f"E[{quantity}(t)] [{unit}]")
    ax[1, 0].set(xlabel="t [s]", ylabel=rf"$\sigma_{quantity}(t)$ [{unit}]")
    fig.suptitle(f"ensemble mean and standard deviation of {quantity}(t)")
    ax[0, 0].legend(fontsize=8, ncol=5, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    for x in ax.flat:
        x.grid(alpha=0.3)
    return fig


def mean_sigma_bands(a, quantity="x", *, fig=None):
    """Fig. 8: mean +- sigma band and the 5-95 % percentile band per case."""
    cases = _cases(a)
    fig, ax = _fig(fig, len(cases), 1, (9, 2.4 * len(cases)), sharex=True)
    t = a["reference/t"]
    unit = "N" if quantity == "r" else "m"
    for r, k in enumerate(cases):
        m, s = a[f"case{k}/history/{quantity}/mean"], a[f"case{k}/history/{quantity}/std"]
        x = ax[r, 0]
        x.fill_between(
            t, a[f"case{k}/history/{quantity}/p05"], a[f"case{k}/history/{quantity}/p95"], color="0.85", label="5-95 %"
        )
        x.fill_between(t, m - s, m + s, color=CASE_COLORS[k], alpha=0.35, label=r"mean $\pm\,\sigma$")
        x.plot(t, m, color=CASE_COLORS[k], lw=1, label="mean")
        x.set(ylabel=f"{quantity} [{unit}]", title=f"case {k}")
        x.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.12), frameon=False)
    ax[-1, 0].set_xlabel("t [s]")
    return fig


def identified_vs_exact(a, fit, *, fig=None):
    """Fig. 9: exact r(t) against the identified rhat(t), reference case."""
    fig, ax = _fig(fig, 2, 1, (9, 5.5), sharex=True, height_ratios=[3, 1])
    t, r = a["reference/t"], a["reference/r"]
    rhat = fit.predict(a["reference/x"], a["reference/v"])
    ax[0, 0].plot(t, r, lw=1.2, label="exact r")
    ax[0, 0].plot(t, rhat, "--", lw=1.2, label=r"identified $\hat r$ (Chebyshev 3x3)")
    ax[0, 0].set(ylabel="r [N]", title=rf"reference case, $\epsilon$ = {fit.eps:.3f}")
    ax[0, 0].legend()
    ax[1, 0].plot(t, r - rhat, lw=0.8, color="C3")
    ax[1, 0].set(xlabel="t [s]", ylabel=r"$r - \hat r$ [N]")
    for x in ax.flat:
        x.grid(alpha=0.3)
    return fig


def eps_pdf(a, *, ax=None):
    """Fig. 10: pdf of eps per case."""
    if ax is None:
        _, ax = _plt().subplots(figsize=(6, 4), layout="constrained")
    _pdf_overlay(a, "eps", ax, LABELS["eps"])
    ax.set_title(r"pdf of the normalized error $\epsilon$")
    return ax.figure


def _hist_grid(a, columns: dict, fig, size_per=(2.9, 2.1)):
    cases = _cases(a)
    # a column's panels share one range, so only the bottom row labels its ticks
    shape = (size_per[0] * len(columns), size_per[1] * len(cases))
    fig, ax = _fig(fig, len(cases), len(columns), shape, sharex="col")
    for c, (name, getter) in enumerate(columns.items()):
        values = {k: getter(k)[_ok(a, k)] for k in cases}
        allv = np.concatenate(list(values.values()))
        lo, hi = np.percentile(allv, [0.5, 99.5])
        for r, k in enumerate(cases):
            _filled_histogram(ax[r, c], values[k], bins=40, range=(lo, hi), color=CASE_COLORS[k], alpha=0.7)
            ax[r, c].set_yticks([])
            if r == 0:
                ax[r, c].set_title(LABELS.get(name, name), fontsize=10)
            if c == 0:
                ax[r, c].set_ylabel(f"case {k}")
            if r == len(cases) - 1:
                ax[r, c].set_xlabel(LABELS.get(name, name), fontsize=9)
            ax[r, c].ticklabel_format(axis="x", style="sci", scilimits=(-2, 3))
    return fig


def coefficient_histograms(a, *, fig=None):
    """Fig. 11: histograms of a10, a01, a30 per case, one abscissa per coefficient."""
    cols = {n: (lambda k, i=int(n[1]), j=int(n[2]): a[f"case{k}/physical"][:, i, j]) for n in ("a10", "a01", "a30")}
    return _hist_grid(a, cols, fig, (3.6, 2.1))


def rms_contribution_histograms(a, *, fig=None):
    """Fig. 12: histograms of r_RMS and of the RMS contributions a10 x_RMS, a01 v_RMS,
    a30 x_RMS^3, a03 v_RMS^3 per case."""

    def contrib(k, i, j, which, power):
        return a[f"case{k}/physical"][:, i, j] * a[f"case{k}/{which}"] ** power

    cols = {
        "r_rms": lambda k: a[f"case{k}/r_rms"],
        "$a_{10} x_{RMS}$ [N]": lambda k: contrib(k, 1, 0, "x_rms", 1),
        "$a_{01} v_{RMS}$ [N]": lambda k: contrib(k, 0, 1, "v_rms", 1),
        "$a_{30} x_{RMS}^3$ [N]": lambda k: contrib(k, 3, 0, "x_rms", 3),
        "$a_{03} v_{RMS}^3$ [N]": lambda k: contrib(k, 0, 3, "v_rms", 3),
    }
    return _hist_grid(a, cols, fig)


def restoring_force_surface(a, fit, *, fig=None):
    """The identified surface rhat(x, v) of the reference case with the data points on it."""
    plt = _plt()
    if fig is None:
        fig = plt.figure(figsize=(8, 6), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    x, v, r = a["reference/x"], a["reference/v"], a["reference/r"]
    xg, vg = np.meshgrid(np.linspace(x.min(), x.max(), 40), np.linspace(v.min(), v.max(), 40))
    rg = fit.predict(xg.ravel(), vg.ravel()).reshape(xg.shape)
    ax.plot_surface(xg, vg, rg, cmap="viridis", alpha=0.6, lw=0)
    ax.scatter(x, v, r, s=3, c="k", depthshade=False, label="data r(x, v)")
    ax.set(xlabel="x [m]", ylabel="v [m/s]", zlabel="r [N]", title=r"identified $\hat r(x, v)$, reference case")
    ax.legend()
    return fig


def pce_pdfs(a, pce_results, *, fig=None):
    """PCE-implied PDFs of a10, a01, a30 (regression, truncated basis) over the Monte
    Carlo histograms, rows = cases."""
    cases = _cases(a)
    targets = ("a10", "a01", "a30")
    fig, ax = _fig(fig, len(cases), len(targets), (11, 2.3 * len(cases)))
    for r, k in enumerate(cases):
        for c, q in enumerate(targets):
            d = pce_results["pdf"][(k, q)]
            i, j = int(q[1]), int(q[2])
            v = a[f"case{k}/physical"][:, i, j][_ok(a, k)]
            x = ax[r, c]
            span = (d["grid"][0], d["grid"][-1])
            _filled_histogram(x, v, bins=50, range=span, color=CASE_COLORS[k], alpha=0.45, label="Monte Carlo")
            x.plot(d["grid"], d["pdf"], "k-", lw=1.3, label=f"PCE, degree {pce_results['degree']}")
            x.set_yticks([])
            if r == 0:
                x.set_title(LABELS[q], fontsize=10)
            if c == 0:
                x.set_ylabel(f"case {k}")
            x.ticklabel_format(axis="x", style="sci", scilimits=(-2, 3))
    ax[0, 0].legend(fontsize=8)
    return fig


def pce_error_vs_degree(a, pce_results, *, fig=None):
    """Leave-one-out error of the regression PCE against the polynomial degree."""
    from .constants import PCE_DEGREES

    fig, ax = _fig(fig, 1, 2, (10, 3.8))
    for c, q in enumerate(("a10", "x_rms")):
        for k in _cases(a):
            ax[0, c].semilogy(PCE_DEGREES, pce_results["loo"][(k, q)], "o-", color=CASE_COLORS[k], label=f"case {k}")
        ax[0, c].set(xlabel="total degree", ylabel="leave-one-out error / variance", title=LABELS[q])
        ax[0, c].grid(alpha=0.3, which="both")
    ax[0, 0].legend(fontsize=8)
    return fig


def sobol_indices(pce_results, *, ax=None):
    """First-order and total Sobol indices of case 4 per target, as grouped bars."""
    if ax is None:
        _, ax = _plt().subplots(figsize=(9, 4), layout="constrained")
    sob = pce_results["sobol"]
    targets = list(sob)
    names = sob[targets[0]]["names"]
    width = 0.8 / len(names)
    xs = np.arange(len(targets))
    for n, name in enumerate(names):
        first = [sob[q]["first"][n] for q in targets]
        total = [sob[q]["total"][n] for q in targets]
        label = LABELS.get(name, name).split(" [")[0]
        pos = xs - 0.4 + (n + 0.5) * width
        ax.bar(pos, total, width * 0.9, color=f"C{n}", alpha=0.35, label=f"{label} total")
        ax.bar(pos, first, width * 0.9, color=f"C{n}", label=f"{label} first order")
    ax.set_xticks(xs, [LABELS.get(q, q) for q in targets])
    ax.set(ylabel="Sobol index", ylim=(0, 1.05), title="case 4: which random parameter drives each quantity")
    ax.legend(fontsize=8, ncol=3)
    ax.grid(alpha=0.3, axis="y")
    return ax.figure


#: The figures of the paper study by file stem, each drawn from (arrays, reference fit,
#: PCE results); the PCE figures need the PCE section, and fig16 its case 4.
PAPER_FIGURES = {
    "fig02_excitation_response": lambda a, fit, pce: excitation_and_response(a),
    "fig03_parameter_samples": lambda a, fit, pce: parameter_samples(a),
    "fig04_xrms_probability": lambda a, fit, pce: xrms_probability(a),
    "fig05_xrms_pdf": lambda a, fit, pce: xrms_pdf(a),
    "fig06_mean_std_r": lambda a, fit, pce: mean_std_histories(a, "r"),
    "fig07_mean_std_x": lambda a, fit, pce: mean_std_histories(a, "x"),
    "fig08_bands_x": lambda a, fit, pce: mean_sigma_bands(a, "x"),
    "fig09_identified_vs_exact": lambda a, fit, pce: identified_vs_exact(a, fit),
    "fig10_eps_pdf": lambda a, fit, pce: eps_pdf(a),
    "fig11_coefficient_histograms": lambda a, fit, pce: coefficient_histograms(a),
    "fig12_rms_contributions": lambda a, fit, pce: rms_contribution_histograms(a),
    "fig13_restoring_force_surface": lambda a, fit, pce: restoring_force_surface(a, fit),
    "fig14_pce_pdfs": lambda a, fit, pce: pce_pdfs(a, pce),
    "fig15_pce_error_vs_degree": lambda a, fit, pce: pce_error_vs_degree(a, pce),
    "fig16_sobol_case4": lambda a, fit, pce: sobol_indices(pce),
}


#: The figures of the polynomial-chaos section
PCE_FIGURES = ("fig14_pce_pdfs", "fig15_pce_error_vs_degree", "fig16_sobol_case4")


def _paper_stems(study, *, pce_to_come: bool = False) -> list[str]:
    """The study's figures in report order; with ``pce_to_come`` those the study will have
    once its polynomial-chaos section (Sobol indices for case 4 only) has run."""
    stems = list(PAPER_FIGURES)
    if pce_to_come:
        has_sobol = 4 in study.cases
    elif not study.pce:
        return [s for s in stems if s not in PCE_FIGURES]
    else:
        has_sobol = bool(study.pce["sobol"])
    if not has_sobol:
        stems.remove("fig16_sobol_case4")
    return stems


def paper_figures(study) -> dict:
    """Every figure of the study by file stem (matplotlib figures)."""
    data = (study.arrays(), study.reference_fit, study.pce)
    return {stem: PAPER_FIGURES[stem](*data) for stem in _paper_stems(study)}


#: PNG resolution of the report's figures
FIGURE_DPI = 110

#: Seconds each figure takes to draw on its report geometry and encode (2000 samples per
#: case, one warm process on a 2.45 GHz Zen 3 core, best of 3), for sharing the figures out
#: among processes: only their ratios matter, and the output does not depend on them.
FIGURE_COST = {
    "fig02_excitation_response": 0.33,
    "fig03_parameter_samples": 0.70,
    "fig04_xrms_probability": 0.32,
    "fig05_xrms_pdf": 0.11,
    "fig06_mean_std_r": 0.16,
    "fig07_mean_std_x": 0.16,
    "fig08_bands_x": 0.31,
    "fig09_identified_vs_exact": 0.17,
    "fig10_eps_pdf": 0.14,
    "fig11_coefficient_histograms": 0.38,
    "fig12_rms_contributions": 0.61,
    "fig13_restoring_force_surface": 0.32,
    "fig14_pce_pdfs": 0.48,
    "fig15_pce_error_vs_degree": 0.30,
    "fig16_sobol_case4": 0.16,
}


@dataclass(frozen=True)
class PanelGeometry:
    """A report figure's fixed layout, in inches: the margins around its grid of panels and
    the gaps between the panels."""

    left: float
    right: float
    bottom: float
    top: float
    wspace: float = 0.0
    hspace: float = 0.0


#: The report's figures on fixed geometries: matplotlib's constrained layout of the paper
#: study's figures with some room to spare. That layout took a third of a figure's drawing
#: time (two passes over every label); checking a drawn figure is one pass, and the
#: report's figures take about 14 % less CPU. A figure whose labels do not fit there
#: (other data, wider tick labels) is laid out by matplotlib after all.
REPORT_GEOMETRY = {
    "fig02_excitation_response": PanelGeometry(0.80, 0.10, 0.52, 0.30, wspace=0.85, hspace=0.75),
    "fig03_parameter_samples": PanelGeometry(0.80, 0.10, 0.52, 0.30, wspace=0.85, hspace=0.75),
    "fig04_xrms_probability": PanelGeometry(0.85, 0.10, 0.52, 0.30, wspace=0.60),
    "fig05_xrms_pdf": PanelGeometry(0.80, 0.10, 0.52, 0.30),
    "fig06_mean_std_r": PanelGeometry(0.85, 0.10, 0.52, 0.58, hspace=0.15),
    "fig07_mean_std_x": PanelGeometry(0.85, 0.10, 0.52, 0.58, hspace=0.15),
    "fig08_bands_x": PanelGeometry(0.95, 0.10, 0.52, 0.58, hspace=0.38),
    "fig09_identified_vs_exact": PanelGeometry(0.85, 0.10, 0.52, 0.30, hspace=0.15),
    "fig10_eps_pdf": PanelGeometry(0.75, 0.20, 0.52, 0.30),
    "fig11_coefficient_histograms": PanelGeometry(0.32, 0.12, 0.55, 0.30, wspace=0.15, hspace=0.15),
    "fig12_rms_contributions": PanelGeometry(0.32, 0.12, 0.55, 0.30, wspace=0.15, hspace=0.15),
    "fig13_restoring_force_surface": PanelGeometry(1.16, 1.16, 0.06, 0.30),
    "fig14_pce_pdfs": PanelGeometry(0.32, 0.28, 0.52, 0.30, wspace=0.25, hspace=0.52),
    "fig15_pce_error_vs_degree": PanelGeometry(0.80, 0.10, 0.52, 0.30, wspace=0.80),
    "fig16_sobol_case4": PanelGeometry(0.65, 0.10, 0.36, 0.30),
}


def _place_panels(fig, geometry: PanelGeometry) -> bool:
    """Puts the figure's panels on ``geometry`` and turns its layout engine off; False (and
    nothing changed) when some panel is not on a grid of subplots."""
    if any(ax.get_subplotspec() is None for ax in fig.axes):
        return False
    fig.set_layout_engine("none")
    width, height = fig.get_size_inches()
    g = geometry
    for gs in {ax.get_subplotspec().get_topmost_subplotspec().get_gridspec() for ax in fig.axes}:
        nrows, ncols = gs.get_geometry()
        # matplotlib's gaps are fractions of the mean panel size
        panel_w = (width - g.left - g.right - (ncols - 1) * g.wspace) / ncols
        panel_h = (height - g.bottom - g.top - (nrows - 1) * g.hspace) / nrows
        gs.update(
            left=g.left / width,
            right=1 - g.right / width,
            bottom=g.bottom / height,
            top=1 - g.top / height,
            wspace=g.wspace / panel_w,
            hspace=g.hspace / panel_h,
        )
    for ax in fig.axes:
        ax.set_position(ax.get_subplotspec().get_position(fig))
    return True


def _panels_fit(fig, renderer) -> bool:
    """Whether every panel, with its ticks, labels and legend, and every text of the figure
    lies inside the canvas and clear of the others (as drawn with ``renderer``)."""
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes] + [t.get_window_extent(renderer) for t in fig.texts]
    width, height = fig.bbox.width, fig.bbox.height
    if any(b.x0 < 0 or b.y0 < 0 or b.x1 > width or b.y1 > height for b in boxes):
        return False
    return not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])


def _constrained_again(fig) -> None:
    """Hands the panels back to matplotlib's constrained layout."""
    for ax in fig.axes:
        # set_position took the panel out of the layout
        ax.set_in_layout(True)
    fig.set_layout_engine("constrained")


#: What a worker process costs before its first figure (interpreter, numpy, matplotlib),
#: on the same core
WORKER_START_COST = 0.65


#: zlib level of the PNG files: 3 writes files 6 % larger than the default 6 in 60 % of its
#: time (the report's 15 figures: 1.83 MB in 0.35 s against 1.72 MB in 0.56 s)
PNG_COMPRESSION = 3


def _png(fig, geometry: PanelGeometry | None = None) -> bytes:
    """The figure as PNG bytes at FIGURE_DPI, drawn once: the pixels of
    ``fig.savefig(format="png")``, which lays out and draws a figure with a layout engine
    twice (once with drawing disabled). With ``geometry`` the panels are placed there
    instead of by the figure's layout engine, unless they do not fit there
    (:func:`_panels_fit`): matplotlib's constrained layout then places them, and the
    figure is drawn again."""
    import io

    from matplotlib import image
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(FIGURE_DPI)
    placed = geometry is not None and _place_panels(fig, geometry)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    if placed and not _panels_fit(fig, canvas.get_renderer()):
        _constrained_again(fig)
        canvas.draw()
    buf = io.BytesIO()
    image.imsave(
        buf, canvas.buffer_rgba(), format="png", dpi=FIGURE_DPI, pil_kwargs={"compress_level": PNG_COMPRESSION}
    )
    _plt().close(fig)
    return buf.getvalue()


def _render(data, stems) -> dict:
    import matplotlib

    matplotlib.use("Agg", force=True)
    return {stem: _png(PAPER_FIGURES[stem](*data), REPORT_GEOMETRY.get(stem)) for stem in stems}


def _share_out(
    stems: list[str],
    processes: int,
    *,
    own: tuple = (),
    own_start: float = 0.0,
    worker_start: float = WORKER_START_COST,
) -> list[list[str]]:
    """Stems in ``processes`` groups, the costliest first to the least loaded. Group 0 is
    this process, which has ``own_start`` seconds of other work first and draws the ``own``
    stems whatever the loads; the others are workers ``worker_start`` seconds from ready."""
    load = [own_start + sum(FIGURE_COST.get(s, 0.5) for s in own)] + [worker_start] * (processes - 1)
    groups: list[list[str]] = [[s for s in stems if s in own]] + [[] for _ in range(processes - 1)]
    for stem in sorted((s for s in stems if s not in own), key=lambda s: -FIGURE_COST.get(s, 0.5)):
        k = min(range(processes), key=load.__getitem__)
        groups[k].append(stem)
        load[k] += FIGURE_COST.get(stem, 0.5)
    return groups


class FigureWorkers:
    """Fresh interpreters that draw figures (``python -m blh_rs.paper.figures``), started
    ahead so that their start-up (numpy, matplotlib: most of a second) overlaps other work;
    each draws one share for :func:`render_paper_figures`. A context manager: leaving it
    ends the ones still running."""

    def __init__(self, count: int):
        import os
        import subprocess
        import sys

        # one BLAS thread: drawing needs no more, and OpenBLAS's idle threads spin for a
        # while after start-up, on the cores the study is using
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
        self._procs = [
            subprocess.Popen(
                [sys.executable, "-m", __name__],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                env=env,
            )
            for _ in range(max(0, int(count)))
        ]

    def __len__(self) -> int:
        return len(self._procs)

    def draw(self, data, groups: list[list[str]]) -> Callable[[], dict]:
        """Sends each worker its data and group (one each, len(groups) <= len(self)) and
        returns a function that waits for their {stem: PNG bytes}."""
        import pickle
        import threading

        payload = [pickle.dumps((data, g), protocol=pickle.HIGHEST_PROTOCOL) for g in groups]
        replies: list = [None] * len(groups)

        def talk(i: int) -> None:
            # communicate() feeds stdin and drains both pipes together: no pipe fills up
            replies[i] = self._procs[i].communicate(payload[i])

        threads = [threading.Thread(target=talk, args=(i,), daemon=True) for i in range(len(groups))]
        for t in threads:
            t.start()

        def wait() -> dict:
            out = {}
            for i, t in enumerate(threads):
                t.join()
                png, err = replies[i]
                if self._procs[i].returncode != 0:
                    raise RuntimeError(f"a figure process failed: {err.decode(errors='replace')[-2000:]}")
                out.update(pickle.loads(png))
            return out

        return wait

    def close(self) -> None:
        for w in self._procs:
            if w.poll() is None:
                w.kill()
                w.wait()

    def __enter__(self) -> FigureWorkers:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: Seconds (same core as FIGURE_COST) this process spends after the Monte Carlo cases
#: before it draws: the polynomial-chaos section and the report's files (0.45 s), and
#: importing pyplot, which the workers did while the study ran (0.35 s)
PCE_AND_REPORT_COST = 0.8


def start_paper_figures(
    study, workers: FigureWorkers, *, pce_to_come: bool = False, workers_ready: bool = False
) -> Callable[..., dict]:
    """Sends ``workers`` (:class:`FigureWorkers`, at least one) their shares of the study's
    figures now, and returns ``collect(study=None)``, which draws this process's share and
    then collects theirs: {stem: PNG bytes} in report order. Work done between the two
    calls overlaps the workers' drawing; the bytes are the same for any number of workers.

    With ``pce_to_come`` the study is the one of the Monte Carlo cases that
    :func:`~blh_rs.paper.study.paper` hands its ``monte_carlo_done`` callback, before its
    polynomial-chaos section: the workers get figures of the cases only, and
    ``collect(finished_study)`` draws the rest, the chaos figures among them, from the
    finished study. ``workers_ready`` says that the workers have done their start-up
    (they were started long enough ago), which shares more figures out to them.
    """
    stems = _paper_stems(study, pce_to_come=pce_to_come)
    own, own_start = (PCE_FIGURES, PCE_AND_REPORT_COST) if pce_to_come else ((), 0.0)
    worker_start = 0.0 if workers_ready else WORKER_START_COST
    groups = _share_out(stems, len(workers) + 1, own=own, own_start=own_start, worker_start=worker_start)
    sent = [g for g in groups[1:] if g]
    wait = workers.draw((study.arrays(), study.reference_fit, study.pce), sent)
    sent_stems = {s for g in sent for s in g}

    def collect(finished=None) -> dict:
        final = study if finished is None else finished
        final_stems = _paper_stems(final)
        mine = [s for s in final_stems if s not in sent_stems]
        out = _render((final.arrays(), final.reference_fit, final.pce), mine)
        out.update(wait())
        return {stem: out[stem] for stem in final_stems}

    return collect


def render_paper_figures(study, *, processes: int = 1, workers: FigureWorkers | None = None) -> dict:
    """The study's figures as PNG bytes by file stem, in report order.

    With ``processes`` > 1 this process draws a share and ``processes - 1`` fresh
    interpreters (:class:`FigureWorkers`, the data pickled to their standard input) draw
    the rest; ``workers`` passes ones started earlier instead (their number then sets
    ``processes``). Drawing is deterministic, so the bytes are the same for any number of
    processes.
    """
    own = workers is None
    if own:
        workers = FigureWorkers(min(max(1, int(processes)), len(_paper_stems(study))) - 1)
    try:
        return start_paper_figures(study, workers)()
    finally:
        if own:
            workers.close()


def _figure_worker() -> None:
    """A figure process: (data, stems) pickled on stdin, {stem: PNG bytes} pickled to stdout."""
    import os
    import pickle
    import sys

    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot

    data, stems = pickle.load(sys.stdin.buffer)
    pickle.dump(_render(data, stems), sys.stdout.buffer, protocol=pickle.HIGHEST_PROTOCOL)
    sys.stdout.buffer.flush()
    # the reply is complete: skip the interpreter's teardown of numpy and matplotlib (about
    # 0.1 s), which the study's process would wait for
    os._exit(0)


def prediction_bands(prediction, *, fig=None):
    """Predicted against true mean +- sigma bands of x(t), one row per predictor."""
    from ..uq.prediction import PREDICTOR_LABELS

    names = list(prediction.predicted)
    fig, ax = _fig(fig, len(names), 1, (9, 2.4 * len(names)), sharex=True)
    t, truth = prediction.t, prediction.truth
    mt, st = truth.mean(axis=0), truth.std(axis=0, ddof=1)
    for r, name in enumerate(names):
        x = prediction.predicted[name]
        x = x[np.all(np.isfinite(x), axis=1)]
        a = ax[r, 0]
        a.fill_between(t, mt - st, mt + st, color="0.75", label=r"true mean $\pm\,\sigma$")
        a.plot(t, mt, color="k", lw=0.8, label="true mean")
        if x.shape[0]:
            mp = x.mean(axis=0)
            sp = x.std(axis=0, ddof=1) if x.shape[0] > 1 else np.zeros_like(mp)
            a.plot(t, mp, color="C3", lw=1, label="predicted mean")
            a.plot(t, mp + sp, "--", color="C3", lw=0.8, label=r"predicted $\pm\,\sigma$")
            a.plot(t, mp - sp, "--", color="C3", lw=0.8)
        c = prediction.comparisons[name]
        a.set(
            ylabel="x [m]",
            title=f"{PREDICTOR_LABELS[name]}: coverage {c.coverage:.2f}, diverged {c.divergent_fraction:.0%}",
        )
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8, ncol=4, loc="lower center", bbox_to_anchor=(0.5, 1.18), frameon=False)
    ax[-1, 0].set_xlabel("t [s]")
    return fig


def prediction_loops(prediction, *, fig=None):
    """Hysteresis loops r(x) of the first sample under the new load: each per-sample
    predictor's identified model over the true element."""
    from ..uq.prediction import PREDICTOR_LABELS

    names = [k for k in prediction.loops if k != "truth"]
    fig, ax = _fig(fig, 1, max(len(names), 1), (3.6 * max(len(names), 1), 3.4))
    xt, rt = prediction.loops["truth"]
    for c, name in enumerate(names):
        a = ax[0, c]
        a.plot(xt, rt, color="k", lw=1.2, label="true BLH")
        x, r = prediction.loops[name]
        a.plot(x, r, color="C3", lw=0.8, ls="--", label="identified")
        a.set(xlabel="x [m]", ylabel="r [N]", title=PREDICTOR_LABELS[name])
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    return fig


def prediction_coverage(prediction, *, ax=None):
    """Fraction of true samples inside each predictor's 5-95 % band over time."""
    from ..uq.prediction import PREDICTOR_LABELS

    if ax is None:
        _, ax = _plt().subplots(figsize=(9, 3.8), layout="constrained")
    for name, c in prediction.comparisons.items():
        ax.plot(prediction.t, c.coverage_t, lw=1, label=f"{PREDICTOR_LABELS[name]} ({c.coverage:.2f})")
    ax.axhline(0.9, color="k", ls=":", lw=1, label="perfect calibration (0.90)")
    ax.set(xlabel="t [s]", ylabel="coverage of the 5-95 % band", ylim=(-0.02, 1.02))
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax.figure


if __name__ == "__main__":
    _figure_worker()

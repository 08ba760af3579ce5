"""Writing the paper study as files: tables/*.csv, figures/*.png, study.npz, report.md
and a self-contained report.html (figures embedded)."""

from __future__ import annotations

import base64
import csv
import functools
import html
import os
from collections.abc import Callable

import numpy as np

from .._arrays import as_count
from ..exceptions import ArgumentTypeError

__all__ = ["write_report"]


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return str(v)
        a = abs(v)
        return f"{v:.4g}" if (a >= 1e-3 and a < 1e5) or a == 0 else f"{v:.3e}"
    return str(v)


def _write_csv(path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: repr(float(v)) if isinstance(v, (float, np.floating)) else v for k, v in r.items()})


def _matrix_rows(ours, paper) -> list[dict]:
    rows = []
    for i in range(ours.shape[0]):
        for j in range(ours.shape[1]):
            p = paper[i, j] if i < paper.shape[0] and j < paper.shape[1] else float("nan")
            rows.append(dict(i=i, j=j, ours=float(ours[i, j]), paper=float(p), difference=float(ours[i, j] - p)))
    return rows


class _Doc:
    """A document written to Markdown and HTML at once."""

    def __init__(self):
        self.md: list[str] = []
        self.html: list[str] = []

    def h(self, level: int, text: str):
        self.md.append("#" * level + " " + text + "\n")
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def p(self, text: str):
        self.md.append(text + "\n")
        self.html.append(f"<p>{html.escape(text)}</p>")

    def table(self, header: list[str], rows: list[list]):
        cells = [[_fmt(c) for c in r] for r in rows]
        self.md.append("| " + " | ".join(header) + " |")
        self.md.append("|" + "---|" * len(header))
        self.md.extend("| " + " | ".join(r) + " |" for r in cells)
        self.md.append("")
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in cells)
        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        self.html.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")

    def save_figure(self, fig, figdir: str, stem: str, caption: str) -> str:
        """Write a matplotlib figure as figures/<stem>.png, embed it, close it; returns the path."""
        from .figures import _png

        return self.save_png(_png(fig), figdir, stem, caption)

    def save_png(self, png: bytes, figdir: str, stem: str, caption: str) -> str:
        """Write PNG bytes as figures/<stem>.png and embed them; returns the path."""
        fpath = os.path.join(figdir, stem + ".png")
        with open(fpath, "wb") as fh:
            fh.write(png)
        self.figure(f"figures/{stem}.png", png, caption)
        return fpath

    def write(self, path: str, title: str) -> list[str]:
        """Write report.md and a self-contained report.html into ``path``."""
        md, page = os.path.join(path, "report.md"), os.path.join(path, "report.html")
        with open(md, "w") as fh:
            fh.write("\n".join(self.md))
        with open(page, "w") as fh:
            fh.write(
                f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
            )
            fh.write("\n".join(self.html))
            fh.write("</body></html>")
        return [md, page]

    def figure(self, rel_path: str, png: bytes, caption: str):
        self.md.append(f"![{caption}]({rel_path})\n")
        b64 = base64.b64encode(png).decode()
        self.html.append(
            f'<figure><img src="data:image/png;base64,{b64}" alt="{html.escape(caption)}"><figcaption>{html.escape(caption)}</figcaption></figure>'
        )


_CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f0f0f0}img{max-width:100%}figure{margin:1.5em 0}figcaption{color:#555;font-size:0.9em}code{background:#f4f4f4}"""

FIGURE_CAPTIONS = {
    "fig02_excitation_response": "Fig. 2: excitation, reference restoring force, phase plot and hysteresis loop",
    "fig03_parameter_samples": "Fig. 3: sampled parameters: values, histogram with Gaussian of the same moments, normal probability plot",
    "fig04_xrms_probability": "Fig. 4: x_RMS per sample on normal probability paper",
    "fig05_xrms_pdf": "Fig. 5: pdf of x_RMS per case",
    "fig06_mean_std_r": "Fig. 6: ensemble mean and standard deviation of r(t)",
    "fig07_mean_std_x": "Fig. 7: ensemble mean and standard deviation of x(t)",
    "fig08_bands_x": "Fig. 8: mean +- sigma and 5-95 % bands of x(t) per case",
    "fig09_identified_vs_exact": "Fig. 9: exact r(t) and identified rhat(t), reference case",
    "fig10_eps_pdf": "Fig. 10: pdf of the normalized error eps per case",
    "fig11_coefficient_histograms": "Fig. 11: histograms of a10, a01, a30 per case",
    "fig12_rms_contributions": "Fig. 12: histograms of r_RMS and of the RMS contributions of a10, a01, a30, a03",
    "fig13_restoring_force_surface": "Identified restoring-force surface with the data points",
    "fig14_pce_pdfs": "PCE-implied PDFs of a10, a01, a30 (regression, truncated-normal basis) over the Monte Carlo histograms",
    "fig15_pce_error_vs_degree": "Leave-one-out error of the regression PCE against its degree",
    "fig16_sobol_case4": "Sobol indices of case 4 (first order solid, total light)",
}


def write_report(
    study,
    path,
    *,
    figures: bool = True,
    progress: Callable[[str], None] | None = None,
    figure_processes: int | None = None,
    figure_workers=None,
    started_figures: Callable[..., dict] | None = None,
) -> list[str]:
    """Write the report of a :class:`~blh_rs.PaperStudy` into the directory ``path`` (must
    exist): report.md, report.html, tables/*.csv, study.npz and, if asked, figures/*.png.
    ``figure_processes`` renders the figures in that many processes (None: one per core),
    or ``figure_workers`` (:class:`~blh_rs.paper.figures.FigureWorkers` started earlier)
    and this process; the files are the same for any number. ``started_figures`` is the
    ``collect`` of :func:`~blh_rs.paper.figures.start_paper_figures` called earlier (on the
    study of the Monte Carlo cases): it draws the rest from this study. Returns the paths
    written."""
    from .study import PaperStudy

    if not isinstance(study, PaperStudy):
        raise ArgumentTypeError(
            f"invalid study = {study!r:.60}: must be a PaperStudy (from blh_rs.study.paper), got {type(study).__name__}",
            parameter="study",
        )
    figure_processes = (
        os.cpu_count() or 1
        if figure_processes is None
        else as_count("figure_processes", figure_processes, minimum=1, maximum=4096)
    )
    collect_figures = None
    if figures and started_figures is not None:
        collect_figures = functools.partial(started_figures, study)
    elif figures and figure_workers is not None and len(figure_workers):
        from . import figures as plots

        # the workers draw while the tables, the study file and the text are written
        collect_figures = plots.start_paper_figures(study, figure_workers)
    written = []
    tables = os.path.join(path, "tables")
    os.makedirs(tables, exist_ok=True)
    say = progress or (lambda s: None)

    say("tables")
    t1 = study.table1()
    _write_csv(os.path.join(tables, "table1_parameters.csv"), t1)
    t24 = study.tables_2_4()
    for name, stem in (
        ("chebyshev", "table2_chebyshev"),
        ("normalized", "table3_normalized_power"),
        ("physical", "table4_physical_power"),
    ):
        _write_csv(os.path.join(tables, f"{stem}.csv"), _matrix_rows(t24[name]["ours"], t24[name]["paper"]))
    t5 = study.table5()
    _write_csv(os.path.join(tables, "table5_statistics.csv"), t5)
    sens = study.sensitivity
    if sens:
        rows = [
            dict(
                dt=r["dt"],
                duration=r["duration"],
                n_points=r["n_points"],
                eps=r["eps"],
                **{
                    f"C{i}{j}": float(r["chebyshev"][i, j])
                    for i in range(r["chebyshev"].shape[0])
                    for j in range(r["chebyshev"].shape[1])
                },
            )
            for r in sens
        ]
        _write_csv(os.path.join(tables, "sensitivity.csv"), rows)
    written += [os.path.join(tables, f) for f in sorted(os.listdir(tables))]

    say("study file")
    study.save_study_file(os.path.join(path, "study.npz"))
    written.append(os.path.join(path, "study.npz"))

    doc = _Doc()
    o, prov = study.options, study.provenance
    doc.h(1, "blh-rs: the paper study (Masri, Ghanem et al., AIAA J. 44(10), 2006)")
    doc.p(
        f"blh-rs {prov.get('version')} (commit {prov.get('git_commit')}), {prov.get('date')}, {prov.get('platform')}. "
        f"N = {o['n']} samples per case, seed {o['seed']}, record {o['duration']} s at dt = {o['dt']} s, "
        f"Chebyshev orders {o['order'][0]} x {o['order'][1]}, swept sine with the '{o['sweep_phase']}' phase law, "
        f"RK4 with {o['substeps']} substeps per output step and event location. Random numbers: {prov.get('rng')}."
    )
    doc.p(
        "Rerun: blh-rs paper "
        + " ".join(
            [
                f"--n {o['n']}",
                f"--seed {o['seed']}",
                "--cases " + ",".join(map(str, o["cases"])),
                f"--duration {o['duration']}",
                f"--dt {o['dt']}",
                f"--order {o['order'][0]},{o['order'][1]}",
                f"--sweep-phase {o['sweep_phase']}",
            ]
        )
    )
    doc.p(
        "Sweep phase: the 'paper' law phi = w(t) t (frequency times time) is the one that reproduces the published "
        "tables; its instantaneous frequency rises twice as fast as the linear chirp's."
    )

    doc.h(2, "Table 1: sampled parameters (nominal and realized)")
    doc.p(
        "Gaussian, mean = nominal, CV = 0.5, truncated below at 1 % of the mean. The truncated law's exact moments "
        "are beside the sample's; standard errors are Monte Carlo ones."
    )
    doc.table(
        [
            "case",
            "parameter",
            "nominal mean",
            "nominal CV",
            "truncated mean",
            "truncated std",
            "realized mean (se)",
            "realized std (se)",
            "realized CV (se)",
        ],
        [
            [
                r["case"],
                r["parameter"],
                r["nominal_mean"],
                r["nominal_cv"],
                r["truncated_mean"],
                r["truncated_std"],
                f"{_fmt(r['realized_mean'])} ({_fmt(r['se_mean'])})",
                f"{_fmt(r['realized_std'])} ({_fmt(r['se_std'])})",
                f"{_fmt(r['realized_cv'])} ({_fmt(r['se_cv'])})",
            ]
            for r in t1
        ],
    )

    doc.h(2, "Tables 2-4: identified coefficients of the reference case, ours (paper)")
    fit = study.reference_fit
    doc.p(
        f"eps = sqrt(nmse) = {fit.eps:.4f} (paper: {t24['eps']['paper']}); nmse = {fit.nmse:.5f}; "
        f"condition number of the design = {fit.condition:.1f}; rank {fit.rank}. Rows: power of x (T_i(u)), columns: power of v (T_j(w)). "
        "The paper's normalized a'_23 is printed +0.54; converting its own C_ij gives -0.54 (a sign slip)."
    )
    for name, title in (
        ("chebyshev", "Table 2: Chebyshev C_ij"),
        ("normalized", "Table 3: normalized power series a'_ij"),
        ("physical", "Table 4: physical power series a_ij"),
    ):
        ours, paper = t24[name]["ours"], t24[name]["paper"]
        doc.h(3, title)
        doc.table(
            ["i \\ j"] + [str(j) for j in range(ours.shape[1])],
            [
                [i]
                + [
                    f"{_fmt(ours[i, j])} ({_fmt(paper[i, j])})"
                    if i < paper.shape[0] and j < paper.shape[1]
                    else _fmt(ours[i, j])
                    for j in range(ours.shape[1])
                ]
                for i in range(ours.shape[0])
            ],
        )
    if ours.shape == (4, 4):
        dc = np.abs(t24["chebyshev"]["ours"] - t24["chebyshev"]["paper"])
        doc.p(
            f"Largest |C_ij - paper| = {dc.max():.3f}. The paper does not give its sampling step or exact record; "
            "the sensitivity table below shows how much the coefficients move with them."
        )

    doc.h(2, "Table 5: statistics of the identified model per case")
    doc.p(
        "sigma, mu and CV = sigma/mu, each with its Monte Carlo standard error; samples whose status is not ok are excluded and counted."
    )
    doc.table(
        ["case", "quantity", "sigma (se)", "mu (se)", "CV (se)", "n", "excluded"],
        [
            [
                r["case"],
                r["quantity"],
                f"{_fmt(r['sigma'])} ({_fmt(r['se_sigma'])})",
                f"{_fmt(r['mu'])} ({_fmt(r['se_mu'])})",
                f"{_fmt(r['cv'])} ({_fmt(r['se_cv'])})",
                r["n"],
                r["n_excluded"],
            ]
            for r in t5
        ],
    )
    for k, c in study.cases.items():
        bad = int((~c.ensemble.ok).sum())
        if bad:
            msgs = sorted(set(m for m, s in zip(c.ensemble.messages, c.ensemble.status) if s != 0))
            doc.p(f"case {k}: {bad} samples not ok: " + "; ".join(msgs[:5]))

    if sens:
        doc.h(2, "Sensitivity of the reference case to the output step and the record length")
        doc.table(
            ["dt [s]", "duration [s]", "points", "eps", "C00", "C10", "C01", "C20", "C30", "C03"],
            [
                [
                    r["dt"],
                    r["duration"],
                    r["n_points"],
                    r["eps"],
                    *(r["chebyshev"][i, j] for i, j in ((0, 0), (1, 0), (0, 1), (2, 0), (3, 0), (0, 3))),
                ]
                for r in sens
            ],
        )

    if study.pce:
        pr = study.pce
        doc.h(2, "Polynomial chaos (the paper's Eqs. 4-7)")
        doc.p(
            "Germ xi = (p - mu) / sigma with the Gaussian's mean and standard deviation before truncation; the default basis "
            "is the exact orthogonal polynomials of the truncated normal actually sampled (xi >= -1.98), with its Gauss rule. "
            f"Regression PCEs use total degree {pr['degree']}."
        )
        doc.h(3, "NISP on Gauss nodes against Monte Carlo")
        doc.p(
            f"Non-intrusive spectral projection on {pr['nisp_nodes']} truncated-normal Gauss nodes: the engine simulates and "
            "identifies only at the nodes. Monte Carlo values carry their standard errors."
        )
        doc.table(
            ["case", "quantity", "NISP mean", "MC mean (se)", "NISP std", "MC std (se)", "simulations NISP / MC"],
            [
                [
                    r["case"],
                    r["target"],
                    r["nisp_mean"],
                    f"{_fmt(r['mc_mean'])} ({_fmt(r['mc_se_mean'])})",
                    r["nisp_std"],
                    f"{_fmt(r['mc_std'])} ({_fmt(r['mc_se_std'])})",
                    f"{r['nisp_simulations']} / {r['mc_simulations']}",
                ]
                for r in pr["nisp"]
            ],
        )
        if pr["projection"]:
            doc.h(3, "Eq. 5 projection: Hermite against the truncated basis (case 1, a10, degree 3)")
            doc.p(
                "Projection with Monte Carlo samples (Eq. 5 as a sample mean) assumes orthogonality. With the exact basis its "
                "coefficients differ from the least-squares ones only by Monte Carlo noise (large for the higher ones); Hermite "
                "polynomials are only nearly orthogonal under the truncated measure, which adds a bias, visible in c1."
            )
            doc.table(
                ["basis", "c0", "c1", "c2", "c3", "regression c1", "regression c2"],
                [
                    [r["basis"], r["c0"], r["c1"], r["c2"], r["c3"], r["regression_c1"], r["regression_c2"]]
                    for r in pr["projection"]
                ],
            )
        if pr["sobol"]:
            doc.h(3, "Sobol indices, case 4")
            names = next(iter(pr["sobol"].values()))["names"]
            doc.table(
                ["quantity"] + [f"S {n}" for n in names] + [f"T {n}" for n in names],
                [[q] + list(d["first"]) + list(d["total"]) for q, d in pr["sobol"].items()],
            )
        doc.h(3, "Leave-one-out error of the regression PCE against its degree")
        from .constants import PCE_DEGREES

        doc.table(
            ["case", "quantity"] + [f"degree {d}" for d in PCE_DEGREES],
            [[k, q] + list(v) for (k, q), v in pr["loo"].items()],
        )

    if study.model_classes:
        _model_class_section(doc, study)

    if study.noise:
        _noise_section(doc, study)

    if figures:
        import matplotlib

        matplotlib.use("Agg", force=True)
        from . import figures as plots

        figdir = os.path.join(path, "figures")
        os.makedirs(figdir, exist_ok=True)
        doc.h(2, "Figures")
        say("figures")
        if collect_figures is not None:
            pngs = collect_figures()
        else:
            pngs = plots.render_paper_figures(study, processes=figure_processes, workers=figure_workers)
        for stem, png in pngs.items():
            written.append(doc.save_png(png, figdir, stem, FIGURE_CAPTIONS.get(stem, stem)))

    doc.h(2, "Timings")
    doc.table(["stage", "seconds"], [[k, v] for k, v in study.timings.items()])
    return written + doc.write(path, "blh-rs paper study")


def _noise_section(doc, study) -> None:
    """The paper report's section on measurement noise (docs/theory/noise.md)."""
    nz = study.noise
    o = nz["options"]
    doc.h(2, "Identification from noisy measurements")
    doc.p(
        f"Case 1 measured with white noise on the displacement, acceleration and force channels, conditioned as a "
        f"test (v from the noisy displacement), identified, and compared with each sample's clean fit: {o['n']} "
        f"samples, nested {o['nested'][0]} x {o['nested'][1]} noise draws (docs/theory/noise.md). Bias and scatter of "
        "the noisy minus the clean value; noise std and parameter std from the nested design."
    )
    rows = [
        [
            r["model"],
            r["parameter"],
            r["snr_db"],
            r["bias"],
            r["scatter"],
            r["spread"],
            r["noise_std"],
            r["parameter_std"],
        ]
        for r in nz["rows"]
        if r["parameter"] in ("C10", "C01", "C30", "eps")
    ]
    doc.table(["model", "parameter", "SNR [dB]", "bias", "scatter", "clean spread", "noise std", "parameter std"], rows)
    doc.p(
        "Plain against ridge fits of the linear classes, the ridge weight chosen by cross-validation on the noisy "
        "records (Chebyshev: 5 contiguous blocks; Prandtl-Ishlinskii: a forward hold-out, as the stops carry memory). "
        "RMS error of the penalized coefficients against the clean fits: Chebyshev coefficients [N], stop weights [N/m]."
    )
    doc.table(
        ["model", "SNR [dB]", "ridge (CV)", "RMS error, plain", "RMS error, ridge"],
        [[r["model"], r["snr_db"], r["ridge"], r["plain_rms_error"], r["ridge_rms_error"]] for r in nz["ridge"]],
    )


def _model_class_section(doc, study) -> None:
    """The paper report's section on the classes with memory."""
    mc, o = study.model_classes, study.options
    doc.h(2, "Model classes with memory")
    doc.p(
        "The Chebyshev surface has no memory, so it cannot represent hysteresis. The same records identified by the "
        "classes with memory (docs/theory/memory.md): the parametric BLH element (separable least squares over x_y), "
        f"the Prandtl-Ishlinskii law with {o['class_stops']} stops (one grid per case) and, on the first "
        f"{o['class_samples_bouc_wen']} samples of each case, the Bouc-Wen law. eps = sqrt(nmse); censored: BLH fits "
        "whose record never reached yield (x_y is then only a lower bound)."
    )
    ref = mc["reference"]
    doc.table(
        ["reference record", "Chebyshev 3 x 3", "BLH", f"PI ({o['class_stops']} stops)", "Bouc-Wen"],
        [["eps", study.reference_fit.eps, ref["blh"], ref["prandtl_ishlinskii"], ref["bouc_wen"]]],
    )
    rows = []
    for k in sorted(c for c in mc if c != "reference"):
        cheb = study.cases[k].ensemble.eps
        cheb = cheb[np.isfinite(cheb)]
        rows.append([f"case {k}", "Chebyshev", float(np.median(cheb)), float(np.percentile(cheb, 95)), "", cheb.size])
        for cls, label in (("blh", "BLH"), ("prandtl_ishlinskii", "PI"), ("bouc_wen", "Bouc-Wen")):
            e = mc[k][cls]["eps"]
            good = e[np.isfinite(e)]
            censored = f"{np.mean(mc[k][cls]['censored']):.1%}" if cls == "blh" else ""
            med = float(np.median(good)) if good.size else float("nan")
            p95 = float(np.percentile(good, 95)) if good.size else float("nan")
            rows.append([f"case {k}", label, med, p95, censored, good.size])
    doc.table(["case", "class", "eps median", "eps 95 %", "censored", "fits"], rows)


def write_prediction_report(prediction, path, *, figures: bool = True) -> list[str]:
    """report.md, report.html, metrics.csv and prediction.npz of a :func:`blh_rs.predict` run."""
    from ..uq.prediction import PREDICTOR_LABELS, QUANTITIES

    written = []
    rows = []
    for name, c in prediction.comparisons.items():
        row = dict(
            predictor=name,
            mean_error=c.mean_error,
            std_error=c.std_error,
            coverage=c.coverage,
            coverage_survivors=c.coverage_survivors,
            ks_xrms=c.ks_xrms,
            divergent_fraction=c.divergent_fraction,
            true_simulations=c.true_simulations,
            n_predicted=c.n_predicted,
        )
        for q in QUANTITIES:
            m, s = c.quantities.get(q, (float("nan"), float("nan")))
            row[f"{q}_mean_error"], row[f"{q}_std_error"] = m, s
        rows.append(row)
    _write_csv(os.path.join(path, "metrics.csv"), rows)
    arrays = {"t": prediction.t, "truth": prediction.truth}
    for name, x in prediction.predicted.items():
        arrays[f"predicted/{name}"] = x
        arrays[f"divergence_time/{name}"] = prediction.divergence_times[name]
        arrays[f"coverage_t/{name}"] = prediction.comparisons[name].coverage_t
    np.savez_compressed(os.path.join(path, "prediction.npz"), **arrays)
    written += [os.path.join(path, "metrics.csv"), os.path.join(path, "prediction.npz")]

    doc = _Doc()
    o = prediction.options
    doc.h(1, f"blh-rs: predicting the response of {o['case']} under a new load")
    doc.p(
        f"Models identified under {o['identification_load']} (5 s); new load {o['load']}, {o['duration']} s at dt = {o['dt']} s; "
        f"N = {o['n']}, seed {o['seed']}; PCE degree {o['degree']}, {o['nisp_nodes']} NISP nodes; divergence beyond "
        f"{o['divergence_limit']} fitted half-ranges."
    )
    sel = o.get("stop_selection")
    if sel:
        scores = ", ".join(f"K = {k}: {s:.2e}" for k, s in zip(sel["candidates"], sel["holdout_nmse"]))
        doc.p(
            f"Prandtl-Ishlinskii stops: K = {sel['n_stops']}, chosen by hold-out cross-validation (fit on the first 75 % of "
            f"each identification record, median nmse on the rest: {scores}; the smallest K within 10 % of the best)."
        )
    elif o.get("models") and "prandtl_ishlinskii" in o["models"]:
        doc.p(f"Prandtl-Ishlinskii stops: K = {o['n_stops']} (given).")
    doc.h(2, "How far to trust each predictor")
    doc.p(
        "Relative L2 errors of the mean and of sigma(t) against the true BLH ensemble under the new load; coverage is the fraction "
        "of true samples inside the predicted 5-95 % band, averaged over time (0.90 is perfect calibration), with every "
        "diverged model counted as covering nothing (the survivors' coverage is shown beside); KS is the "
        "Kolmogorov-Smirnov distance between the x_RMS distributions; diverged models are counted, never dropped."
    )
    doc.table(
        [
            "predictor",
            "mean error",
            "sigma error",
            "coverage",
            "coverage (survivors)",
            "KS x_RMS",
            "diverged",
            "true simulations",
        ],
        [
            [
                PREDICTOR_LABELS[r["predictor"]],
                r["mean_error"],
                r["std_error"],
                r["coverage"],
                r["coverage_survivors"],
                r["ks_xrms"],
                f"{r['divergent_fraction']:.1%}",
                r["true_simulations"],
            ]
            for r in rows
        ],
    )
    fits = o.get("fits") or {}
    if fits:
        doc.h(2, "Identification of the classes with memory")
        doc.p(
            "Per class, over the identification records: the median and 95th percentile of eps = sqrt(nmse), the fraction "
            "of censored samples (BLH: the record never reached yield, so x_y is only a lower bound; those samples are kept "
            "and counted in every metric above) and the fits that failed."
        )
        doc.table(
            ["class", "eps median", "eps 95 %", "censored", "failed"],
            [
                [PREDICTOR_LABELS[k], f["eps_median"], f["eps_p95"], f"{f['censored_fraction']:.1%}", f["failed"]]
                for k, f in fits.items()
            ],
        )
    quantity_rows = [r for r in rows if np.isfinite(r["peak_x_mean_error"])]
    if quantity_rows:
        doc.h(2, "The quantities engineers read")
        doc.p(
            "Relative errors of the ensemble mean (relative to max(|mean|, sigma) of the truth) and of the standard "
            "deviation of each per-sample quantity: peak |x| (with the turning points between samples), the residual "
            "displacement x(T), the ductility peak |x| / x_y of the sample, and the hysteretic energy (for a surface, the "
            "whole work done on it)."
        )
        doc.table(
            ["predictor"] + [f"{q} {k}" for q in QUANTITIES for k in ("mean", "sigma")],
            [
                [PREDICTOR_LABELS[r["predictor"]]] + [r[f"{q}_{k}_error"] for q in QUANTITIES for k in ("mean", "std")]
                for r in quantity_rows
            ],
        )
    for name, div in prediction.divergence_times.items():
        d = div[np.isfinite(div)]
        if d.size:
            doc.p(
                f"{PREDICTOR_LABELS[name]}: {d.size} models diverged, the first at t = {d.min():.2f} s, median t = {np.median(d):.2f} s."
            )
    g = prediction.galerkin
    if g is not None:
        doc.h(2, "Intrusive Galerkin (Eq. 7) on the identified model")
        if g["status"] != "ok":
            doc.p(
                f"Galerkin: {g['status']}. The coupled system of response modes represents every value of the germ; at the "
                "Gauss nodes in the germ's tails the coefficient PCE extrapolates beyond the identified samples, and a cubic "
                "surface that softens there runs away."
            )
        else:
            cells = [
                [g["mean_error"], g["std_error"], g.get("vs_pce_mean", float("nan")), g.get("vs_pce_std", float("nan"))]
            ]
            doc.table(
                ["mean error vs truth", "sigma error vs truth", "mean vs non-intrusive", "sigma vs non-intrusive"],
                cells,
            )
    if figures:
        import matplotlib

        matplotlib.use("Agg", force=True)

        from . import figures as plots

        figdir = os.path.join(path, "figures")
        os.makedirs(figdir, exist_ok=True)
        doc.h(2, "Figures")
        for stem, fig, cap in (
            ("bands", plots.prediction_bands(prediction), "Predicted against true mean +- sigma of x(t)"),
            ("coverage", plots.prediction_coverage(prediction), "Coverage of the 5-95 % band over time"),
            ("loops", plots.prediction_loops(prediction), "Identified loops over the true loop (first sample)"),
        ):
            written.append(doc.save_figure(fig, figdir, stem, cap))
    return written + doc.write(path, "blh-rs prediction")

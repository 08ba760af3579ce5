"""The ``blh-rs`` command line. ``blh-rs paper`` reproduces the whole study."""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import time

from .exceptions import BlhError, MeasurementFileError, ModelFileError, StudyFileError

MARKER = ".blh-rs-report"


class UsageError(Exception):
    """A user error: one line on stderr, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one clear line, no usage dump
        raise UsageError(message)


def _cases(text: str) -> tuple[int, ...]:
    try:
        cases = tuple(int(c) for c in text.split(",") if c.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"--cases must be a comma-separated list from 1,2,3,4, got {text!r}") from None
    bad = [c for c in cases if c not in (1, 2, 3, 4)]
    if bad or not cases or len(set(cases)) != len(cases):
        raise argparse.ArgumentTypeError(f"--cases must be distinct values from 1,2,3,4, got {text!r}")
    return cases


def _order(text: str) -> tuple[int, int]:
    try:
        parts = [int(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--order must be I or I,J with integers in [0, 10], got {text!r}") from None
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2 or not all(0 <= p <= 10 for p in parts):
        raise argparse.ArgumentTypeError(f"--order must be I or I,J with integers in [0, 10], got {text!r}")
    return parts[0], parts[1]


def _positive_int(name):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 2, got {text!r}") from None
        if v < 2:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 2, got {v}")
        return v

    return parse


def _positive_float(name):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number > 0, got {text!r}") from None
        if not (v > 0 and v < float("inf")):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0, got {text!r}")
        return v

    return parse


def _nonneg_int(name, hi):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer in [0, {hi}], got {text!r}") from None
        if not 0 <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be an integer in [0, {hi}], got {v}")
        return v

    return parse


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(
        prog="blh-rs",
        description="Uncertainty quantification of bilinear hysteretic oscillators (Masri, Ghanem et al., AIAA J. 2006).",
    )
    parser.add_argument("--version", action="version", version=f"blh-rs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    p = sub.add_parser(
        "paper",
        help="reproduce the paper study: tables, figures and report",
        description="Run the reference case and the Monte Carlo cases of the paper (Table 1) under the swept sine, "
        "identify a Chebyshev restoring-force surface per sample, and write report.html, report.md, "
        "figures/*.png, tables/*.csv and study.npz into --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--n", type=_positive_int("--n"), default=2000, help="Monte Carlo samples per case")
    p.add_argument(
        "--seed", type=_nonneg_int("--seed", 2**64 - 1), default=0, help="seed of every random stream (0 .. 2^64-1)"
    )
    p.add_argument(
        "--cases",
        type=_cases,
        default=(1, 2, 3, 4),
        help="comma-separated cases: 1 x_y, 2 k1, 3 k2, 4 all three random",
    )
    p.add_argument("--duration", type=_positive_float("--duration"), default=5.0, help="record length [s]")
    p.add_argument("--dt", type=_positive_float("--dt"), default=0.01, help="output (sampling) step [s]")
    p.add_argument(
        "--order", type=_order, default=(3, 3), help="Chebyshev orders I,J of the fit in x and v (or one I for both)"
    )
    p.add_argument(
        "--sweep-phase",
        choices=("paper", "chirp"),
        default="paper",
        help="phase law of the swept sine: 'paper' phi = w(t) t reproduces the published tables; 'chirp' has a linear instantaneous frequency",
    )
    p.add_argument(
        "--threads",
        type=_nonneg_int("--threads", 4096),
        default=0,
        help="worker threads, and processes drawing the figures (0: all cores); results do not depend on it",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the Monte Carlo blocks on this Dask scheduler (e.g. tcp://host:8786; needs blh-rs[distributed]); same results",
    )
    p.add_argument("--out", default="./blh-paper", help="output directory (written atomically)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (tables, study file and report only)")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the dt / record-length sensitivity table")
    p.add_argument("--no-pce", action="store_true", help="skip the polynomial-chaos section")
    p.add_argument(
        "--model-classes",
        action="store_true",
        help="add the section on the classes with memory (BLH, Prandtl-Ishlinskii, Bouc-Wen identification), "
        "timed as its own stage",
    )
    p.add_argument(
        "--noise-study",
        action="store_true",
        help="add the section on identification from noisy measurements (case 1, 4 SNR levels), timed as its own stage",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars and no closing summary")
    p.add_argument("--force", action="store_true", help="replace --out even if it is not a previous blh-rs report")
    q = sub.add_parser(
        "predict",
        help="predict response bounds under a load the models were not identified with",
        description="Identify every sample of a case under the paper's swept sine, then predict the response under a new "
        "load with four predictors and compare each with the true BLH ensemble under that load: errors of mean and sigma, "
        "coverage of the 5-95 % band, KS distance of x_RMS, divergent models. Writes report.html, report.md, metrics.csv, "
        "prediction.npz and figures/ into --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    q.add_argument(
        "--case", type=int, choices=(1, 2, 3, 4), default=1, help="the paper's case (1 x_y, 2 k1, 3 k2, 4 all three)"
    )
    q.add_argument(
        "--load",
        choices=("quake", "noise", "harmonic", "chirp"),
        default="quake",
        help="new load: Kanai-Tajimi ground motion, band-limited noise, harmonic at w_n, or the linear-chirp sweep",
    )
    q.add_argument(
        "--record",
        default=None,
        help="a recorded ground motion (PEER NGA .AT2 file, in g) as the new load, applied at the base; replaces --load",
    )
    q.add_argument(
        "--scale-pga",
        type=_positive_float("--scale-pga"),
        default=None,
        help="scale the --record to this peak ground acceleration [m/s^2]",
    )
    q.add_argument("--n", type=_positive_int("--n"), default=2000, help="samples")
    q.add_argument(
        "--seed", type=_nonneg_int("--seed", 2**64 - 1), default=0, help="seed of the parameters and of the random load"
    )
    q.add_argument(
        "--duration",
        type=_positive_float("--duration"),
        default=None,
        help="length of the new load's record [s] (default: the --record's, else 20)",
    )
    q.add_argument("--dt", type=_positive_float("--dt"), default=0.01, help="output step [s]")
    q.add_argument(
        "--amplitude",
        type=_positive_float("--amplitude"),
        default=None,
        help="peak ground acceleration [m/s^2] (quake, default 1.0), standard deviation [N] (noise, default 0.3) "
        "or amplitude [N] (harmonic, default 0.6; chirp, default 0.02 k0 as the paper's sweep)",
    )
    q.add_argument(
        "--models",
        default="chebyshev",
        help="comma-separated model classes to compare as predictors: chebyshev (the paper's surface, with its PCE "
        "and mean-model predictors), blh, pi (prandtl_ishlinskii), bouc_wen",
    )
    q.add_argument(
        "--truth",
        choices=("blh", "bouc_wen"),
        default="blh",
        help="the true oscillators: BLH elements, or their BLH-equivalent Bouc-Wen laws (n = 2)",
    )
    q.add_argument(
        "--stops",
        type=_stops,
        default="cv",
        help="stops of the Prandtl-Ishlinskii class on one shared grid, or cv: chosen by hold-out cross-validation",
    )
    q.add_argument("--degree", type=_nonneg_int("--degree", 10), default=3, help="PCE degree of the predictors")
    q.add_argument(
        "--nisp-nodes", type=_nonneg_int("--nisp-nodes", 21), default=6, help="Gauss nodes per germ of the x(t) PCE"
    )
    q.add_argument(
        "--divergence-limit",
        type=_positive_float("--divergence-limit"),
        default=3.0,
        help="a model diverges beyond this many fitted half-ranges",
    )
    q.add_argument("--threads", type=_nonneg_int("--threads", 4096), default=0, help="worker threads (0: all cores)")
    q.add_argument("--out", default="./blh-predict", help="output directory (written atomically)")
    q.add_argument("--no-figures", action="store_true", help="skip the figures")
    q.add_argument("--quiet", action="store_true", help="no closing summary")
    q.add_argument("--force", action="store_true", help="replace --out even if it is not a previous blh-rs report")
    i = sub.add_parser(
        "identify",
        help="identify measured specimens and build their stochastic model",
        description="Read measured tests (CSV with 'name [unit]' headers, or NPZ), condition each into x, v and r, "
        "identify it with a model class, and, with three or more specimens, build the campaign's stochastic model "
        "(Karhunen-Loeve, BCa bootstrap intervals). Writes one model file per specimen (fits/), statistics.json and "
        "report.md into --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    i.add_argument("data", nargs="+", help="measurement files (.csv or .npz)")
    i.add_argument(
        "--model", default="chebyshev", help="model class: chebyshev, blh, pi (prandtl_ishlinskii), bouc_wen"
    )
    i.add_argument("--mass", type=_positive_float("--mass"), default=None, help="the specimens' mass [kg], if known")
    i.add_argument(
        "--method",
        choices=("baseline", "highpass", "frequency", "displacement"),
        default="baseline",
        help="how x and v come from the acceleration (docs/theory/measured.md)",
    )
    i.add_argument("--bootstrap", type=_positive_int("--bootstrap"), default=2000, help="bootstrap resamples")
    i.add_argument("--out", default="./blh-identify", help="output directory (written atomically)")
    i.add_argument("--quiet", action="store_true", help="no closing summary")
    i.add_argument("--force", action="store_true", help="replace --out even if it is not a previous blh-rs report")
    d = sub.add_parser(
        "mdof",
        help="an uncertain shear building: drift envelopes, story identification, prediction",
        description="Simulate an uncertain shear building (the steel-frame preset, docs/theory/chain.md) under a ground "
        "motion, identify every story of every sample from its floor accelerations (Chebyshev surface and BLH "
        "element), and predict the building under a second ground motion from the identified BLH stories. Writes "
        "report.md, mdof.npz and figures/ into --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    d.add_argument("--stories", type=_positive_int("--stories"), default=3, help="number of stories")
    motion = d.add_mutually_exclusive_group()
    motion.add_argument(
        "--record",
        default=None,
        help="a recorded ground motion (.AT2, in g); default: the shipped Northridge record (NGA RSN 953)",
    )
    motion.add_argument(
        "--load",
        choices=("quake",),
        default=None,
        help="quake: a Kanai-Tajimi ground motion (seed --seed, --duration long) instead of a record",
    )
    d.add_argument("--duration", type=_positive_float("--duration"), default=20.0, help="--load quake's length [s]")
    d.add_argument(
        "--scale-pga", type=_positive_float("--scale-pga"), default=8.0, help="peak ground acceleration [m/s^2]"
    )
    d.add_argument("--n", type=_positive_int("--n"), default=100, help="buildings sampled")
    d.add_argument("--cv", type=_positive_float("--cv"), default=0.1, help="CV of every story's k1 and x_y factor")
    d.add_argument("--correlation", type=float, default=0.5, help="correlation of adjacent stories' factors (r^|i-j|)")
    d.add_argument(
        "--seed", type=_nonneg_int("--seed", 2**63 - 1), default=0, help="seed of the parameters and motions"
    )
    d.add_argument("--dt", type=_positive_float("--dt"), default=0.01, help="output step [s]")
    d.add_argument("--out", default="./blh-mdof", help="output directory (written atomically)")
    d.add_argument("--no-figures", action="store_true", help="skip the figures")
    d.add_argument("--quiet", action="store_true", help="no closing summary")
    d.add_argument("--force", action="store_true", help="replace --out even if it is not a previous blh-rs report")
    return parser


def _progress(unit: str):
    """A progress callback (done, total) drawing one bar on stderr."""
    from tqdm import tqdm

    bar = None

    def update(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, unit=unit, leave=True, file=sys.stderr)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return update


def _envelope_rows(drift, ok) -> list:
    import numpy as np

    peak = np.max(np.abs(drift[ok]), axis=2)  # (n_ok, n_stories)
    return [[i + 1, peak[:, i].mean(), *np.percentile(peak[:, i], [5, 95])] for i in range(peak.shape[1])]


def _mdof_motions(args):
    """The first and the second ground motion of ``blh-rs mdof``, with their names: a record
    is predicted under a Kanai-Tajimi motion of its length and PGA, a Kanai-Tajimi motion
    under the shipped record."""
    from . import loads, measurement

    pga = args.scale_pga
    if args.load == "quake":
        first = loads.KanaiTajimi(pga=pga, duration=args.duration + 0.01, seed=args.seed)
        record = measurement.northridge().scaled(pga=pga)
        return (
            (first, f"a Kanai-Tajimi motion (seed {args.seed}, PGA {pga:g} m/s^2)", args.duration),
            (record, f"the record {record.name.strip()} (PGA {pga:g} m/s^2)", record.duration),
        )
    record = measurement.read_at2(args.record) if args.record is not None else measurement.northridge()
    motion = record.scaled(pga=pga)
    second = loads.KanaiTajimi(pga=pga, duration=motion.duration + 0.01, seed=args.seed + 1)
    return (
        (motion, f"the record {record.name.strip() or args.record} (PGA {pga:g} m/s^2)", motion.duration),
        (second, f"a Kanai-Tajimi motion (seed {args.seed + 1}, PGA {pga:g} m/s^2)", motion.duration),
    )


def run_mdof(args) -> int:
    import numpy as np

    from . import chain as ch
    from . import distributions, identification

    if not -1 < args.correlation < 1:
        raise UsageError("--correlation must be in (-1, 1)")
    frame = ch.shear_frame(args.stories)
    (motion, motion_name, duration), (second, second_name, duration2) = _mdof_motions(args)
    ns = args.stories
    rho = args.correlation ** np.abs(np.subtract.outer(np.arange(ns), np.arange(ns)))
    law = distributions.TruncatedNormal(1.0, args.cv, lower=max(0.05, 1 - 4 * args.cv), upper=1 + 4 * args.cv)
    random = {"k1": law, "yield_displacement": law}
    progress = None if args.quiet else _progress("buildings")
    with _atomic_out(args) as tmp:
        if not args.quiet:
            print(f"blh-rs mdof: {ns} stories, {args.n} buildings", file=sys.stderr)
        # the uncertain buildings, the same under both motions
        buildings = dict(random=random, n=args.n, seed=args.seed, correlation=rho, dt=args.dt)
        ens = ch.run_chain_ensemble(
            frame,
            motion,
            **buildings,
            duration=duration,
            identify=True,
            chunk_size=32,
            progress=progress,
        )
        ok = ens.ok
        lines = [f"# Uncertain {ns}-story shear building", ""]
        lines.append(
            f"The steel-frame preset (docs/theory/chain.md) with every story's k1 and x_y scaled by truncated-normal "
            f"factors (CV {args.cv}), adjacent stories correlated at {args.correlation}; {int(ok.sum())} of {args.n} "
            f"buildings simulated under {motion_name}, {ens.substeps} RK4 steps per {args.dt:g} s output step."
        )
        lines += [
            "",
            "## Story drift envelopes (peak |drift| [m])",
            "",
            "| story | mean | 5 % | 95 % |",
            "|---|---|---|---|",
        ]
        lines += [f"| {r[0]} | {r[1]:.4g} | {r[2]:.4g} | {r[3]:.4g} |" for r in _envelope_rows(ens.drift, ok)]
        lines += [
            "",
            "## Identified stories",
            "",
            "Each story identified from the floor absolute accelerations: the Chebyshev surface r_i(d_i, d_i') "
            "(coefficients [N]) and the parametric BLH element. The eps of each story's surface stands beside the eps "
            "of the same law tested alone along the same drift history (`element_fits`, displacement-controlled).",
            "",
            "| story | C10 mean | C10 std | C01 mean | C01 std | eps (surface) median | eps (element alone) median "
            "| BLH k1 mean | BLH x_y mean | x_y censored | eps (BLH) median |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        good = np.flatnonzero(ok)
        alone = np.array(
            [
                [
                    ch.element_fit(
                        ch.BLHParams(*ens.params[k, i]), ens.drift[k, i], ens.drift_velocity[k, i], args.dt
                    ).eps
                    for i in range(ns)
                ]
                for k in good
            ]
        )
        identified = []
        for i in range(ns):
            x, v, r = (np.ascontiguousarray(a[ok, i]) for a in (ens.drift, ens.drift_velocity, ens.story_force))
            blh = identification.identify_batch(x, v, r, model="blh", dt=args.dt)
            identified.append(blh)
            c = ens.coefficients[ok, i]
            p = blh.parameters[blh.ok]
            lines.append(
                f"| {i + 1} | {c[:, 1, 0].mean():.4g} | {c[:, 1, 0].std(ddof=1):.4g} | {c[:, 0, 1].mean():.4g} | "
                f"{c[:, 0, 1].std(ddof=1):.4g} | {np.median(ens.eps[ok, i]):.4f} | {np.median(alone[:, i]):.4f} | "
                f"{p[:, 1].mean():.4g} | {p[:, 0].mean():.4g} | {np.mean(blh.censored[blh.ok]):.0%} | "
                f"{np.median(blh.eps[blh.ok]):.3g} |"
            )
        # prediction: the buildings rebuilt from their identified BLH stories, under a new motion
        both = np.all([f.ok for f in identified], axis=0)
        rows = np.stack([f.parameters for f in identified], axis=1)[both]  # (n_ok, ns, 5): x_y, k1, k2, c1, c2
        pred_params = np.concatenate([np.ones(rows.shape[:2] + (1,)), rows], axis=2)
        true2 = ch.run_chain_ensemble(frame, second, **buildings, duration=duration2, sink="summaries")
        pred2 = ch.run_chain_ensemble(
            frame, second, params=pred_params, duration=duration2, dt=args.dt, sink="summaries"
        )
        peaks_true = true2.peak_drift[true2.ok]
        peaks_pred = pred2.peak_drift[pred2.ok]
        lines += ["", f"## Prediction under {second_name}", ""]
        lines.append(
            "Peak |drift| [m] of the true buildings and of the buildings rebuilt from their identified BLH stories."
        )
        lines += [
            "",
            "| story | true mean | predicted mean | true 5-95 % | predicted 5-95 % |",
            "|---|---|---|---|---|",
        ]
        for i in range(ns):
            tp, pp = np.percentile(peaks_true[:, i], [5, 95]), np.percentile(peaks_pred[:, i], [5, 95])
            lines.append(
                f"| {i + 1} | {peaks_true[:, i].mean():.4g} | {peaks_pred[:, i].mean():.4g} | "
                f"[{tp[0]:.4g}, {tp[1]:.4g}] | [{pp[0]:.4g}, {pp[1]:.4g}] |"
            )
        np.savez_compressed(
            os.path.join(tmp, "mdof.npz"),
            t=ens.t,
            params=ens.params,
            drift=ens.drift,
            status=ens.status,
            coefficients=ens.coefficients,
            eps=ens.eps,
            eps_element_alone=alone,
            peaks_true=peaks_true,
            peaks_predicted=peaks_pred,
        )
        if not args.no_figures:
            import matplotlib

            matplotlib.use("Agg", force=True)
            import matplotlib.pyplot as plt

            os.makedirs(os.path.join(tmp, "figures"))
            first = int(good[0])
            fig, axes = plt.subplots(1, ns, figsize=(3.2 * ns, 3.0), squeeze=False)
            for i, ax in enumerate(axes[0]):
                ax.plot(ens.drift[first, i], ens.story_force[first, i] / 1e3, lw=0.7)
                ax.set(title=f"story {i + 1}", xlabel="drift [m]", ylabel="story force [kN]")
            fig.tight_layout()
            fig.savefig(os.path.join(tmp, "figures", "loops.png"), dpi=110)
            plt.close(fig)
            fig, ax = plt.subplots(figsize=(5, 3.2))
            q5, q95 = np.percentile(np.abs(ens.drift[ok]), [5, 95], axis=0)  # per story and time
            for i in range(ns):
                line = ax.plot(ens.t, np.abs(ens.drift[ok, i]).mean(axis=0), lw=0.8, label=f"story {i + 1}")[0]
                ax.fill_between(ens.t, q5[i], q95[i], color=line.get_color(), alpha=0.2, lw=0)
            ax.set(xlabel="t [s]", ylabel="|drift| [m]: mean, 5-95 %")
            ax.legend()
            fig.tight_layout()
            fig.savefig(os.path.join(tmp, "figures", "drift_envelopes.png"), dpi=110)
            plt.close(fig)
            lines += ["", "![loops](figures/loops.png)", "", "![envelopes](figures/drift_envelopes.png)"]
        with open(os.path.join(tmp, "report.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
    if not args.quiet:
        print(f"wrote {os.path.abspath(args.out)}/", file=sys.stderr)
    return 0


def run_identify(args) -> int:
    import json

    import numpy as np

    from . import identification, measurement
    from .model_file import save_model
    from .uq import campaign

    model = {"pi": "prandtl_ishlinskii"}.get(args.model, args.model)
    if model not in identification.MODEL_CLASSES:
        raise UsageError(f"--model: unknown class {args.model!r}; use {', '.join(identification.MODEL_CLASSES)}, pi")
    tests = []
    for path in args.data:
        reader = measurement.read_npz if path.endswith(".npz") else measurement.read_csv
        tests.append(reader(path, mass=args.mass))
    with _atomic_out(args) as tmp:
        conditioned = [measurement.condition(m, method=args.method) for m in tests]
        fits = []
        os.makedirs(os.path.join(tmp, "fits"))
        for path, c in zip(args.data, conditioned):
            fit = identification.identify(c.x, c.v, c.r, model=model, dt=float(c.t[1] - c.t[0]))
            fits.append(fit)
            stem = os.path.splitext(os.path.basename(path))[0]
            save_model(fit, os.path.join(tmp, "fits", f"{stem}.json"), provenance={"test": path, **c.options})
        stats = {"model": model, "specimens": len(fits), "conditioning": conditioned[0].options}
        stats["per_unit_mass"] = conditioned[0].per_unit_mass
        lines = [
            f"# Identified specimens ({model})",
            "",
            f"{len(fits)} tests, conditioned with {conditioned[0].options}.",
        ]
        if model == "chebyshev" and len(fits) >= 3:
            n = min(c.x.size for c in conditioned)
            batch = identification.identify_batch(
                np.array([c.x[:n] for c in conditioned]),
                np.array([c.v[:n] for c in conditioned]),
                np.array([c.r[:n] for c in conditioned]),
            )
            table = campaign.campaign_statistics(batch, n_resamples=args.bootstrap)
            stats["coefficients"] = table
            kl = campaign.fit_specimen_model(batch)
            stats["kl_modes"] = int(kl.variances.size)
            stats["kl_energy"] = kl.energy
            lines += ["", "| coefficient | mean [90 % BCa] | std [90 % BCa] |", "|---|---|---|"]
            for name, row in table.items():
                m, s = row["mean"], row["std"]
                lines.append(f"| {name} | {m[0]:.4g} [{m[1]:.4g}, {m[2]:.4g}] | {s[0]:.4g} [{s[1]:.4g}, {s[2]:.4g}] |")
            lines += ["", f"Karhunen-Loeve model: {kl.variances.size} modes carry {kl.energy:.1%} of the variance."]
        stats["eps"] = [float(f.eps) for f in fits]
        with open(os.path.join(tmp, "statistics.json"), "w") as fh:
            json.dump(stats, fh, indent=1, default=float)
        with open(os.path.join(tmp, "report.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
    if not args.quiet:
        print(f"wrote {os.path.abspath(args.out)}/: {len(fits)} fits, statistics.json, report.md", file=sys.stderr)
    return 0


def _stops(text: str):
    if text == "cv":
        return text
    return _positive_int("--stops")(text)


def _new_load(args):
    from . import loads

    if args.record is not None:
        from .measurement import read_at2

        acc = read_at2(args.record)
        if args.scale_pga is not None:
            acc = acc.scaled(pga=args.scale_pga)
        args.load = os.path.basename(args.record)
        if args.duration is None:
            args.duration = acc.duration
        return loads.BaseExcitation(acc)
    if args.scale_pga is not None:
        raise UsageError("--scale-pga scales a --record; give the record")
    if args.duration is None:
        args.duration = 20.0
    if args.amplitude is None:
        args.amplitude = {"quake": 1.0, "noise": 0.3, "harmonic": 0.6, "chirp": 0.02 * loads.K0}[args.load]
    if args.load == "quake":
        return loads.BaseExcitation(
            loads.KanaiTajimi(pga=args.amplitude, duration=args.duration + 0.01, seed=args.seed)
        )
    if args.load == "noise":
        return loads.BandLimitedNoise(
            std=args.amplitude,
            omega_low=0.5 * 2 * 3.141592653589793,
            omega_high=2.0 * 2 * 3.141592653589793,
            seed=args.seed,
        )
    if args.load == "harmonic":
        return loads.Harmonic(args.amplitude, 2 * 3.141592653589793)
    return loads.SweptSine(amplitude=args.amplitude, phase="chirp")


def run_predict(args) -> int:
    from . import ensemble
    from .paper import report
    from .uq import prediction

    load = _new_load(args)
    if args.dt > args.duration:
        raise UsageError(
            f"--dt {args.dt} is larger than --duration {args.duration}: the output step cannot exceed the record"
        )
    if args.nisp_nodes < 1:
        raise UsageError("--nisp-nodes must be >= 1")
    classes = [m.strip() for m in args.models.split(",") if m.strip()]
    known = {"chebyshev", "blh", "pi", "prandtl_ishlinskii", "bouc_wen"}
    unknown = [m for m in classes if m not in known]
    if unknown or not classes:
        raise UsageError(
            f"--models: unknown class {unknown[0] if unknown else '(none)'!r}; use {', '.join(sorted(known))}"
        )
    memory = tuple(dict.fromkeys(m for m in classes if m != "chebyshev"))
    predictors = prediction.PREDICTORS if "chebyshev" in classes else ()
    t0 = time.perf_counter()
    with _atomic_out(args) as tmp:
        if not args.quiet:
            print(f"blh-rs predict: case {args.case} under {args.load}", file=sys.stderr)
        pr = prediction.predict(
            ensemble.paper_case(args.case),
            load,
            n=args.n,
            seed=args.seed,
            duration=args.duration,
            dt=args.dt,
            degree=args.degree,
            nisp_nodes=args.nisp_nodes,
            divergence_limit=args.divergence_limit,
            n_threads=args.threads,
            predictors=predictors,
            models=memory,
            n_stops=args.stops,
            truth=args.truth,
        )
        report.write_prediction_report(pr, tmp, figures=not args.no_figures)
    if not args.quiet:
        print(f"wrote {os.path.abspath(args.out)}/ in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        for name, c in pr.comparisons.items():
            print(
                f"  {name:<18} mean error {c.mean_error:6.3f}  sigma error {c.std_error:6.3f}  coverage {c.coverage:5.2f}  "
                f"KS {c.ks_xrms:5.2f}  diverged {c.divergent_fraction:6.1%}  true sims {c.true_simulations}",
                file=sys.stderr,
            )
        for name, f in pr.options.get("fits", {}).items():
            print(
                f"  {name:<18} eps median {f['eps_median']:.4f}  censored {f['censored_fraction']:.1%}  "
                f"failed {f['failed']}",
                file=sys.stderr,
            )
    return 0


@contextlib.contextmanager
def _atomic_out(args):
    """A temporary folder beside ``--out`` that becomes ``--out`` when the block ends, and
    is removed when it does not (an error, Ctrl-C, SIGTERM): no partial output is left."""
    tmp = _prepare_out(args.out, args.force)
    try:
        yield tmp
        _commit(tmp, args.out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _prepare_out(out: str, force: bool) -> str:
    out = os.path.abspath(out)
    if os.path.exists(out):
        if not os.path.isdir(out) or not (force or os.path.exists(os.path.join(out, MARKER))):
            raise UsageError(f"--out {out} exists and is not a previous blh-rs report; use --force to replace it")
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise UsageError(f"--out: the parent directory {parent} does not exist")
    tmp = os.path.join(parent, f".{os.path.basename(out)}.tmp-{os.getpid()}")
    try:
        os.makedirs(tmp)
    except OSError as exc:
        raise UsageError(f"--out: cannot write into {parent} ({exc.strerror})") from None
    return tmp


def _commit(tmp: str, out: str) -> None:
    out = os.path.abspath(out)
    with open(os.path.join(tmp, MARKER), "w") as fh:
        fh.write("written by blh-rs paper\n")
    if os.path.exists(out):
        old = f"{out}.old-{os.getpid()}"
        os.rename(out, old)
        os.rename(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out)


def run_paper(args) -> int:
    from .paper import report
    from .paper import study as study_mod

    if args.dt > args.duration:
        raise UsageError(
            f"--dt {args.dt} is larger than --duration {args.duration}: the output step cannot exceed the record"
        )
    if args.duration / args.dt > 1e7:
        raise UsageError(
            f"--duration / --dt = {args.duration / args.dt:.3g} samples per record is above the limit of 1e7"
        )
    client = None
    if args.scheduler is not None:
        from .scale.cluster import require_dask

        try:
            dd = require_dask()
            client = dd.Client(args.scheduler, timeout="15s")
        except ImportError as e:
            raise UsageError(str(e)) from None
        except (OSError, TimeoutError, ValueError) as e:
            raise UsageError(f"--scheduler {args.scheduler}: cannot connect ({e})") from None
    tmp = _prepare_out(args.out, args.force)
    bars = {}
    t_start = time.perf_counter()
    workers = None
    try:
        if not args.no_figures:
            from .paper.figures import FigureWorkers

            # the figure processes start now, so that their imports overlap the study
            workers = FigureWorkers((args.threads or os.cpu_count() or 1) - 1)
        if args.quiet:
            progress = None
        else:
            from tqdm import tqdm

            def progress(stage, done, total):
                bar = bars.get(stage)
                if bar is None:
                    bar = bars[stage] = tqdm(
                        total=total, desc=f"{stage:>7}", unit="sample", leave=True, file=sys.stderr
                    )
                bar.update(done - bar.n)
                if done >= total:
                    bar.close()

            print("blh-rs paper: simulating and identifying", file=sys.stderr)
        started_figures = None

        def draw_cases_figures(partial) -> None:
            # the workers draw the cases' figures while the chaos section and the report run
            nonlocal started_figures
            from .paper.figures import start_paper_figures

            # the workers were started with the study, seconds ago: they are ready
            started_figures = start_paper_figures(partial, workers, pce_to_come=not args.no_pce, workers_ready=True)

        st = study_mod.paper(
            n=args.n,
            seed=args.seed,
            cases=args.cases,
            duration=args.duration,
            dt=args.dt,
            order=args.order,
            sweep_phase=args.sweep_phase,
            n_threads=args.threads,
            sensitivity=not args.no_sensitivity,
            pce=not args.no_pce,
            model_classes=args.model_classes,
            noise_study=args.noise_study,
            progress=progress,
            client=client,
            monte_carlo_done=draw_cases_figures if workers is not None and len(workers) else None,
        )
        say = None if args.quiet else (lambda s: print(f"writing {s}", file=sys.stderr))
        t0 = time.perf_counter()
        written = report.write_report(
            st, tmp, figures=not args.no_figures, progress=say, figure_workers=workers, started_figures=started_figures
        )
        st.timings["report"] = time.perf_counter() - t0
        _commit(tmp, args.out)
    except BaseException:
        for b in bars.values():
            b.close()
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if workers is not None:
            workers.close()
        if client is not None:
            client.close()
    if not args.quiet:
        out = os.path.abspath(args.out)
        n_fig = sum(1 for w in written if w.endswith(".png"))
        n_tab = sum(1 for w in written if w.endswith(".csv"))
        print(f"\nwrote {out}/", file=sys.stderr)
        print(
            f"  report.html, report.md, study.npz, {n_tab} tables in tables/, {n_fig} figures in figures/",
            file=sys.stderr,
        )
        for k, v in st.timings.items():
            print(f"  {k:<16} {v:7.2f} s", file=sys.stderr)
        print(f"  {'total':<16} {time.perf_counter() - t_start:7.2f} s", file=sys.stderr)
        fit = st.reference_fit
        print(f"  reference case: eps = {fit.eps:.4f} (paper 0.084)", file=sys.stderr)
    return 0


class _Terminated(BaseException):
    """SIGTERM, raised where the process is, so every cleanup on the way out runs."""


def _on_sigterm(signum, frame):
    raise _Terminated


def main(argv=None) -> int:
    import signal

    parser = build_parser()
    # SIGTERM (a job scheduler, `kill`) unwinds like Ctrl-C: no temporary folder stays behind
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if _main_thread() else None
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        if args.command == "paper":
            return run_paper(args)
        if args.command == "predict":
            return run_predict(args)
        if args.command == "identify":
            return run_identify(args)
        if args.command == "mdof":
            return run_mdof(args)
    except UsageError as exc:
        print(f"blh-rs: error: {exc}", file=sys.stderr)
        return 2
    except BlhError as exc:
        # bad arguments and unreadable files are the user's to fix: one line, exit 2
        if isinstance(exc, (ValueError, MeasurementFileError, ModelFileError, StudyFileError)):
            print(f"blh-rs: error: {exc}", file=sys.stderr)
            return 2
        raise
    except KeyboardInterrupt:
        print("blh-rs: interrupted; no output was written", file=sys.stderr)
        return 130
    except _Terminated:
        print("blh-rs: terminated; no output was written", file=sys.stderr)
        return 143
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return 0


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def run() -> None:
    """The ``blh-rs`` command (and ``python -m blh_rs.cli``): :func:`main`, then an exit
    that skips Python's teardown. Every file of the command is written and closed, and its
    worker processes ended, when :func:`main` returns; the teardown of numpy, matplotlib and
    the native threads would add about 0.13 s to every command. An exception that escapes
    :func:`main` exits the usual way, with its traceback."""
    code = main()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()

"""The paper study and the blh-rs command line (small N)."""

import csv
import os
import subprocess
import sys

import blh_rs
import numpy as np
import pytest
from blh_rs import cli, study


@pytest.fixture(scope="module")
def small_study():
    return study.paper(n=200, seed=5, sensitivity=True)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory, small_study):
    out = tmp_path_factory.mktemp("rep") / "out"
    code = cli.main(["paper", "--n", "200", "--seed", "5", "--out", str(out), "--quiet"])
    assert code == 0
    return out


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_report_files_exist_and_figures_are_pngs(report_dir):
    for f in ("report.html", "report.md", "study.npz", cli.MARKER):
        assert (report_dir / f).is_file(), f
    figs = sorted(p.name for p in (report_dir / "figures").iterdir())
    expected = [f"fig{n:02d}" for n in range(2, 17)]
    assert [f[:5] for f in figs] == expected
    from PIL import Image

    for f in figs:
        data = (report_dir / "figures" / f).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        with Image.open(report_dir / "figures" / f) as im:
            assert im.size[0] > 300 and im.size[1] > 200
    html = (report_dir / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(figs) and "<table>" in html


def test_tables_recomputed_from_saved_arrays_with_plain_numpy(report_dir):
    a = blh_rs.load_study(report_dir)
    rows = _csv(report_dir / "tables" / "table5_statistics.csv")
    assert len(rows) == 4 * 8
    for row in rows:
        k, q = int(row["case"]), row["quantity"]
        ok = a[f"case{k}/status"] == 0
        v = a[f"case{k}/{q}"] if q in ("x_rms", "r_rms", "eps") else a[f"case{k}/physical"][:, int(q[1]), int(q[2])]
        v = v[ok]
        assert float(row["mu"]) == pytest.approx(np.mean(v), rel=1e-12)
        assert float(row["sigma"]) == pytest.approx(np.std(v, ddof=1), rel=1e-12)
        assert float(row["cv"]) == pytest.approx(np.std(v, ddof=1) / np.mean(v), rel=1e-12)
        assert float(row["se_mu"]) == pytest.approx(np.std(v, ddof=1) / np.sqrt(len(v)), rel=1e-12)
        assert int(row["n"]) + int(row["n_excluded"]) == 200
    t1 = _csv(report_dir / "tables" / "table1_parameters.csv")
    assert [(int(r["case"]), r["parameter"]) for r in t1] == [
        (1, "yield_displacement"),
        (2, "k1"),
        (3, "k2"),
        (4, "yield_displacement"),
        (4, "k1"),
        (4, "k2"),
    ]
    for r in t1:
        col = a[f"case{r['case']}/params"][:, blh_rs.PARAMETER_NAMES.index(r["parameter"])]
        assert float(r["realized_mean"]) == pytest.approx(col.mean(), rel=1e-12)
        assert float(r["realized_std"]) == pytest.approx(col.std(ddof=1), rel=1e-12)
        assert float(r["truncated_mean"]) / float(r["nominal_mean"]) == pytest.approx(1.029, abs=5e-4)
    t2 = _csv(report_dir / "tables" / "table2_chebyshev.csv")
    c = a["reference/chebyshev"]
    for r in t2:
        assert float(r["ours"]) == c[int(r["i"]), int(r["j"])]
        assert abs(float(r["difference"])) <= 0.03


def test_load_study_round_trips_every_array_exactly(small_study, tmp_path):
    small_study.save_study_file(tmp_path / "s.npz")
    back = blh_rs.load_study(tmp_path / "s.npz")
    arrays = small_study.arrays()
    assert set(back) == set(arrays)
    for k, v in arrays.items():
        np.testing.assert_array_equal(back[k], v, err_msg=k)
        assert back[k].dtype == np.asarray(v).dtype, k
    prov = back.provenance
    assert prov["options"]["seed"] == 5 and prov["rng"] == blh_rs.RNG_ALGORITHM
    assert {"version", "git_commit", "platform", "date"} <= set(prov)


def test_same_seed_same_tables(small_study):
    again = study.paper(n=200, seed=5, sensitivity=False)
    assert again.table5() == small_study.table5()
    assert again.table1() == small_study.table1()
    other = study.paper(n=200, seed=6, sensitivity=False, cases=(1,))
    assert other.table5()[0]["mu"] != small_study.table5()[0]["mu"]


def test_sensitivity_table_covers_steps_and_lengths(small_study):
    s = small_study.sensitivity
    assert {(r["dt"], r["duration"]) for r in s} == {
        (d, L) for d in study.SENSITIVITY_DT for L in study.SENSITIVITY_DURATION
    }
    ref = next(r for r in s if r["dt"] == 0.01 and r["duration"] == 5.0)
    np.testing.assert_array_equal(ref["chebyshev"], small_study.reference_fit.chebyshev)


def test_interrupted_run_leaves_no_output(tmp_path, monkeypatch):
    out = tmp_path / "out"

    def boom(*a, **k):
        raise RuntimeError("stage failed")

    from blh_rs.paper import figures

    # the command line starts the figures early (its workers draw while the files are written)
    monkeypatch.setattr(figures, "start_paper_figures", boom)
    with pytest.raises(RuntimeError, match="stage failed"):
        cli.main(["paper", "--n", "20", "--cases", "1", "--out", str(out), "--quiet", "--no-sensitivity"])
    assert not out.exists()
    assert os.listdir(tmp_path) == []


def test_rerun_replaces_a_previous_report_but_not_other_paths(tmp_path, capsys):
    out = tmp_path / "out"
    base = ["paper", "--n", "20", "--cases", "2", "--quiet", "--no-figures", "--no-sensitivity"]
    args = base + ["--out", str(out)]
    assert cli.main(args) == 0
    first = (out / "study.npz").stat().st_mtime_ns
    assert cli.main(args) == 0
    assert (out / "study.npz").stat().st_mtime_ns >= first
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    assert cli.main(base + ["--out", str(other)]) == 2
    assert "--force" in capsys.readouterr().err and (other / "notes.txt").exists()
    assert cli.main(base + ["--out", str(other), "--force"]) == 0
    assert not (other / "notes.txt").exists() and (other / "report.md").exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["paper", "--cases", "5"], "--cases"),
        (["paper", "--cases", "1,x"], "--cases"),
        (["paper", "--n", "0"], "--n"),
        (["paper", "--n", "-4"], "--n"),
        (["paper", "--dt", "0"], "--dt"),
        (["paper", "--duration", "nan"], "--duration"),
        (["paper", "--order", "3,12"], "--order"),
        (["paper", "--seed", "-1"], "--seed"),
        (["paper", "--sweep-phase", "linear"], "--sweep-phase"),
        (["paper", "--bogus"], "--bogus"),
        (["frobnicate"], "frobnicate"),
        (["paper", "--out", "/proc/blh-no-such/x"], "--out"),
        (["paper", "--dt", "9", "--duration", "5", "--n", "5"], "--dt"),
    ],
)
def test_bad_cli_input_is_one_line_and_exit_2(argv, words, capsys, tmp_path):
    if "--out" not in argv:
        argv = argv + ["--out", str(tmp_path / "o")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("blh-rs: error:") and words in err[0], err
    assert not (tmp_path / "o").exists()


def test_unwritable_directory(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # running as root: make the parent a file instead
            target = tmp_path / "afile"
            target.write_text("x")
            out = target / "out"
        else:
            out = ro / "out"
        assert cli.main(["paper", "--n", "5", "--out", str(out)]) == 2
        assert "--out" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


def test_the_command_exits_without_teardown_but_with_everything_written(tmp_path):
    """``blh-rs`` skips Python's teardown once its command returns: its last line of output,
    its files and its exit code are all there, and an error still exits 2."""
    out = tmp_path / "out"
    argv = ["paper", "--n", "30", "--cases", "1", "--no-sensitivity", "--no-pce", "--no-figures", "--out", str(out)]
    res = subprocess.run([sys.executable, "-m", "blh_rs.cli", *argv], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stderr.rstrip().splitlines()[-1].startswith("  reference case: eps = ")
    assert (out / "report.html").read_text().endswith("</body></html>")
    assert study.load_study(out)["case1/params"].shape == (30, 6)
    bad = subprocess.run([sys.executable, "-m", "blh_rs.cli", "paper", "--n", "-3"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("blh-rs: error:")


def test_console_script_help():
    res = subprocess.run([sys.executable, "-m", "blh_rs.cli", "paper", "--help"], capture_output=True, text=True)
    assert res.returncode == 0
    for opt in (
        "--n",
        "--seed",
        "--cases",
        "--duration",
        "--dt",
        "--order",
        "--sweep-phase",
        "--threads",
        "--out",
        "--no-figures",
        "--quiet",
        "--force",
        "[s]",
        "default",
    ):
        assert opt in res.stdout, opt


def test_blockwise_history_statistics_equal_the_direct_ones():
    st = study.paper(n=300, cases=(3,), block_size=128, percentile_samples=100, sensitivity=False)
    full = blh_rs.run_ensemble(blh_rs.paper_case(3), n=300, sink="records")
    h = st.cases[3].histories
    for q in ("x", "r"):
        np.testing.assert_allclose(h[q]["mean"], full.records[q].mean(axis=0), rtol=1e-12, atol=1e-15)
        sd = full.records[q].std(axis=0, ddof=1)
        np.testing.assert_allclose(h[q]["std"], sd, rtol=1e-9, atol=1e-12 * sd.max())
        np.testing.assert_array_equal(h[q]["p95"], np.percentile(full.records[q][:100], 95, axis=0))
    np.testing.assert_array_equal(st.cases[3].ensemble.physical, full.physical)


def test_model_class_section_is_its_own_stage(tmp_path):
    s = study.paper(n=40, cases=(3,), sensitivity=False, pce=False, model_classes=True, class_samples_bouc_wen=10)
    mc = s.model_classes
    assert mc["reference"]["blh"] < 1e-6 and mc["reference"]["prandtl_ishlinskii"] <= 0.01
    assert max(mc["reference"]["bouc_wen"], mc["reference"]["prandtl_ishlinskii"]) < 0.01 < s.reference_fit.eps
    assert mc[3]["blh"]["eps"].shape == (40,) and mc[3]["bouc_wen"]["eps"].shape == (10,)
    assert np.nanmedian(mc[3]["blh"]["eps"]) < 1e-6
    assert "model classes" in s.timings
    arrays = s.arrays()
    np.testing.assert_array_equal(arrays["classes/case3/prandtl_ishlinskii/eps"], mc[3]["prandtl_ishlinskii"]["eps"])
    blh_rs.write_report(s, str(tmp_path), figures=False)
    text = (tmp_path / "report.md").read_text()
    assert "## Model classes with memory" in text and "| case 3 | BLH |" in text
    with pytest.raises(blh_rs.InvalidArgumentError, match="class_stops"):
        study.paper(n=4, cases=(1,), model_classes=True, class_stops=0)


def test_history_moments_fold_blocks_like_numpy_over_all_rows():
    rng = np.random.default_rng(5)
    h = rng.normal(3.0, 2.0, size=(257, 40)) * np.linspace(1.0, 1e-3, 40)
    ok = rng.random(257) > 0.1
    acc = blh_rs._core.HistoryMoments(40)
    for a in range(0, 257, 64):  # uneven last block
        acc.add(np.ascontiguousarray(h[a : a + 64]), np.ascontiguousarray(ok[a : a + 64]))
    assert acc.count() == ok.sum()
    np.testing.assert_allclose(acc.mean(), h[ok].mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(acc.std(), h[ok].std(axis=0, ddof=1), rtol=1e-12)
    with pytest.raises(blh_rs.InvalidArgumentError, match="histories"):
        acc.add(np.zeros((3, 39)), np.ones(3, dtype=bool))


@pytest.mark.parametrize("command", ["paper", "predict"])
def test_sigterm_unwinds_and_leaves_no_temporary_folder(tmp_path, command):
    import signal
    import time

    out = tmp_path / "out"
    args = {
        "paper": ["paper", "--n", "4000", "--no-figures"],
        "predict": ["predict", "--n", "3000", "--no-figures"],
    }[command]
    proc = subprocess.Popen(
        [sys.executable, "-m", "blh_rs.cli", *args, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".out.tmp-*")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert list(tmp_path.glob(".out.tmp-*")), "the run never started writing"
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated" in err
    assert os.listdir(tmp_path) == []


def test_the_noise_study_is_a_section_of_the_paper_report(tmp_path):
    out = tmp_path / "out"
    argv = ["paper", "--n", "60", "--cases", "1", "--no-figures", "--no-sensitivity", "--no-pce"]
    assert cli.main([*argv, "--noise-study", "--quiet", "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "## Identification from noisy measurements" in text and "ridge (CV)" in text


def test_figures_drawn_in_several_processes_are_the_same_bytes(small_study, report_dir):
    from blh_rs.paper import figures

    one = figures.render_paper_figures(small_study, processes=1)
    three = figures.render_paper_figures(small_study, processes=3)
    assert list(one) == list(three) == figures._paper_stems(small_study)
    assert one == three
    # and the report's files are those bytes (the CLI drew them with one process per core,
    # the workers starting on the cases' figures before the chaos section ran)
    for stem, png in one.items():
        assert (report_dir / "figures" / f"{stem}.png").read_bytes() == png
    # the same start by hand: the study of the cases, handed over before the chaos section
    seen = []
    finished = study.paper(n=200, seed=5, sensitivity=True, monte_carlo_done=seen.append)
    assert len(seen) == 1 and seen[0].pce is None and sorted(seen[0].cases) == [1, 2, 3, 4]
    assert finished.pce is not None and seen[0].options == finished.options
    with figures.FigureWorkers(1) as workers:
        collect = figures.start_paper_figures(seen[0], workers, pce_to_come=True, workers_ready=True)
        assert collect(finished) == one
    with pytest.raises(blh_rs.InvalidArgumentError, match="figure_processes"):
        blh_rs.write_report(small_study, "/nonexistent", figure_processes=0)


def test_a_filled_histogram_draws_the_pixels_of_matplotlibs_bar_histogram():
    """The figures draw their histograms as one outline per panel, for speed; the PNG is
    the one that ax.hist's patch per bin gives."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from blh_rs.paper import figures

    v = np.random.default_rng(3).gamma(2.0, size=500)
    pngs = []
    for draw in (
        lambda ax: ax.hist(v, bins=40, range=(0.1, 6.0), density=True, color="C1", alpha=0.7),
        lambda ax: figures._filled_histogram(ax, v, bins=40, range=(0.1, 6.0), color="C1", alpha=0.7),
    ):
        fig, ax = plt.subplots(figsize=(3, 2), layout="constrained")
        draw(ax)
        pngs.append(figures._png(fig))
    assert pngs[0] == pngs[1]


def test_a_figure_drawn_once_has_the_pixels_of_savefig(small_study):
    """The report draws each figure once on an Agg canvas instead of through savefig (which
    lays out and draws a constrained figure twice): the same pixels at the same size, on
    matplotlib's layout and on the report's fixed geometry."""
    import io

    import matplotlib

    matplotlib.use("Agg", force=True)
    from blh_rs.paper import figures
    from PIL import Image

    data = (small_study.arrays(), small_study.reference_fit, small_study.pce)
    for stem in ("fig03_parameter_samples", "fig08_bands_x", "fig13_restoring_force_surface", "fig14_pce_pdfs"):
        for geometry in (None, figures.REPORT_GEOMETRY[stem]):
            ours = Image.open(io.BytesIO(figures._png(figures.PAPER_FIGURES[stem](*data), geometry)))
            buf = io.BytesIO()
            fig = figures.PAPER_FIGURES[stem](*data)
            if geometry is not None:
                figures._place_panels(fig, geometry)
            fig.savefig(buf, format="png", dpi=figures.FIGURE_DPI)
            matplotlib.pyplot.close(fig)
            theirs = Image.open(buf)
            assert ours.size == theirs.size and ours.info["dpi"] == theirs.info["dpi"]
            assert np.array_equal(np.asarray(ours), np.asarray(theirs)), (stem, geometry)


def _ink_on_border(png: bytes) -> bool:
    """Whether a PNG has anything but the white background on its outermost pixels (where
    something would be cut off)."""
    import io

    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    border = np.concatenate([rgb[0], rgb[-1], rgb[:, 0], rgb[:, -1]])
    return bool((border != 255).any())


@pytest.mark.parametrize(
    "options",
    [dict(n=200, seed=5, sensitivity=True), dict(n=60, seed=1, cases=(4,), sensitivity=False)],
    ids=["four cases", "case 4, n=60"],
)
def test_report_figures_keep_every_label_on_the_canvas_and_apart(options, small_study):
    """The report's figures sit on fixed geometries (matplotlib's layout costs a third of a
    figure's time). Where a panel's ticks, labels or legend would leave the canvas or meet
    another's, the figure is laid out by matplotlib instead: no drawing is ever cut off."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from blh_rs.paper import figures
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    st = small_study if options["n"] == 200 else study.paper(**options)
    data = (st.arrays(), st.reference_fit, st.pce)
    fixed = []
    for stem in figures._paper_stems(st):
        png = figures._png(figures.PAPER_FIGURES[stem](*data), figures.REPORT_GEOMETRY[stem])
        assert not _ink_on_border(png), stem
        fig = figures.PAPER_FIGURES[stem](*data)
        fig.set_dpi(figures.FIGURE_DPI)
        figures._place_panels(fig, figures.REPORT_GEOMETRY[stem])
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        if figures._panels_fit(fig, canvas.get_renderer()):
            fixed.append(stem)
            assert png == figures._png(fig), stem
        matplotlib.pyplot.close(fig)
    if options["n"] == 200:
        # the geometries are made for the paper study's figures: they all fit them
        assert fixed == figures._paper_stems(st)
    else:
        # a single case of 60 samples has tick labels the geometries were not made for
        # (log-axis minor labels, wide ranges) in some figures, and not in others
        assert 0 < len(fixed) < len(figures._paper_stems(st))


def test_a_figure_that_does_not_fit_its_geometry_is_laid_out_by_matplotlib(small_study):
    import matplotlib

    matplotlib.use("Agg", force=True)
    from blh_rs.paper import figures

    data = (small_study.arrays(), small_study.reference_fit, small_study.pce)
    no_margins = figures.PanelGeometry(0.0, 0.0, 0.0, 0.0)
    for stem in ("fig02_excitation_response", "fig12_rms_contributions", "fig15_pce_error_vs_degree"):
        placed = figures.PAPER_FIGURES[stem](*data)
        figures._place_panels(placed, no_margins)
        assert _ink_on_border(figures._png(placed)), stem  # tick labels cut off
        assert not _ink_on_border(figures._png(figures.PAPER_FIGURES[stem](*data), no_margins)), stem
    # a panel off the grid of subplots (an inset) leaves the figure to its layout engine
    with_inset = []
    for _ in range(2):
        fig = figures.PAPER_FIGURES["fig05_xrms_pdf"](*data)
        fig.add_axes((0.6, 0.6, 0.2, 0.2))
        with_inset.append(fig)
    assert figures._png(with_inset[0], no_margins) == figures._png(with_inset[1])


def test_case_stage_includes_its_simulation(monkeypatch):
    """A case's stage time counts its ensembles, which run as the study draws each block."""
    import time

    from blh_rs.paper import study as paper_study

    real = paper_study.run_ensemble

    def slow(*args, **kwargs):
        time.sleep(0.3)
        return real(*args, **kwargs)

    monkeypatch.setattr(paper_study, "run_ensemble", slow)
    s = study.paper(n=20, cases=(1, 2), block_size=10, sensitivity=False, pce=False)
    assert s.timings["case 1"] >= 0.6 and s.timings["case 2"] >= 0.6

"""Measured records: the readers (a real PEER NGA record and malformed files), noise,
conditioning against known kinematics, the mass estimate, and real accelerograms as
loads."""

import math
import warnings

import blh_rs
import numpy as np
import pytest
from blh_rs import BLHParams, Measurement

DATA = __import__("pathlib").Path(__file__).parent / "data"
#: a broad-band force amplitude (x k1) whose tests yield
YIELDING_AMPLITUDE = 0.003
AT2 = DATA.parent.parent / "python" / "blh_rs" / "data" / "RSN953_NORTHR_MUL009.AT2"


def test_the_real_at2_record_reads_with_its_header_and_units():
    acc = blh_rs.read_at2(AT2)
    assert acc.unit == "g" and acc.dt == pytest.approx(0.01) and acc.times.size == 2999
    # FEMA P695 far-field record 1a: PGA 0.416 g (the package's table)
    assert acc.pga / blh_rs.measurement.G == pytest.approx(0.415783, rel=1e-6)
    # the values are in m/s^2 now: the first one of the file times g
    assert acc.values[1] == pytest.approx(2.19954e-05 * 9.80665, rel=1e-6)
    assert "NORTHRIDGE" in acc.name and acc.arias_intensity() > 0


@pytest.mark.parametrize(
    "text, line, words",
    [
        ("a\nb\nc\n", None, ["3 lines"]),
        ("h\nn\nACCELERATION IN CM/S2\nNPTS= 3, DT= 0.01 SEC\n1 2 3\n", 3, ["UNITS OF G"]),
        ("h\nn\nIN UNITS OF G\nNPTS= x\n1 2 3\n", 4, ["NPTS"]),
        ("h\nn\nIN UNITS OF G\nNPTS= 3, DT= 0.01 SEC\n1 2 abc\n", 5, ["'abc'"]),
        ("h\nn\nIN UNITS OF G\nNPTS= 4, DT= 0.01 SEC\n1 2 3\n", None, ["NPTS = 4", "3 values"]),
    ],
)
def test_a_malformed_at2_file_is_refused_naming_the_file_and_line(tmp_path, text, line, words):
    path = tmp_path / "bad.AT2"
    path.write_text(text)
    with pytest.raises(blh_rs.MeasurementFileError) as info:
        blh_rs.read_at2(path)
    err = info.value
    assert str(path) in str(err) and err.path == str(path) and err.line == line
    for w in words:
        assert w in str(err)
    if line is not None:
        assert f"line {line}" in str(err)


def test_a_record_in_g_is_never_taken_for_m_per_s2():
    a = blh_rs.Accelerogram.from_values(0.01, [0.0, 0.5, -0.25, 0.0], unit="g")
    assert a.pga == pytest.approx(0.5 * 9.80665)
    with pytest.raises(blh_rs.InvalidArgumentError, match="unit"):
        blh_rs.Accelerogram.from_values(0.01, [0.0, 0.5], unit="cm/s^2")


def _force_test(load, duration=20.0, dt=0.005, params=None):
    params = params or BLHParams()
    rec = blh_rs.simulate(params, load, duration=duration, dt=dt, options=blh_rs.IntegratorOptions(substeps=4))
    m = Measurement.from_channels(
        t=rec.t, acceleration=(rec.a, "m/s^2"), force=(rec.f, "N"), displacement=(rec.x, "m"), mass=params.mass
    )
    return rec, m


def test_csv_round_trip_and_conditioning_reproduce_the_clean_fit(tmp_path):
    rec, m = _force_test(blh_rs.SweptSine.paper(), duration=10.0, dt=0.005)
    path = tmp_path / "test.csv"
    blh_rs.measurement.write_csv(m, path)
    back = blh_rs.read_csv(path, mass=1.0)
    for name in ("t", "acceleration", "force", "displacement"):
        np.testing.assert_array_equal(getattr(back, name), getattr(m, name))
    clean = blh_rs.identify(rec.x, rec.v, rec.r)
    # the measured displacement wins: x exact, v from a Savitzky-Golay derivative
    c = blh_rs.condition(back, method="displacement")
    assert c.ok and c.options["smoothing_window"] == 11
    fit = blh_rs.identify(c.x, c.v, c.r)
    # the filter's tolerance: the cubic 11-point derivative errs by O(h^4 v^(5)), 2e-4 of v here
    assert np.max(np.abs(c.v - rec.v)) < 2e-4 * np.max(np.abs(rec.v))
    np.testing.assert_allclose(fit.power_series(), clean.power_series(), atol=2e-3 * np.abs(clean.power_series()).max())
    assert abs(fit.eps - clean.eps) < 1e-3


def drift_removal_errors() -> dict:
    """The largest error of x relative to its peak, by method, on a synthetic record (x of
    peak 1 cm at 0.8 Hz over 20 s at 200 Hz) with an accelerometer offset of 2 % of the peak
    acceleration (it would drift x by 0.5 a0 T^2, 40 x its peak), then with white noise of
    1 % of the peak as well (benches/tested_figures.py records these)."""
    t = np.arange(0, 20, 0.005)
    x = 0.01 * np.sin(2 * np.pi * 0.8 * t) * np.sin(np.pi * t / 20) ** 2
    a = np.gradient(np.gradient(x, t), t)
    offset = 0.02 * np.abs(a).max()
    noise = 0.01 * np.abs(a).max() * np.random.default_rng(1).standard_normal(t.size)
    out = {}
    for name, acc in (("offset", a + offset), ("offset_and_noise", a + offset + noise)):
        m = Measurement.from_channels(t=t, acceleration=(acc, "m/s^2"), base_acceleration=(0 * t, "m/s^2"))
        conditioned = {
            "baseline": blh_rs.condition(m, method="baseline"),
            "highpass": blh_rs.condition(m, method="highpass", highpass_hz=0.2),
            "frequency": blh_rs.condition(m, method="frequency", highpass_hz=0.2),
        }
        out[name] = {k: float(np.max(np.abs(c.x - x)) / np.max(np.abs(x))) for k, c in conditioned.items()}
    out["baseline_record"] = conditioned["baseline"]
    return out


def test_drift_removal_recovers_x_from_a_with_offset_and_noise():
    e = drift_removal_errors()
    # the baseline is exact for an offset but integrates white noise into a random walk;
    # filtering handles the noise
    assert e["offset"]["baseline"] < 2e-3, e
    assert e["offset_and_noise"]["highpass"] < 0.04, e
    assert e["offset_and_noise"]["frequency"] < 0.02, e
    assert e["offset_and_noise"]["baseline"] > 10 * e["offset_and_noise"]["highpass"], e
    c = e["baseline_record"]
    assert c.per_unit_mass and "r / m" in c.message
    assert c.options == {"method": "baseline", "baseline_degree": 1, "baseline_tail": 0.25}


def residual_offset_kept() -> dict:
    """A yielding oscillator keeps a residual displacement after a strong pulse: the share of
    it that the baseline correction and a 0.1 Hz high-pass keep at the end of the record."""
    p = BLHParams(yield_displacement=0.005)
    load = blh_rs.SampledForce([0, 1, 1.5, 2, 12], [0, 0, 1.5, 0, 0])
    rec = blh_rs.simulate(p, load, duration=12.0, dt=0.005, options=blh_rs.IntegratorOptions(substeps=4))
    m = Measurement.from_channels(t=rec.t, acceleration=(rec.a, "m/s^2"), force=(rec.f, "N"), mass=1.0)
    base = blh_rs.condition(m, method="baseline")
    hp = blh_rs.condition(m, method="highpass", highpass_hz=0.1)
    residual = float(rec.x[-1])
    return dict(
        residual=residual,
        yield_displacement=p.yield_displacement,
        baseline_kept=float(base.x[-1] / residual),
        highpass_kept=float(hp.x[-1] / residual),
        drift=base.drift,
    )


def test_a_permanent_offset_survives_baseline_removal_and_its_bias_is_stated():
    r = residual_offset_kept()
    assert abs(r["residual"]) > 0.5 * r["yield_displacement"]
    # the baseline keeps 80 % or more of the offset; the high-pass deletes most of it
    assert abs(r["baseline_kept"] - 1) < 0.2, r
    assert abs(r["highpass_kept"]) < 0.5, r
    assert "displacement_removed_at_end" in r["drift"]


def mass_estimates(n_tests: int = 8, amplitude: float = 0.001) -> dict:
    """The mass of n_tests broad-band force tests (1-30 Hz, amplitude x k1), each with 40 dB
    noise on every channel, estimated with a Chebyshev surface: the estimates, their
    standard errors and the largest |x| / x_y reached."""
    p = BLHParams(mass=2.0, k1=2 * blh_rs.K0, k2=0.2 * blh_rs.K0)
    masses, se, reach = [], [], []
    for seed in range(n_tests):
        load = blh_rs.BandLimitedNoise(amplitude * p.k1, 1.0, 30.0, seed=seed)
        rec, m = _force_test(load, duration=20.0, params=p)
        m = blh_rs.add_noise(m, snr_db=40, seed=seed)
        m = Measurement(m.t, m.acceleration, "force", force=m.force, displacement=rec.x, units=m.units)
        est = blh_rs.estimate_mass(m, method="displacement")
        masses.append(est.mass)
        se.append(est.standard_error)
        reach.append(np.max(np.abs(rec.x)) / p.yield_displacement)
    masses, se = np.array(masses), np.array(se)
    return dict(
        true_mass=p.mass,
        masses=masses.tolist(),
        standard_errors=se.tolist(),
        bias=float(masses.mean() / p.mass - 1),
        bias_in_standard_errors=float(abs(masses.mean() - p.mass) / se.mean()),
        max_relative_standard_error=float(np.max(se / masses)),
        max_reach=float(max(reach)),
    )


def test_the_mass_of_a_broad_band_force_test_is_estimated_within_its_standard_error():
    # elastic amplitude (x well below x_y): a surface without memory represents r exactly
    e = mass_estimates()
    assert e["max_reach"] < 1 and e["max_relative_standard_error"] <= 0.02, e
    # the bias (the mean over 8 tests, each at 40 dB on every channel) within 3 SE
    assert e["bias_in_standard_errors"] <= 3, e


def test_a_test_that_yields_biases_the_mass_estimate():
    """A surface has no memory: the estimate of a test past the yield displacement is biased."""
    e = mass_estimates(n_tests=4, amplitude=YIELDING_AMPLITUDE)
    assert e["max_reach"] > 1 and e["bias_in_standard_errors"] > 3, e


def test_noise_is_reproducible_per_channel_at_the_asked_ratio():
    _, m = _force_test(blh_rs.SweptSine.paper(), duration=5.0)
    a, b = blh_rs.add_noise(m, snr_db=20, seed=3), blh_rs.add_noise(m, snr_db=20, seed=3)
    np.testing.assert_array_equal(a.acceleration, b.acceleration)
    assert not np.array_equal(a.acceleration, blh_rs.add_noise(m, snr_db=20, seed=4).acceleration)
    for name in ("acceleration", "force", "displacement"):
        clean, noisy = getattr(m, name), getattr(a, name)
        snr = 10 * math.log10(np.mean(clean**2) / np.mean((noisy - clean) ** 2))
        assert snr == pytest.approx(20, abs=0.5), name
    assert blh_rs.add_noise(m, snr_db=math.inf) is m


def test_a_real_record_drives_a_heavy_structure_with_its_own_mass_and_length():
    acc = blh_rs.read_at2(AT2)
    heavy = BLHParams(mass=1e5, k1=1e5 * blh_rs.K0, k2=1e4 * blh_rs.K0, c1=1e3, c2=1e3)
    light = BLHParams(k1=blh_rs.K0, k2=0.1 * blh_rs.K0, c1=0.01, c2=0.01)
    a = blh_rs.simulate(heavy, blh_rs.BaseExcitation(acc))
    b = blh_rs.simulate(light, blh_rs.BaseExcitation(acc))
    # the default duration is the record's; the response does not depend on the mass scale
    assert a.t[-1] == pytest.approx(acc.duration)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9 * np.abs(b.x).max())
    with pytest.raises(blh_rs.InvalidArgumentError, match="mass 100000"):
        blh_rs.simulate(heavy, blh_rs.BaseExcitation(acc, mass=1.0))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        blh_rs.simulate(heavy, blh_rs.BaseExcitation(acc), duration=5.0)
    assert any("Arias intensity" in str(x.message) for x in w)


def test_a_long_finely_sampled_record_does_not_hit_the_step_limit():
    t = np.arange(0, 300, 0.001)
    acc = blh_rs.Accelerogram(t, 0.5 * np.sin(2 * np.pi * 1.3 * t) * np.exp(-t / 100), unit="m/s^2")
    rec = blh_rs.simulate(load=blh_rs.BaseExcitation(acc), dt=0.01)
    assert rec.t[-1] > 299.98 and rec.ok


def test_npz_reader_refuses_what_it_cannot_read(tmp_path):
    np.savez(tmp_path / "nounits.npz", t=np.arange(10.0), acceleration=np.zeros(10))
    with pytest.raises(blh_rs.MeasurementFileError, match="units"):
        blh_rs.read_npz(tmp_path / "nounits.npz")
    good = tmp_path / "good.npz"
    t = np.arange(20) * 0.01
    np.savez(
        good,
        t=t,
        acceleration=np.sin(t),
        base_acceleration=np.cos(t),
        units='{"acceleration": "g", "base_acceleration": "g"}',
    )
    m = blh_rs.read_npz(good)
    assert m.test == "base" and m.units["acceleration"] == "g"
    np.testing.assert_allclose(m.acceleration, np.sin(t) * 9.80665)


def test_csv_reader_names_the_line_of_a_bad_value(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("t [s],acceleration [g],force [N]\n0,0,0\n0.01,x,0\n")
    with pytest.raises(blh_rs.MeasurementFileError, match="line 3") as info:
        blh_rs.read_csv(path)
    assert info.value.line == 3
    path.write_text("t [s],acceleration,force [N]\n0,0,0\n")
    with pytest.raises(blh_rs.MeasurementFileError, match="name \\[unit\\]"):
        blh_rs.read_csv(path)


def test_predict_runs_under_a_real_record_from_the_command_line(tmp_path, capsys):
    from blh_rs import cli

    out = tmp_path / "out"
    argv = ["predict", "--record", str(AT2), "--scale-pga", "2.0", "--n", "40", "--degree", "1"]
    argv += ["--nisp-nodes", "2", "--no-figures", "--quiet", "--out", str(out)]
    assert cli.main(argv) == 0, capsys.readouterr().err
    z = np.load(out / "prediction.npz")
    # the default duration is the record's (29.98 s at dt = 0.01 s)
    assert z["t"][-1] == pytest.approx(29.98) and np.all(np.isfinite(z["truth"]))


@pytest.mark.parametrize("method", ["baseline", "highpass", "frequency", "displacement"])
def test_a_batch_is_conditioned_exactly_as_its_records_one_by_one(method):
    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=6, seed=2, sink="records")
    ms = [
        blh_rs.add_noise(
            Measurement.from_channels(
                t=ens.t,
                acceleration=(ens.records["a"][i], "m/s^2"),
                force=(ens.f, "N"),
                displacement=(ens.records["x"][i], "m"),
                mass=1.0,
            ),
            snr_db=40,
            seed=i,
        )
        for i in range(6)
    ]
    batch = blh_rs.condition_batch(ms, method=method)
    for i, m in enumerate(ms):
        one = blh_rs.condition(m, method=method)
        np.testing.assert_allclose(batch.x[i], one.x, rtol=0, atol=1e-14 * np.abs(one.x).max())
        np.testing.assert_allclose(batch.v[i], one.v, rtol=0, atol=1e-14 * np.abs(one.v).max())
        np.testing.assert_array_equal(batch.r[i], one.r)
    assert batch.options == one.options and batch.ok.all()


def test_a_sampled_force_from_a_record_is_the_base_excitation():
    acc = blh_rs.northridge().scaled(pga=3.0)
    p = BLHParams(mass=2.0, k1=2 * blh_rs.K0, k2=0.2 * blh_rs.K0)
    a = blh_rs.simulate(p, blh_rs.BaseExcitation(acc))
    b = blh_rs.simulate(p, blh_rs.SampledForce.from_record(acc, mass=2.0))
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12 * np.abs(a.x).max())
    with pytest.raises(blh_rs.InvalidArgumentError, match="Accelerogram"):
        blh_rs.SampledForce.from_record(blh_rs.ZeroLoad(), mass=1.0)


def test_the_prandtl_ishlinskii_ridge_shrinks_the_stop_weights_from_python():
    rec = blh_rs.simulate()
    plain = blh_rs.identify(rec.x, rec.v, rec.r, model="pi", dt=0.01, n_stops=16)
    ridged = blh_rs.identify(rec.x, rec.v, rec.r, model="pi", dt=0.01, n_stops=16, ridge=1.0)
    w = [n for n in plain.parameter_names if n.startswith("w")]
    total = lambda f: sum(f.parameter(n) for n in w)  # noqa: E731
    assert total(ridged) < total(plain) and ridged.nmse >= plain.nmse
    with pytest.raises(blh_rs.InvalidArgumentError, match="ridge"):
        blh_rs.identify(rec.x, rec.v, rec.r, model="blh", dt=0.01, ridge=1.0)

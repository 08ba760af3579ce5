"""Ensembles: reproducibility contract, statuses, GIL release, Ctrl-C, panics."""

import _thread
import threading
import time

import blh_rs
import numpy as np
import pytest
from blh_rs import BLHParams, paper_case, run_ensemble


def _bits(res):
    parts = [res.params, res.chebyshev, res.physical, res.eps, res["x_rms"], res["hysteretic_energy"]]
    return [np.ascontiguousarray(p).view(np.uint64).tobytes() for p in parts]


def test_bit_identical_for_any_thread_count_chunking_and_subrange():
    case = paper_case(4)
    one = run_ensemble(case, n=150, seed=9, n_threads=1)
    two = run_ensemble(case, n=150, seed=9, n_threads=2, chunk_size=7)
    assert _bits(one) == _bits(two)
    a = run_ensemble(case, n=61, seed=9, n_threads=2)
    b = run_ensemble(case, n=89, seed=9, start=61, n_threads=1, chunk_size=1000)
    joined = [
        np.concatenate([x, y])
        for x, y in zip(
            [a.params, a.chebyshev, a.physical, a.eps, a["x_rms"], a["hysteretic_energy"]],
            [b.params, b.chebyshev, b.physical, b.eps, b["x_rms"], b["hysteretic_energy"]],
        )
    ]
    assert [np.ascontiguousarray(p).view(np.uint64).tobytes() for p in joined] == _bits(one)


def test_common_random_numbers_between_case_1_and_case_4():
    c1 = blh_rs.sample_parameters(paper_case(1), 500, seed=3)
    c4 = blh_rs.sample_parameters(paper_case(4), 500, seed=3)
    np.testing.assert_array_equal(c1[:, 1], c4[:, 1])
    assert np.all(c1[:, 2] == BLHParams().k1) and np.std(c4[:, 2]) > 0


def test_realized_moments_of_the_truncated_draws():
    d = blh_rs.TruncatedNormal.paper(0.02)
    mean, std = d.moments()
    assert mean / 0.02 == pytest.approx(1.029, abs=5e-4) and std / 0.02 == pytest.approx(0.470, abs=5e-4)
    xy = blh_rs.sample_parameters(paper_case(1), 20000, seed=1)[:, 1]
    se = std / np.sqrt(len(xy))
    assert abs(xy.mean() - mean) < 4 * se
    assert np.min(xy) >= 0.01 * 0.02


def test_ensemble_sample_equals_single_simulation():
    res = run_ensemble(paper_case(2), n=5, seed=4, sink="records")
    for i in (0, 3):
        p = BLHParams.from_array(res.params[i])
        rec = blh_rs.simulate(p)
        np.testing.assert_array_equal(res.records["x"][i], rec.x)
        fit = blh_rs.identify(rec.x, rec.v, rec.r)
        np.testing.assert_array_equal(res.chebyshev[i], fit.chebyshev)
        np.testing.assert_array_equal(res.physical[i], fit.power_series())


def test_bad_samples_get_a_status_and_never_abort():
    params = np.array([BLHParams().as_tuple()] * 4)
    params[1, 3] = -5.0  # k2 < 0
    params[2, 1] = 1e9  # never yields: linear, still identifiable
    res = run_ensemble(params)
    assert list(res.status) == [0, 1, 0, 0]
    assert "k2" in res.messages[1] and res.messages[0] == "ok"
    assert np.isnan(res["x_rms"][1]) and np.isfinite(res["x_rms"][2])


def test_the_gil_is_released_during_a_long_run():
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=ticker)
    th.start()
    t0 = time.perf_counter()
    run_ensemble(paper_case(4), n=3000, chunk_size=100000, n_threads=1)
    t1 = time.perf_counter()
    stop.set()
    th.join()
    during = [t for t in ticks if t0 < t < t1]
    # the ticker only runs if the single detached chunk released the GIL
    assert len(during) >= 10, (len(during), t1 - t0)


def test_keyboard_interrupt_stops_a_run(default_sigint):
    timer = threading.Timer(0.2, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_ensemble(paper_case(4), n=10**6, chunk_size=64, fit=True)
    # responsiveness, required by the robustness issue: a 10^6-sample run stops at once
    latency = time.perf_counter() - t0 - 0.2
    assert latency < 5.0, latency
    timer.cancel()


def test_progress_callback_sees_every_chunk():
    seen = []
    run_ensemble(paper_case(1), n=50, chunk_size=20, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(20, 50), (40, 50), (50, 50)]


def test_a_panic_in_a_worker_is_an_internal_error_and_the_interpreter_goes_on():
    with pytest.raises(blh_rs.InternalError, match="sample 3"):
        run_ensemble(paper_case(1), n=8, n_threads=2, _test_panic_at=3)
    assert run_ensemble(paper_case(1), n=4).ok.all()


def test_fit_input_records_are_the_same_histories():
    """record_arrays="fit_inputs" keeps x, v, r: the same bits as the full records, the same fits."""
    load = blh_rs.SweptSine.paper("paper")
    full = blh_rs.run_ensemble(blh_rs.paper_case(4), load, n=12, sink="records")
    light = blh_rs.run_ensemble(blh_rs.paper_case(4), load, n=12, sink="records", record_arrays="fit_inputs")
    assert sorted(light.records) == ["r", "v", "x"]
    for k in ("x", "v", "r"):
        np.testing.assert_array_equal(light.records[k], full.records[k])
    np.testing.assert_array_equal(light.physical, full.physical)
    np.testing.assert_array_equal(light.eps, full.eps)
    with pytest.raises(blh_rs.InvalidArgumentError, match="record_arrays"):
        blh_rs.run_ensemble(blh_rs.paper_case(4), load, n=2, sink="records", record_arrays="x")

"""Robustness: property tests, fork safety, interrupts, memory."""

import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time

import blh_rs
import numpy as np
import pytest
from blh_rs import BLHParams, Harmonic, SweptSine, identify, simulate
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

K0 = blh_rs.K0

params = st.builds(
    lambda m, xy, k1, k2f, c1, c2: BLHParams(mass=m, yield_displacement=xy, k1=k1, k2=k2f * k1, c1=c1, c2=c2),
    st.floats(0.1, 10),
    st.floats(1e-3, 0.1),
    st.floats(1.0, 200.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 2.0),
    st.floats(0.0, 2.0),
)
loads = st.one_of(
    st.builds(Harmonic, st.floats(0, 20), st.floats(0.2, 20), st.floats(-3, 3)),
    st.builds(
        lambda a, w0, w1, ts, ph: SweptSine(a, w0, w1, ts, ph),
        st.floats(0, 20),
        st.floats(0.2, 10),
        st.floats(0.2, 15),
        st.floats(1, 20),
        st.sampled_from(["chirp", "paper"]),
    ),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params, loads)
def test_hysteretic_force_bounded_and_dissipation_never_decreases(p, load):
    rec = simulate(p, load, duration=3.0)
    c = np.where(rec.regime == 0, p.c1, p.c2)
    dev = rec.r - p.k2 * rec.x - c * rec.v
    bound = (p.k1 - p.k2) * p.yield_displacement
    assert np.all(np.abs(dev) <= bound * (1 + 1e-10) + 1e-12 * np.abs(rec.r))
    e = rec.hysteretic_energy
    assert np.all(np.diff(e) >= -1e-12 * abs(e[-1]) - 1e-300)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 10**6),
    st.integers(40, 300),
    st.floats(1e-3, 1e3) | st.floats(-1e3, -1e-3),
    st.integers(0, 4),
    st.integers(0, 4),
)
def test_fit_invariant_to_order_and_linear_in_r(seed, n, s, ox, ov):
    rng = np.random.default_rng(seed)
    x, v = 0.05 * rng.uniform(-1, 1, n), 0.3 * rng.uniform(-1, 1, n)
    r = 40 * x + 3 * v + 900 * x**3 + rng.normal(size=n)
    fit = identify(x, v, r, order=(ox, ov))
    if fit.condition > 1e8:
        return
    tol = 1e3 * fit.condition * np.finfo(float).eps * np.max(np.abs(fit.coefficients))
    perm = rng.permutation(n)
    fp = identify(x[perm], v[perm], r[perm], order=(ox, ov))
    assert np.max(np.abs(fp.coefficients - fit.coefficients)) <= tol
    fs = identify(x, v, s * r, order=(ox, ov))
    assert np.max(np.abs(fs.coefficients - s * fit.coefficients)) <= tol * abs(s)


def test_edge_cases_give_correct_answers():
    lin = simulate(BLHParams(yield_displacement=1e9))
    assert len(lin.events) == 0 and np.all(lin.regime == 0)
    tiny = simulate(BLHParams(yield_displacement=1e-9))
    assert tiny.summary.n_yield_events >= 1 and abs(tiny.summary.energy_residual) <= 1e-7 * tiny.summary.input_work
    # k2 > k1: accepted, active element, the energy balance still closes
    act = simulate(BLHParams(k2=1.5 * K0))
    assert act.summary.hysteretic_energy < 0
    # held at exactly the yield force: v = a = 0 at the yield surface, no chatter
    p = BLHParams(c1=5.0, c2=5.0)
    held = simulate(p, blh_rs.SampledForce([0, 20, 40], [0, p.yield_force, p.yield_force]), duration=40.0)
    assert held.summary.n_events <= 4 and abs(held.r[-1] - p.yield_force) <= 1e-6 * p.yield_force


def _child_runs_an_ensemble(q):
    res = blh_rs.run_ensemble(blh_rs.paper_case(1), n=64, n_threads=2)
    q.put(float(res["x_rms"].sum()))


def test_fork_after_parallel_use_does_not_deadlock():
    expected = float(blh_rs.run_ensemble(blh_rs.paper_case(1), n=64, n_threads=2)["x_rms"].sum())
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    proc = ctx.Process(target=_child_runs_an_ensemble, args=(q,))
    proc.start()
    proc.join(60)
    alive = proc.is_alive()
    if alive:
        proc.kill()
    assert not alive, "forked child deadlocked"
    assert proc.exitcode == 0 and q.get(timeout=5) == expected


def test_sigint_ends_the_cli_quickly_and_leaves_no_output(tmp_path, default_sigint):
    out = tmp_path / "out"
    # with Python's handler installed here, the child starts with the default disposition
    # (an ignored SIGINT would be inherited across exec, and Python installs no handler then)
    proc = subprocess.Popen(
        [sys.executable, "-m", "blh_rs.cli", "paper", "--n", "400000", "--no-figures", "--quiet", "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(2.0)  # well inside a run of a minute or more
    assert proc.poll() is None
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    waited = time.perf_counter() - t0
    assert waited < 5.0, waited
    assert proc.returncode == 130 and "interrupted" in err
    assert not out.exists() and os.listdir(tmp_path) == []


def _rss_mb():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs /proc (Linux) to read the resident set size")
def test_repeated_calls_do_not_leak():
    p, load = BLHParams(), SweptSine.paper()
    for _ in range(200):  # warm-up: allocator pools, caches
        rec = simulate(p, load)
        identify(rec.x, rec.v, rec.r)
    before = _rss_mb()
    for _ in range(10_000):
        rec = simulate(p, load)
        identify(rec.x, rec.v, rec.r)
    grown = _rss_mb() - before
    assert grown < 10.0, f"resident memory grew by {grown:.1f} MB"

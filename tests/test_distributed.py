"""Streaming accumulators and the Dask backend: bit-identical to the local run
for several block sizes and task groupings, also when a worker process is killed
mid-run; statistics checked against the per-sample arrays; zarr summaries."""

import os
import signal
import sys

import numpy as np
import pytest
from blh_rs import accumulate_ensemble, paper_case, run_ensemble

N = 600


@pytest.fixture(scope="module")
def local_reference():
    return {bs: accumulate_ensemble(paper_case(4), n=N, block_size=bs, seed=3) for bs in (97, 250)}


def test_threads_do_not_change_the_bits(local_reference):
    one = accumulate_ensemble(paper_case(4), n=N, block_size=97, seed=3, n_threads=1)
    assert one.equal_bits(local_reference[97])


def test_statistics_match_the_per_sample_arrays(local_reference):
    acc = local_reference[250]
    e = run_ensemble(paper_case(4), n=N, seed=3, sink="records")
    assert acc.n_samples == N and acc.n_ok == int(e.ok.sum())
    a10 = e.physical[:, 1, 0]
    s = acc.scalar("a10")
    assert abs(s["mean"] - a10.mean()) < 1e-12 * abs(a10.mean())
    assert abs(s["std"] - a10.std(ddof=1)) < 1e-10 * a10.std()
    assert s["min"] == a10.min() and s["max"] == a10.max()
    x = e.records["x"]
    np.testing.assert_allclose(acc.x_mean, x.mean(axis=0), rtol=0, atol=1e-13 * np.abs(x).max())
    np.testing.assert_allclose(acc.x_std[1:], x.std(axis=0, ddof=1)[1:], rtol=1e-10)
    # sketch quantiles: within alpha of the exact order statistic at floor(q (n - 1))
    for i, q in enumerate(acc.quantiles):
        exact = np.quantile(a10, q, method="lower")
        assert abs(s[f"q{q:g}"] - exact) <= acc.alpha * abs(exact) * (1 + 1e-12)
        exact_x = np.quantile(x[:, 1:], q, axis=0, method="lower")
        assert np.all(np.abs(acc.x_quantiles[i, 1:] - exact_x) <= acc.alpha * np.abs(exact_x) * (1 + 1e-12) + 1e-12)


def test_summaries_stream_to_zarr(tmp_path, local_reference):
    zarr = pytest.importorskip("zarr", reason="zarr is in the test extras")
    path = tmp_path / "summaries.zarr"
    acc = accumulate_ensemble(paper_case(4), n=N, block_size=97, seed=3, summaries_path=path)
    assert acc.equal_bits(local_reference[97])
    g = zarr.open_group(str(path), mode="r")
    names = list(g.attrs["scalar_names"])
    e = run_ensemble(paper_case(4), n=N, seed=3)
    np.testing.assert_array_equal(g["scalars"][:, names.index("x_rms")], e.summaries["x_rms"])
    np.testing.assert_array_equal(g["scalars"][:, names.index("a10")], e.physical[:, 1, 0])
    np.testing.assert_array_equal(g["params"][:], e.params)
    np.testing.assert_array_equal(g["status"][:], e.status)


def test_missing_dask_says_what_to_install(monkeypatch):
    from blh_rs import distributed

    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(ImportError, match=r"pip install 'blh-rs\[distributed\]'"):
        distributed.require_dask()


@pytest.fixture(scope="module")
def client():
    dd = pytest.importorskip("dask.distributed", reason="dask[distributed] is in the test extras")
    cluster = dd.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    )
    c = dd.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.mark.parametrize("block_size, blocks_per_task", [(97, 1), (97, 3), (250, 1)])
def test_cluster_matches_the_local_run(client, local_reference, block_size, blocks_per_task):
    seen = []
    acc = accumulate_ensemble(
        paper_case(4),
        n=N,
        block_size=block_size,
        seed=3,
        client=client,
        blocks_per_task=blocks_per_task,
        progress=lambda done, total: seen.append(done),
    )
    assert acc.equal_bits(local_reference[block_size])
    assert seen[-1] == N and seen == sorted(seen)


def test_killed_worker_is_recomputed_with_identical_results(client):
    n, block = 3000, 50
    local = accumulate_ensemble(paper_case(4), n=n, block_size=block, seed=11)
    pids = client.run(os.getpid)
    killed = []

    def kill_one(done, total):
        if not killed and done >= 2 * block:
            pid = next(iter(pids.values()))
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    acc = accumulate_ensemble(paper_case(4), n=n, block_size=block, seed=11, client=client, progress=kill_one)
    assert killed, "the run finished before a worker could be killed"
    assert acc.equal_bits(local)
    client.wait_for_workers(2, timeout=60)
    assert killed[0] not in client.run(os.getpid).values(), "the killed worker process was replaced"


def test_paper_study_on_the_cluster_is_the_local_study(client):
    from blh_rs import study

    kw = dict(n=300, cases=(1, 4), block_size=128, sensitivity=False, pce=False)
    local = study.paper(**kw).arrays()
    dist = study.paper(**kw, client=client).arrays()
    assert local.keys() == dist.keys()
    for name in local:
        a, b = np.asarray(local[name]), np.asarray(dist[name])
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), name


def test_interrupt_cancels_the_outstanding_futures(client):
    """KeyboardInterrupt (what Ctrl-C raises) during a distributed run propagates, its tasks
    are cancelled (none is left running) and the cluster stays usable."""
    import time

    def interrupt(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        accumulate_ensemble(paper_case(4), n=4000, block_size=50, seed=1, client=client, progress=interrupt)
    deadline = time.time() + 30
    while time.time() < deadline and any(client.processing().values()):
        time.sleep(0.1)
    assert not any(client.processing().values()), "tasks are still running after the interrupt"
    assert client.run(lambda: 1)  # the cluster is still usable


def test_cli_paper_on_a_scheduler_matches_the_local_run(client, tmp_path):
    import subprocess

    common = ["paper", "--n", "120", "--cases", "1,4", "--no-figures", "--no-pce", "--no-sensitivity", "--quiet"]

    def run(*extra):
        return subprocess.run(
            [sys.executable, "-m", "blh_rs.cli", *common, *extra], capture_output=True, text=True, timeout=300
        )

    local = run("--out", str(tmp_path / "local"))
    dist = run("--out", str(tmp_path / "dist"), "--scheduler", client.scheduler.address)
    assert local.returncode == 0 and dist.returncode == 0, dist.stderr
    for table in sorted((tmp_path / "local" / "tables").glob("*.csv")):
        assert table.read_text() == (tmp_path / "dist" / "tables" / table.name).read_text(), table.name
    a, b = np.load(tmp_path / "local" / "study.npz"), np.load(tmp_path / "dist" / "study.npz")
    for k in a.files:
        if a[k].dtype.kind in "fiub":
            assert a[k].tobytes() == b[k].tobytes(), k


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(alpha=0.7), "alpha"),
        (dict(alpha=0.0), "alpha"),
        (dict(min_value=-1.0), "min_value"),
        (dict(quantiles=[0.5, 1.5]), "quantiles"),
        (dict(block_size=0), "block_size"),
        (dict(blocks_per_task=0), "blocks_per_task"),
        (dict(client=object()), "client"),
        (dict(n=0), "n"),
    ],
)
def test_bad_accumulator_input_names_the_argument(kwargs, words):
    from blh_rs import InvalidArgumentError

    args = dict(n=10) | kwargs
    with pytest.raises(InvalidArgumentError, match=words):
        accumulate_ensemble(paper_case(1), **args)

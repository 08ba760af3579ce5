"""A 10^6-sample accumulator-only ensemble of the reference case (paper case 4, with fits),
locally (with and without the x(t) quantile sketches) and on a 2-worker LocalCluster: wall
time, peak memory, and equality of the bits.

Run:  python benches/scale_million.py [--n 1000000] [--block-size 10000]
Peak memory is VmHWM of this process (the client) and of each worker process. Writes
docs/results/scale_million.json.
"""

import argparse
import os
import time

import blh_rs
from provenance import write_results


def vm_hwm_mb(pid="self"):
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM")) / 1024


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--block-size", type=int, default=10_000)
    ap.add_argument("--skip-cluster", action="store_true")
    args = ap.parse_args()
    t0 = time.perf_counter()
    local = blh_rs.accumulate_ensemble(blh_rs.paper_case(4), n=args.n, block_size=args.block_size)
    t_local = time.perf_counter() - t0
    print(
        f"local, {os.cpu_count()} threads: n = {local.n_samples}, {t_local:.1f} s, peak RSS {vm_hwm_mb():.0f} MB; "
        f"a10 mean {local.scalar('a10')['mean']:.4f} std {local.scalar('a10')['std']:.4f}; x_rms median {local.scalar('x_rms')['q0.5']:.5f}"
    )
    out = dict(n=args.n, block_size=args.block_size, local=dict(seconds=t_local, peak_mb=vm_hwm_mb()))
    t0 = time.perf_counter()
    blh_rs.accumulate_ensemble(blh_rs.paper_case(4), n=args.n, block_size=args.block_size, history_bands=False)
    out["local_no_bands"] = dict(seconds=time.perf_counter() - t0)
    print(f"local, history_bands=False: {out['local_no_bands']['seconds']:.1f} s")
    if args.skip_cluster:
        write_results("scale_million", out)
        return
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        ) as cluster,
        Client(cluster) as client,
    ):
        client.run(lambda: None)
        t0 = time.perf_counter()
        dist = blh_rs.accumulate_ensemble(blh_rs.paper_case(4), n=args.n, block_size=args.block_size, client=client)
        t_dist = time.perf_counter() - t0
        worker_hwm = client.run(lambda: vm_hwm_mb())
    print(
        f"2-worker LocalCluster: {t_dist:.1f} s, worker peak RSS {', '.join(f'{v:.0f}' for v in worker_hwm.values())} MB; "
        f"bit-identical to local: {dist.equal_bits(local)}"
    )
    out["cluster"] = dict(seconds=t_dist, worker_peak_mb=sorted(worker_hwm.values()), equal_bits=dist.equal_bits(local))
    write_results("scale_million", out)


if __name__ == "__main__":
    main()

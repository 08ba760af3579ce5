"""
A million samples on a Dask cluster
===================================

Streaming statistics: samples go in fixed blocks, each reduced in the Rust core to a
mergeable accumulator (moments and quantile sketches), merged in a fixed tree, so the
result has the same bits on any number of workers. Here a local cluster of two worker
processes; point ``Client`` at a scheduler to use a real one.
"""

# %%
import blh_rs
import matplotlib.pyplot as plt
from _quick import size
from dask.distributed import Client, LocalCluster

n = size(10**6, 20_000)
with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
    with Client(cluster) as client:
        acc = blh_rs.accumulate_ensemble(blh_rs.paper_case(4), n=n, block_size=10_000, client=client)
print(f"{n} samples: a10 mean {acc.scalar('a10')['mean']:.3f} N/m")

# %%
# The 5, 50 and 95 % quantiles of x(t) over the ensemble, from the sketches.
fig, ax = plt.subplots(figsize=(6, 3.5))
for q, label in zip(acc.x_quantiles, ("5 %", "50 %", "95 %")):
    ax.plot(acc.t, q, lw=0.8, label=label)
ax.set(xlabel="t [s]", ylabel="x [m]")
ax.legend()

"""
Your own uncertain case
=======================

Any parameter of the oscillator can be random, with any of the package's distributions:
here the yield displacement and the post-yield stiffness, each a truncated normal, on a
heavier oscillator. The ensemble runs in parallel in the Rust core; the same seed gives
the same bits on any number of threads.
"""

# %%
import blh_rs
import matplotlib.pyplot as plt
from _quick import size

base = blh_rs.BLHParams(mass=2.0, k1=2 * blh_rs.K0, k2=0.2 * blh_rs.K0, c1=0.1, c2=0.1)
case = blh_rs.EnsembleCase(
    random={
        "yield_displacement": blh_rs.TruncatedNormal(0.02, 0.004, lower=0.01, upper=0.03),
        "k2": blh_rs.TruncatedNormal(0.2 * blh_rs.K0, 0.05 * blh_rs.K0, lower=0.0, upper=0.5 * blh_rs.K0),
    },
    base=base,
    name="heavier, uncertain yield",
)
res = blh_rs.run_ensemble(case, blh_rs.SweptSine.paper(), n=size(2000, 300), seed=1)
print(res.status_summary())

# %%
# The statistics of the identified linear stiffness, and how they follow the parameters.
a10 = res.coefficient(1, 0)[res.ok]
print(f"a10: mean {a10.mean():.2f} N/m, std {a10.std(ddof=1):.2f}")
xy = res.params[res.ok, 1]
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.scatter(xy, a10, s=4)
ax.set(xlabel="yield displacement x_y [m]", ylabel="identified a10 [N/m]")

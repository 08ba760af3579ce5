"""
One oscillator, step by step
============================

Simulate the reference bilinear hysteretic oscillator, identify its restoring force as a
Chebyshev surface r(x, v) (the Masri-Caughey method), and read the three coefficient
forms of the paper: Chebyshev C_ij (its Table 2), normalized power series a'_ij (Table 3)
and physical power series a_ij (Table 4).
"""

# %%
import blh_rs
import matplotlib.pyplot as plt
import numpy as np

rec = blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper(), duration=5.0, dt=0.01)
print(f"{rec.x.size} samples, {rec.summary.n_yield_events} yield events, x_rms {rec.summary.x_rms:.4f} m")

# %%
# The hysteresis loop: r against x.
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(rec.x, rec.r, lw=0.8)
ax.set(xlabel="x [m]", ylabel="r [N]", title="the BLH element under the swept sine")

# %%
# The fit and its three forms; they agree to rounding wherever they are evaluated.
fit = blh_rs.identify(rec.x, rec.v, rec.r, order=(3, 3))
print(f"eps {fit.eps:.4f}, rank {fit.rank}, condition {fit.condition:.1f}")
print("C_ij (Chebyshev):\n", fit.chebyshev.round(3))
print("a'_ij (normalized):\n", fit.power_series(normalized=True).round(2))
print("a_ij (physical, SI):\n", fit.power_series().round(2))
forms = [fit.predict(rec.x, rec.v, form=f) for f in ("chebyshev", "normalized", "physical")]
print("largest difference between the forms:", max(np.abs(f - forms[0]).max() for f in forms))

# %%
# What a surface without memory misses: the identified r against the true one.
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(rec.x, rec.r, lw=0.8, label="true")
ax.plot(rec.x, forms[0], lw=0.8, label="identified surface")
ax.set(xlabel="x [m]", ylabel="r [N]")
ax.legend()

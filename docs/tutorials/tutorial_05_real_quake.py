"""
Prediction under a real earthquake record
=========================================

Identify every sample of an uncertain case under the swept sine, then drive the identified
models by a real accelerogram they never saw: the 1994 Northridge record shipped with the
package (NGA RSN 953, from the FEMA P695 far-field set). A surface without memory misses
the permanent offset a yielding structure keeps; the classes with memory follow it.
"""

# %%
import blh_rs
import matplotlib.pyplot as plt
import numpy as np
from _quick import size

acc = blh_rs.northridge()
print(f"{acc.name.strip()}: PGA {acc.pga / 9.80665:.3f} g, {acc.duration} s")
quake = blh_rs.BaseExcitation(acc.scaled(pga=1.0))

case = blh_rs.paper_case(1)
pred = blh_rs.predict(
    case,
    quake,
    n=size(500, 60),
    seed=0,
    predictors=("identified",),
    models=("blh",),
    duration=20.0,
    galerkin=False,
)
for name, c in pred.comparisons.items():
    print(f"{name:>10}: mean error {c.mean_error:.3f}, coverage of the true 5-95 % band {c.coverage:.2f}")

# %%
# The true ensemble's mean response against each predictor's, and the true 5-95 % band.
fig, ax = plt.subplots(figsize=(6, 3.5))
lo, hi = np.nanpercentile(pred.truth, [5, 95], axis=0)
ax.fill_between(pred.t, lo, hi, color="0.85", label="true 5-95 %")
ax.plot(pred.t, np.nanmean(pred.truth, axis=0), lw=1.0, color="k", label="true mean")
for name, x in pred.predicted.items():
    ax.plot(pred.t, np.nanmean(x, axis=0), lw=0.8, label=f"{name} mean")
ax.set(xlabel="t [s]", ylabel="x [m]")
ax.legend(fontsize=8)

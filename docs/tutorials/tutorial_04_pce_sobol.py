"""
Polynomial chaos and Sobol indices
==================================

The paper's Eqs. 4-7: expand an identified coefficient in orthogonal polynomials of the
germs (the standardized random parameters), by regression on a Monte Carlo ensemble or by
non-intrusive spectral projection on a Gauss grid, and read its moments and its Sobol
sensitivity indices from the coefficients.
"""

# %%
import blh_rs
from _quick import size
from blh_rs import pce

case = blh_rs.paper_case(4)  # k1 and x_y random (the paper's case 4)
mc = blh_rs.run_ensemble(case, n=size(2000, 400), seed=0)
p = pce.from_ensemble(case, mc, "a10", degree=4)
print(f"regression PCE of a10: mean {float(p.mean):.3f}, std {float(p.std):.3f}")

# %%
# NISP: a tensor Gauss grid, a handful of simulations instead of thousands.
nisp, nodes = pce.nisp(case, "a10", degree=5, n_nodes=6)
print(f"NISP on {nodes.n} nodes: mean {float(nisp.mean):.3f}, std {float(nisp.std):.3f}")

# %%
# Sobol indices: the share of a10's variance each random parameter explains alone
# (first order) and with its interactions (total).
print("first-order Sobol:", p.sobol_first().round(3))
print("total Sobol:      ", p.sobol_total().round(3))

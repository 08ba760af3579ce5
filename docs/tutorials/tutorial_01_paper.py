"""
Reproduce the paper in five minutes
===================================

The study of Masri, Ghanem et al. (AIAA J. 2006): the four uncertain cases of its Table 1,
each a Monte Carlo ensemble under the swept sine, a Chebyshev restoring-force fit per
sample and the statistics of the coefficients (its Table 5). ``blh-rs paper`` runs the
same study from the command line and writes the report.
"""

# %%
# The study object holds every table of the report; ``n`` samples per case.
from _quick import size
from blh_rs.paper import figures, study

st = study.paper(n=size(2000, 200), seed=0, sensitivity=False, pce=False)
print(f"{st.options['n']} samples per case, stages: {', '.join(st.timings)}")

# %%
# The reference case's identified surface against the paper's Table 2: eps is the
# normalized error of the fit (the paper reports 0.084).
fit = st.reference_fit
print(f"eps = {fit.eps:.4f}")
print(fit.chebyshev.round(3))

# %%
# Table 5 analog: standard deviation, mean and coefficient of variation of the
# identified linear stiffness a10 in each case.
for case, result in st.cases.items():
    res = result.ensemble
    a10 = res.coefficient(1, 0)[res.ok]
    print(f"case {case}: a10 mean {a10.mean():.2f} N/m, CV {a10.std(ddof=1) / a10.mean():.3f}")

# %%
# The report's figures come from the same study.
figs = figures.paper_figures(st)
figs["fig08_bands_x"]

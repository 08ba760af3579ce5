"""The paper study's Table 5 analog (run: python benches/paper_tables.py [--n 2000]).

The four cases of the paper's Table 1, N samples each (seed 0), simulated under the swept
sine and identified; sigma, mu and CV (with their Monte Carlo standard errors) of every
Table 5 quantity, as `blh-rs paper` reports them. Writes docs/results/paper_tables.json.
"""

import argparse

from blh_rs.paper import study
from provenance import write_results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=2000)
    n = ap.parse_args().n
    st = study.paper(n=n, seed=0, sensitivity=False, pce=False)
    rows = st.table5()
    table5 = {}
    for r in rows:
        table5.setdefault(r["quantity"], {})[str(r["case"])] = r
    path = write_results("paper_tables", dict(n=n, seed=0, table5=table5))
    print(f"{len(rows)} rows; wrote {path}")


if __name__ == "__main__":
    main()

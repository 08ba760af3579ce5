"""Results files with provenance: a script of benches/ writes the numbers the docs quote to
docs/results/NAME.json, with the script, the command that ran, the package version, the
commit and the date (docs/_ext/provenance.py reads them into the site)."""

from __future__ import annotations

import datetime
import json
import sys
from pathlib import Path

import blh_rs

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"


def write_results(name: str, data: dict) -> Path:
    """Writes docs/results/``name``.json: ``data`` under the run's provenance."""
    script = Path(sys.argv[0]).resolve()
    try:
        script_name = str(script.relative_to(RESULTS.parent.parent))
    except ValueError:
        script_name = script.name
    out = dict(
        script=script_name,
        command=" ".join(["python", script_name, *sys.argv[1:]]),
        blh_rs=blh_rs.__version__,
        git_commit=blh_rs._core.GIT_COMMIT,
        date=datetime.date.today().isoformat(),
        **data,
    )
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    return path

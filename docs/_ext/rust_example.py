"""Runs the Rust crate's examples that the site shows (`cargo run --release -p blh
--example NAME`) and keeps their output beside the page, so the page shows the source and
what it printed in this build."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent
ROOT = DOCS.parent
OUT = DOCS / "_generated"
EXAMPLES = ("quickstart",)


def _builder_inited(app) -> None:
    from sphinx.errors import ExtensionError

    OUT.mkdir(exist_ok=True)
    cargo = shutil.which("cargo")
    if cargo is None:
        raise ExtensionError("the site shows the Rust examples' output: cargo is needed to build it")
    for name in EXAMPLES:
        run = subprocess.run(
            [cargo, "run", "--quiet", "--release", "-p", "blh", "--example", name],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        if run.returncode != 0:
            raise ExtensionError(f"cargo example {name} failed:\n{run.stderr}")
        (OUT / f"rust_{name}.txt").write_text(run.stdout)


def setup(app):
    app.connect("builder-inited", _builder_inited)
    return {"parallel_read_safe": True}

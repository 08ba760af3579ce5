"""Fails the build when the API reference (docs/api.rst) misses a public name of
``blh_rs`` (its ``__all__``) or lists one that is gone."""

from __future__ import annotations

import re
from pathlib import Path

API = Path(__file__).resolve().parent.parent / "api.rst"
#: not API: the version string
EXEMPT = {"__version__"}


def listed_names(text: str) -> set[str]:
    """The names in the page's autosummary blocks (one indented ``blh_rs.NAME`` a line)."""
    return set(re.findall(r"^   blh_rs\.([A-Za-z_0-9]+)$", text, flags=re.M))


def check(all_names) -> list[str]:
    listed = listed_names(API.read_text())
    public = set(all_names) - EXEMPT
    errors = [f"docs/api.rst misses blh_rs.{n}" for n in sorted(public - listed)]
    errors += [f"docs/api.rst lists blh_rs.{n}, which blh_rs does not export" for n in sorted(listed - public)]
    return errors


def _builder_inited(app) -> None:
    import blh_rs

    errors = check(blh_rs.__all__)
    if errors:
        from sphinx.errors import ExtensionError

        raise ExtensionError("API reference incomplete:\n  " + "\n  ".join(errors))


def setup(app):
    app.connect("builder-inited", _builder_inited)
    return {"parallel_read_safe": True}

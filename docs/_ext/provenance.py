"""Numbers with provenance.

Every number the site quotes from a run lives in a committed results file,
``docs/results/NAME.json``, written by a script of the repository that records itself
(``script``, ``command``, ``git_commit``, ``date``). Pages read the numbers through MyST
substitutions, ``{{ NAME.key }}`` (Jinja: ``{{ '%.2f' % chain.rows[0].seconds }}``), and
name the script with ``{{ NAME.command }}``.

Pages are also read on GitHub, where nothing is substituted, so a number there may
instead carry a marker right after it, ``1.41 s<!-- chain: rows[0].seconds %.2f -->``: the
check below formats the value of the results file and fails the build (and
tests/test_docs.py) when the quoted number differs, in the README and in every page.
``python docs/_ext/provenance.py --update`` rewrites the marked numbers after a rerun.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent
RESULTS = DOCS / "results"
README = DOCS.parent / "README.md"


def marked_pages() -> list[Path]:
    """The README and every Markdown page of the site."""
    return [README, *sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)]


#: a number and, right after it, the marker naming results file, path and format
MARKER = re.compile(r"(-?[0-9][0-9.e+-]*)<!-- ([a-z_0-9]+): ([^ ]+) (%[^ ]+) -->")

REQUIRED = ("script", "command", "git_commit", "date")


def load_results() -> dict:
    """Every results file by name, checked to say which script made it."""
    out = {}
    for path in sorted(RESULTS.glob("*.json")):
        data = json.loads(path.read_text())
        missing = [k for k in REQUIRED if k not in data]
        if missing:
            raise ValueError(f"{path.name} lacks {missing}: every results file names its script and run")
        out[path.stem] = data
    return out


def lookup(data, path: str):
    """``rows[0].seconds`` in nested dicts and lists."""
    value = data
    for part in re.findall(r"[^.\[\]]+", path):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def check_markers(text: str, results: dict) -> list[str]:
    """Quoted numbers that differ from their results file, as messages."""
    errors = []
    for m in MARKER.finditer(text):
        quoted, name, path, fmt = m.groups()
        if name not in results:
            errors.append(f"{m.group(0)!r}: no docs/results/{name}.json")
            continue
        try:
            want = fmt % lookup(results[name], path)
        except (KeyError, IndexError, TypeError) as e:
            errors.append(f"{m.group(0)!r}: {name}.json has no {path} ({e})")
            continue
        if quoted != want:
            errors.append(f"quoted {quoted} but {name}.json {path} gives {want}")
    return errors


def check_pages(results: dict) -> list[str]:
    """:func:`check_markers` over the README and the site's pages."""
    root = DOCS.parent
    return [
        f"{page.relative_to(root)}: {e}" for page in marked_pages() for e in check_markers(page.read_text(), results)
    ]


def update_markers(text: str, results: dict) -> str:
    """The text with every marked number replaced by its results file's value (after a
    rerun of the script: ``python docs/_ext/provenance.py --update``)."""

    def one(m):
        quoted, name, path, fmt = m.groups()
        return m.group(0).replace(quoted, fmt % lookup(results[name], path), 1)

    return MARKER.sub(one, text)


def _config_inited(app, config) -> None:
    results = load_results()
    config.myst_substitutions = {**results, **getattr(config, "myst_substitutions", {})}
    errors = check_pages(results)
    if errors:
        from sphinx.errors import ExtensionError

        raise ExtensionError("quoted numbers differ from docs/results:\n  " + "\n  ".join(errors))


def setup(app):
    app.connect("config-inited", _config_inited)
    return {"parallel_read_safe": True}


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["--update"]:
        for page in marked_pages():
            text = page.read_text()
            new = update_markers(text, load_results())
            if new != text:
                page.write_text(new)
    problems = check_pages(load_results())
    print("\n".join(problems) or "the quoted numbers match docs/results")
    raise SystemExit(1 if problems else 0)

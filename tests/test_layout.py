"""The package's layout: no import cycles between its modules (function-level imports
included), every public name importable from ``blh_rs``, and each application layer
above the model layer, never below it."""

import ast
import importlib
import pathlib

import blh_rs
import numpy as np

PACKAGE = pathlib.Path(blh_rs.__file__).parent
MODEL_LAYER = {
    "_arrays",
    "exceptions",
    "params",
    "loads",
    "distributions",
    "simulation",
    "identification",
    "ensemble",
    "model_file",
}


def _module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    return ".".join(rel.parts)


def _imports(path: pathlib.Path) -> set[str]:
    """Modules of the package that ``path`` imports anywhere in its body."""
    name = _module_name(path)
    package = name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
            target = [*base, *(node.module.split(".") if node.module else [])]
            for alias in node.names:
                candidate = ".".join([*target, alias.name])
                if (PACKAGE / pathlib.Path(*candidate.split("."))).with_suffix(".py").exists():
                    out.add(candidate)
                elif target:
                    out.add(".".join(target))
    return {m for m in out if m and m != "_core"}


def _graph() -> dict[str, set[str]]:
    modules = {p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py"}
    return {_module_name(p): {m for m in _imports(p) if not m.endswith("__init__")} for p in modules}


def test_no_module_imports_itself_through_others():
    graph = _graph()
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            if n not in graph:
                continue  # a subpackage's __init__ (re-exports only)
            assert state.get(n) != 1, "import cycle: " + " -> ".join([*path, m, n])
            if n not in state:
                visit(n, [*path, m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert len(graph) > 20


def test_the_model_layer_does_not_import_the_application_layers():
    graph = _graph()
    for m in MODEL_LAYER:
        above = {n for n in graph[m] if n.split(".")[0] in ("uq", "paper", "scale", "cli")}
        assert not above, f"{m} imports {above}"


def test_every_public_name_is_importable_from_blh_rs():
    for name in blh_rs.__all__:
        assert getattr(blh_rs, name) is not None, name
    # the application modules by their short names, and by their places
    for short, place in blh_rs._MODULES.items():
        assert getattr(blh_rs, short) is importlib.import_module(f"blh_rs.{place}")


def test_the_layout_guide_names_every_module():
    root = pathlib.Path(__file__).resolve().parents[1]
    layout = (root / "docs" / "guide" / "layout.md").read_text()
    names = {p.stem for p in (root / "rust").rglob("src/**/*.rs")} - {"lib", "mod", "main"}
    names |= {p.parent.name for p in (root / "rust").rglob("src/*/mod.rs")}
    names |= {p.stem for p in PACKAGE.rglob("*.py")} - {"__init__"}
    names |= {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    missing = sorted(n for n in names if f"`{n}" not in layout)
    assert not missing, f"docs/guide/layout.md lacks {missing}"


RESULT_SUFFIXES = ("Result", "Fit", "Response", "Record", "Comparison", "Prediction", "Ensemble")


def test_every_result_type_follows_the_one_result_protocol():
    from blh_rs._result import ItemResults, SingleResult

    results = [
        getattr(blh_rs, n)
        for n in blh_rs.__all__
        if isinstance(getattr(blh_rs, n), type) and n.endswith(RESULT_SUFFIXES) and not n.endswith("Error")
    ]
    results.append(blh_rs.galerkin.GalerkinResult)
    assert len(results) >= 11
    for cls in results:
        assert issubclass(cls, (ItemResults, SingleResult)), f"{cls.__name__} lacks status/ok/messages"


def test_the_protocol_on_real_results():
    rec = blh_rs.simulate(duration=1.0)
    fit = blh_rs.identify(rec.x, rec.v, rec.r)
    ens = blh_rs.run_ensemble(blh_rs.paper_case(1), n=8)
    for single in (rec, fit):
        assert single.status == 0 and single.ok is True and single.messages == ["ok"]
        assert single.status_summary() == {"ok": 1}
    assert ens.ok.shape == (8,) and len(ens.messages) == 8
    assert ens.status_summary() == {"ok": 8}
    pred = blh_rs.simulate_identified(ens, blh_rs.SweptSine.paper())
    assert pred.ok.all() and pred.status_summary() == {"ok": 8}
    bad = blh_rs.compare(pred.x, np.full_like(pred.x, np.nan))
    assert not bad.ok and bad.status_summary() == {"simulation": 1} and "diverged" in bad.messages[0]


def test_the_paper_study_and_its_figures_do_not_load_scipy():
    """The paper's path (the ensembles, the chaos section, the figures) needs no scipy, whose
    import (0.2 s for scipy.special, in every figure process too) was a tenth of
    ``blh-rs paper --no-figures``."""
    import subprocess
    import sys

    code = (
        "import sys, blh_rs.paper.study as s, blh_rs.paper.figures as f\n"
        "st = s.paper(n=60, seed=1)\n"
        "f.render_paper_figures(st)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')[:3])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_importing_the_package_does_not_load_scipy():
    """scipy (0.2 s of imports) loads on first use, so ``import blh_rs`` and the CLI start fast."""
    import subprocess
    import sys

    code = "import sys, blh_rs; print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'matplotlib'}))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout

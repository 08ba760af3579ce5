"""The documentation's own checks, run with the test suite as well as by the site build:
quoted numbers against their results files, the API reference against ``blh_rs.__all__``,
and every docstring example of the installed package as a doctest."""

import doctest
import importlib
import importlib.util
import pathlib
import pkgutil

import blh_rs
import pytest

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"


def _extension(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / "_ext" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_quoted_number_matches_its_results_file():
    provenance = _extension("provenance")
    results = provenance.load_results()
    assert {"chain", "measured", "model_classes"} <= set(results)
    assert provenance.check_pages(results) == []
    # the check can fail: a changed digit is caught and named
    readme = provenance.README.read_text()
    marked = provenance.MARKER.search(readme)
    assert marked is not None
    quoted = marked.group(1)
    wrong = readme.replace(marked.group(0), marked.group(0).replace(quoted, quoted + "9", 1), 1)
    errors = provenance.check_markers(wrong, results)
    assert len(errors) == 1 and f"quoted {quoted}9" in errors[0]


def test_the_api_reference_lists_every_public_name():
    api = _extension("api_coverage")
    assert api.check(blh_rs.__all__) == []
    assert api.check([*blh_rs.__all__, "brand_new_entry_point"]) == ["docs/api.rst misses blh_rs.brand_new_entry_point"]


def _modules():
    for info in pkgutil.walk_packages(blh_rs.__path__, "blh_rs."):
        yield info.name


@pytest.mark.parametrize("name", sorted(_modules()))
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in finder.find(module, name, globs={"blh_rs": blh_rs}):
        runner.run(test)
    failed, attempted = runner.summarize(verbose=False)
    assert failed == 0, f"{failed} of {attempted} docstring examples of {name} failed"


def test_the_site_check_finds_broken_links_fragments_and_images(tmp_path):
    spec = importlib.util.spec_from_file_location("check_site", DOCS / "check_site.py")
    check_site = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check_site)
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "a.png").write_bytes(b"png")
    (tmp_path / "other.html").write_text('<h2 id="there">x</h2>')
    good = '<a href="other.html#there">ok</a><img src="figures/a.png"><a href="https://example.org/x">ext</a>'
    (tmp_path / "index.html").write_text(good)
    assert check_site.check(tmp_path) == []
    (tmp_path / "index.html").write_text(
        good + '<a href="gone.html">x</a><a href="other.html#nowhere">y</a><img src="b.png">'
    )
    problems = check_site.check(tmp_path)
    assert len(problems) == 3 and any("gone.html" in p for p in problems) and any("b.png" in p for p in problems)

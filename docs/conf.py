"""Sphinx configuration of the blh-rs site (build: `python -m sphinx -W --keep-going docs
docs/_build/html`, after `pip install ".[docs]"`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import blh_rs  # noqa: E402  (the installed package, as users have it)

project = "blh-rs"
author = "the blh-rs authors"
copyright = "2026, the blh-rs authors"
release = version = blh_rs.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "provenance",
    "api_coverage",
    "rust_example",
]

myst_enable_extensions = ["dollarmath", "amsmath", "substitution", "colon_fence"]
myst_heading_anchors = 3
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = [
    "_build",
    "tutorials",
    "auto_tutorials/*.ipynb",
    "auto_tutorials/*.py",
    "auto_tutorials/*.zip",
    "**.codeobj.json",
    "sg_execution_times.rst",
]

autosummary_generate = True
autodoc_default_options = {"members": True, "undoc-members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = False


# tutorials run at build time; BLH_DOCS_QUICK=1 runs them with small ensembles (CI)
sphinx_gallery_conf = {
    "examples_dirs": "tutorials",
    "gallery_dirs": "auto_tutorials",
    "filename_pattern": r"/tutorial_",
    "ignore_pattern": r"_quick\.py",
    "write_computation_times": False,
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "reset_modules": ("matplotlib",),
    "abort_on_example_error": True,
    "show_memory": False,
    "min_reported_time": 1e9,
}
os.environ.setdefault("BLH_DOCS_QUICK", "0")

html_theme = "pydata_sphinx_theme"
html_title = "blh-rs"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_static_path: list[str] = []
html_show_sourcelink = False
suppress_warnings = ["config.cache"]

"""Sphinx configuration of the quadattitude documentation (MyST pages, Furo, an executed gallery).

Build: ``python -m sphinx -W --keep-going -n -b html docs docs/_build/html`` (the ``docs``
extra). ``tests/test_docs.py`` runs exactly this and checks the API reference's coverage.
"""

from __future__ import annotations

import os
import sys
from importlib.metadata import version as _version
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS))  # _ext/ (the CLI reference generator)

project = "quadattitude"
author = "quadattitude developers"
copyright = "2026, quadattitude developers"
release = _version("quadattitude")
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.md5", "auto_examples/*.json", "sg_execution_times.rst"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"quadattitude {release}"
html_static_path: list[str] = []

# The API reference: autodoc from the docstrings, in source order, type hints in signatures.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"show-inheritance": False}

# Broken cross references fail the build (-n -W). Third-party names cannot resolve without
# intersphinx (the build is offline), so only they are exempt.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|collections|pathlib|os|mujoco|matplotlib|gymnasium|argparse|typing|concurrent|ray"
               r"|stable_baselines3|torch|enum|dataclasses|io|types|multiprocessing|numba)(\..*)?"),
    # pathlib.Path and matplotlib's Figure as an unevaluated annotation names them unqualified
    (r"py:class", r"Path|Figure"),
]

# The example gallery: every script in examples/ runs during the build, its output and figures
# embedded (sphinx-gallery). Each must finish as shipped.
sphinx_gallery_conf = {
    "examples_dirs": str(DOCS.parent / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/(plot|run)_",
    "ignore_pattern": r"__init__\.py|/plugin_package/",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "within_subsection_order": "FileNameSortKey",
    "run_stale_examples": True,  # every build runs every example, so a build proves they run
}
os.environ.setdefault("MPLBACKEND", "Agg")


# A constant a package re-exports (``from .base import DEFAULT_K_R``) has its ``#:`` comment in
# the module that assigns it; autodoc reads comments only from the module it documents. Copy
# each re-exported constant's comment into the analyzer of the package that re-exports it.
_REEXPORTING = ("quadattitude", "quadattitude.controllers", "quadattitude.plant", "quadattitude.env",
                "quadattitude.harness", "quadattitude.runner", "quadattitude.sim", "quadattitude.analysis", "quadattitude.model")


def _assignment_comment(modname: str, name: str, depth: int = 0) -> list[str] | None:
    import ast
    import importlib.util

    from sphinx.pycode import ModuleAnalyzer

    analyzer = ModuleAnalyzer.for_module(modname)
    analyzer.analyze()
    if ("", name) in analyzer.attr_docs:
        return list(analyzer.attr_docs["", name])
    if depth > 5:
        return None
    package = modname if analyzer.srcname.endswith("__init__.py") else modname.rpartition(".")[0]
    for node in ast.walk(ast.parse(analyzer.code)):
        if isinstance(node, ast.ImportFrom) and any((a.asname or a.name) == name for a in node.names):
            source = importlib.util.resolve_name("." * node.level + (node.module or ""), package)
            original = next(a.name for a in node.names if (a.asname or a.name) == name)
            return _assignment_comment(source, original, depth + 1)
    return None


def _copy_reexported_comments(app) -> None:
    import importlib
    import inspect

    from sphinx.pycode import ModuleAnalyzer

    for modname in _REEXPORTING:
        module = importlib.import_module(modname)
        analyzer = ModuleAnalyzer.for_module(modname)
        analyzer.analyze()
        for name in getattr(module, "__all__", ()):
            value = getattr(module, name)
            if inspect.ismodule(value) or inspect.isclass(value) or callable(value) and not hasattr(value, "__origin__"):
                continue
            if ("", name) not in analyzer.attr_docs and (comment := _assignment_comment(modname, name)):
                analyzer.attr_docs["", name] = comment


def setup(app):
    app.connect("builder-inited", _copy_reexported_comments)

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
autodoc_default_options = {"members": True, "show-inheritance": False}

# Broken cross references fail the build (-n -W). Third-party names cannot resolve without
# intersphinx (the build is offline), so only they are exempt.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|collections|pathlib|os|mujoco|matplotlib|gymnasium|argparse|typing|concurrent|ray"
               r"|stable_baselines3|torch|enum|dataclasses|io|types|multiprocessing|numba)(\..*)?"),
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
}
os.environ.setdefault("MPLBACKEND", "Agg")

"""The documentation site builds with warnings as errors, its API reference covers the public
API, and the example gallery runs as shipped.

The build is ``python -m sphinx -W --keep-going -n -b html docs OUT`` (the ``docs`` extra):
``-n`` makes every unresolved cross reference a warning, ``-W`` every warning an error, and
sphinx-gallery executes every ``examples/plot_*.py`` and ``examples/run_*.py`` during the build.
The code blocks of the pages themselves run through Sybil (``tests/docs_blocks.py``).
"""

from __future__ import annotations

import importlib
import os
import posixpath
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# Every public name of these modules has an entry in the API reference.
DOCUMENTED_MODULES = (
    "quadattitude", "quadattitude.controllers", "quadattitude.plant", "quadattitude.env", "quadattitude.env.sb3_vec",
    "quadattitude.harness", "quadattitude.runner", "quadattitude.analysis", "quadattitude.plots", "quadattitude.so3", "quadattitude.model",
    "quadattitude.plots.video", "quadattitude.sim", "quadattitude.sim.delay", "quadattitude.sim.metrics", "quadattitude.sim.initial",
    "quadattitude.stats",
)


def _inventory(html: Path) -> dict[str, object]:
    """Documented Python object name -> the object it names (``objects.inv`` of a build)."""
    from sphinx.util.inventory import InventoryFile

    with open(html / "objects.inv", "rb") as fh:
        inventory = InventoryFile.load(fh, "", posixpath.join)
    names = {}
    for kind, entries in inventory.items():
        if kind.startswith("py:") and kind != "py:module":
            for dotted in entries:
                module, _, name = dotted.rpartition(".")
                try:
                    names[dotted] = getattr(importlib.import_module(module), name)
                except (ImportError, AttributeError):
                    names[dotted] = None  # a method or attribute: not a module-level name
    return names


def missing_api_entries(html: Path) -> list[str]:
    """``module.name`` for every name in a documented module's ``__all__`` that the build
    documents nowhere (neither at that path nor at another path naming the same object)."""
    documented = _inventory(html)
    by_last: dict[str, list[object]] = {}
    for dotted, obj in documented.items():
        by_last.setdefault(dotted.rpartition(".")[2], []).append(obj)
    missing = []
    for module_name in DOCUMENTED_MODULES:
        module = importlib.import_module(module_name)
        for name in module.__all__:
            obj = getattr(module, name)
            if f"{module_name}.{name}" in documented:
                continue
            if not any(other is obj for other in by_last.get(name, [])):
                missing.append(f"{module_name}.{name}")
    return missing


@pytest.fixture(scope="module")
def built_docs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    pytest.importorskip("sphinx", reason="the docs extra is not installed (pip install '.[docs]')")
    out = tmp_path_factory.mktemp("docs")
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-q", "-b", "html",
                           "-d", str(out / "doctrees"), str(REPO / "docs"), str(out / "html")],
                          cwd=out, env=env, capture_output=True, text=True, timeout=1800)  # not the checkout: the installed package
    return out / "html", done


@pytest.mark.slow
def test_the_docs_build_with_warnings_as_errors(built_docs):
    html, done = built_docs
    assert done.returncode == 0, done.stderr[-6000:]
    for page in ("index", "getting-started", "model", "paper", "scenarios", "controllers", "custom-controller", "sweeps",
                 "cli", "scorecard", "env", "ray", "stability", "performance", "api/index", "changelog", "contributing", "layout",
                 "auto_examples/index"):
        assert (html / f"{page}.html").is_file(), page


@pytest.mark.slow
def test_every_public_name_is_in_the_api_reference(built_docs):
    html, done = built_docs
    assert done.returncode == 0, done.stderr[-6000:]
    assert missing_api_entries(html) == []


@pytest.mark.slow
def test_every_example_ran_in_the_gallery(built_docs):
    """sphinx-gallery executed each script (its page holds the captured output) and none is
    left out of the gallery."""
    html, done = built_docs
    assert done.returncode == 0, done.stderr[-6000:]
    scripts = sorted(p.stem for p in (REPO / "examples").glob("*.py") if p.stem.startswith(("plot_", "run_")))
    assert len(scripts) >= 5, scripts
    for stem in scripts:
        page = (html / "auto_examples" / f"{stem}.html").read_text()
        assert "sphx-glr-script-out" in page or "sphx-glr-single-img" in page, f"{stem} shows no output"

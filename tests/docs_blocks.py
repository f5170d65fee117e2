"""Every code block of the README and of the docs runs as a test (Sybil), a pytest plugin
loaded by ``-p docs_blocks`` (pyproject.toml), so that no conftest puts the checkout on
``sys.path`` and the tests import the installed package.

- ```` ```pycon ```` blocks are interpreter sessions (doctests): each ``>>>`` line runs and its
  printed output is compared (``...`` elides); ```` ```python ```` blocks are scripts. Both run in
  one namespace per page, in order, as a reader pastes them.
- ```` ```console ```` blocks are shell sessions: each ``$ command`` runs in bash and the lines
  after it, up to the next ``$``, are the output it must print (none: it prints nothing) (``...`` on a line of its own
  elides any number of lines, and within a line any text).
- ```` ```bash ```` blocks run whole (``set -euo pipefail``) and must exit 0.

Each page runs in a fresh temporary directory with this environment's ``bin`` first on
``PATH``, so commands find ``quadattitude`` and write nothing into the checkout. A block that
cannot run here is preceded by ``<!-- skip: next "why" -->``. Other languages (``text``,
``toml``) are shown, not run.
"""

from __future__ import annotations

import doctest
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from sybil import Sybil
from sybil.parsers.myst import CodeBlockParser, PythonCodeBlockParser, SkipParser

REPO = Path(__file__).resolve().parents[1]
SHELL_TIMEOUT_S = 600


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONHASHSEED", None)
    return env


os.environ["QUADATTITUDE_DOCS_REPO"] = str(REPO)  # where a page finds the checkout's files (examples/, benchmarks/)


def _matches(expected: list[str], actual: list[str]) -> bool:
    """``actual`` against ``expected``, where a line ``...`` elides lines and ``...`` in a
    line elides text (trailing blanks ignored)."""
    if not expected:
        return not actual
    head, rest = expected[0], expected[1:]
    if head.strip() == "...":
        return any(_matches(rest, actual[i:]) for i in range(len(actual) + 1))
    if not actual:
        return False
    pattern = ".*".join(re.escape(part) for part in head.rstrip().split("..."))
    return re.fullmatch(pattern, actual[0].rstrip()) is not None and _matches(rest, actual[1:])


def _run(command: str, namespace: dict, strict: bool) -> subprocess.CompletedProcess[str]:
    script = ("set -euo pipefail\n" if strict else "") + command
    return subprocess.run(["bash", "-c", script], cwd=namespace["__cwd__"],
                          env=_environment(), capture_output=True, text=True,
                          timeout=SHELL_TIMEOUT_S)


def evaluate_console(example) -> str | None:
    """A ``$ command`` session: every command exits 0 and prints what the page shows."""
    sessions: list[tuple[str, list[str]]] = []
    for line in example.parsed.splitlines():
        if line.startswith("$ "):
            sessions.append((line[2:], []))
        elif sessions and sessions[-1][0].endswith("\\"):
            sessions[-1] = (sessions[-1][0][:-1] + "\n" + line, [])
        elif sessions:
            sessions[-1][1].append(line)
        elif line.strip():
            return f"a console block must start with '$ ', got {line!r}"
    for command, expected in sessions:
        proc = _run(command, example.namespace, strict=False)  # as typed at a prompt
        if proc.returncode != 0:
            return f"$ {command}\nexited {proc.returncode}\n--- stderr ---\n{proc.stderr[-3000:]}"
        while expected and not expected[-1].strip():
            expected.pop()
        actual = proc.stdout.rstrip("\n").splitlines() if proc.stdout.strip() else []
        if not _matches(expected, actual):  # no lines shown: it must print nothing
            return (f"$ {command}\n--- the page shows ---\n" + "\n".join(expected)
                    + "\n--- it printed ---\n" + "\n".join(actual))
    return None


def evaluate_bash(example) -> str | None:
    """A bash block runs whole and exits 0."""
    proc = _run(example.parsed, example.namespace, strict=True)
    if proc.returncode != 0:
        return f"exited {proc.returncode}\n--- stderr ---\n{proc.stderr[-3000:]}"
    return None


def _registry_state() -> tuple:
    from quadattitude.controllers import registry as base

    return dict(base._REGISTRY), base._ENTRY_POINTS_LOADED, dict(base._ENTRY_POINT_ERRORS)


def _set_registry_state(state: tuple) -> None:
    from quadattitude.controllers import registry as base

    registry, loaded, errors = state
    base._REGISTRY.clear()
    base._REGISTRY.update(registry)
    base._ENTRY_POINTS_LOADED = loaded
    base._ENTRY_POINT_ERRORS.clear()
    base._ENTRY_POINT_ERRORS.update(errors)


# The controller registry as a fresh interpreter has it (the built-ins), taken before any test
# module registers its own: each page starts from it and leaves the registry as it found it.
_FRESH_REGISTRY = _registry_state()


def _setup(namespace: dict) -> None:
    namespace["__registry__"] = _registry_state()
    _set_registry_state(_FRESH_REGISTRY)
    namespace["__cwd__"] = tempfile.mkdtemp(prefix="quadattitude-docs-")
    namespace["__previous_cwd__"] = os.getcwd()
    os.chdir(namespace["__cwd__"])  # the python blocks write where the shell blocks do


def _teardown(namespace: dict) -> None:
    _set_registry_state(namespace["__registry__"])
    os.chdir(namespace["__previous_cwd__"])
    shutil.rmtree(namespace["__cwd__"], ignore_errors=True)
    import matplotlib.pyplot as plt

    plt.close("all")


class SessionBlockParser(PythonCodeBlockParser):
    """```` ```pycon ```` blocks, the interpreter sessions, read as doctests like a python block
    that starts with ``>>>``."""

    def __init__(self, doctest_optionflags: int) -> None:
        super().__init__(doctest_optionflags=doctest_optionflags)
        self.codeblock_parser.language = "pycon"  # the same lexers and evaluator, another fence


DOCTEST_FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

pytest_collect_file = Sybil(
    parsers=[
        PythonCodeBlockParser(doctest_optionflags=DOCTEST_FLAGS),
        SessionBlockParser(doctest_optionflags=DOCTEST_FLAGS),
        CodeBlockParser("console", evaluate_console),
        CodeBlockParser("bash", evaluate_bash),
        SkipParser(),
    ],
    path=str(REPO),
    patterns=["README.md", "docs/*.md", "docs/**/*.md"],
    excludes=["docs/_build/**", "docs/auto_examples/**"],
    setup=_setup,
    teardown=_teardown,
).pytest()


def pytest_collection_modifyitems(items) -> None:
    """The pages' blocks are ``slow``: a page is a sequence (a python block may read what a
    console block wrote), so it runs whole, in ``pytest`` and in ``pytest README.md docs``, and
    the quick check ``pytest -m "not slow"`` leaves it out."""
    import pytest

    for item in items:
        if getattr(item, "example", None) is not None and hasattr(item.example, "region"):
            item.add_marker(pytest.mark.slow)

"""Fixtures shared by the test modules."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest

import quadattitude

REPO = Path(__file__).resolve().parents[1]
#: the directory holding the package these tests imported (the checkout for an editable
#: install, site-packages for a wheel): a subprocess imports the same copy
PACKAGE_ROOT = Path(quadattitude.__file__).resolve().parents[1]


def run_python(code: str, timeout: float = 300, **extra_env: str) -> subprocess.CompletedProcess[str]:
    """``code`` (dedented) in a fresh interpreter that imports the same ``quadattitude`` as
    these tests (:data:`PACKAGE_ROOT`), with ``extra_env``. It runs in the checkout when that
    is the package's copy (an editable install), else in a neutral directory, where the
    checkout cannot shadow the installed package."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE_ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    env.update(extra_env)
    cwd = REPO if PACKAGE_ROOT == REPO else tempfile.gettempdir()
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="session")
def python_subprocess():
    """:func:`run_python`, for a test that needs a fresh interpreter (an env id found with no
    prior import, ``MUJOCO_GL`` read at mujoco's import)."""
    return run_python


@pytest.fixture(scope="session")
def gl_backend() -> str:
    """The first MUJOCO_GL backend that can open an offscreen context (the test is skipped,
    saying why each failed, when none can). MUJOCO_GL is read when mujoco is first imported,
    so a test renders in a fresh interpreter with it."""
    candidates = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else []
    candidates += [b for b in ("egl", "osmesa") if b not in candidates]
    failures = []
    for backend in candidates:
        try:
            proc = run_python("import mujoco; c = mujoco.GLContext(64, 64); c.make_current(); c.free()", timeout=120, MUJOCO_GL=backend)
        except subprocess.TimeoutExpired:
            failures.append(f"{backend}: timed out")
            continue
        if proc.returncode == 0:
            return backend
        failures.append(f"{backend}: {(proc.stderr.strip().splitlines() or ['no output'])[-1]}")
    pytest.skip(f"no OpenGL backend can start here ({'; '.join(failures)})")

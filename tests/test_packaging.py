"""The MJCF ships with the package: found from a wheel and from a source checkout."""

import subprocess
import sys
from pathlib import Path

import pytest

import quadattitude as qa


@pytest.mark.slow
def test_model_files_are_found_from_any_directory(tmp_path):
    # the package the subprocess imports from a foreign directory (the installed one; under
    # `python -m pytest` this process may import the checkout instead, a different copy)
    code = "import quadattitude as qa; m = qa.load_model(); print(qa.model_path()); print(m.nq, m.nu); print(qa.__file__)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    path, sizes, init = r.stdout.split("\n")[:3]
    assert Path(path).is_file() and sizes == "4 3"
    package = Path(init).resolve().parent
    if (package / "models").is_dir():  # a wheel: the models are inside the package
        assert Path(path).resolve().parent == package / "models"
    else:  # editable or source tree: the repository's models/
        assert Path(path).resolve().parent == package.parent / "models"


def test_scene_and_readme_ship_beside_the_model():
    d = qa.model.model_dir()
    assert {p.name for p in d.iterdir()} >= {"quadrotor.xml", "scene.xml", "README.md"}


def test_console_script_is_installed():
    r = subprocess.run([sys.executable, "-m", "quadattitude.cli", "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "sweep" in r.stdout and "reproduce" in r.stdout and "episode" in r.stdout

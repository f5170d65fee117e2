"""The compiled kernels ship with the wheel and are found from any install (quadattitude._compiled).

Each check runs a fresh interpreter and asserts that warming every kernel up *compiles
nothing*: no numba cache file is written or rewritten (numba writes one only when it compiles).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import quadattitude
from quadattitude._compiled import KERNEL_MODULES, compile_kernels

PACKAGE = Path(quadattitude.__file__).parent  # the package under test (installed, or the tree)
REPO = Path(__file__).resolve().parents[1]  # the checkout the tests are in: what pip builds

# Prints where quadattitude came from, kernels_cached() before any kernel runs, and the numba
# cache files (path -> mtime) under the given roots before and after warming every kernel up.
PROBE = r"""
import json, os, sys
roots = sys.argv[1:]
def files():
    out = {}
    for r in roots:
        for d, _, names in os.walk(r):  # os.walk, not glob: glob's ** skips hidden .cache
            for n in names:
                if n.endswith((".nbi", ".nbc")):
                    out[os.path.join(d, n)] = os.stat(os.path.join(d, n)).st_mtime_ns
    return out
import quadattitude
from quadattitude._compiled import KERNEL_MODULES, kernels_cached
import importlib
cached = kernels_cached(lag=True)
before = files()
for name in KERNEL_MODULES:
    importlib.import_module(name).warm_up()
after = files()
print(json.dumps({"file": quadattitude.__file__, "cached": cached, "before": before, "after": after}))
"""


def _probe(roots: list[Path], cwd: Path, **env: str) -> dict:
    environ = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    environ.update(env)
    proc = subprocess.run([sys.executable, "-c", PROBE, *map(str, roots)], capture_output=True, text=True,
                          timeout=600, cwd=cwd, env=environ)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _compiled_nothing(result: dict) -> None:
    assert result["cached"] is True
    assert result["before"], "no cache files found at all"
    assert result["after"] == result["before"], sorted(set(result["after"]) ^ set(result["before"]))


def _copy_package(dest: Path, with_cache: bool) -> Path:
    ignore = shutil.ignore_patterns("*.pyc") if with_cache else shutil.ignore_patterns("__pycache__")
    shutil.copytree(PACKAGE, dest / "quadattitude", ignore=ignore)
    return dest


@pytest.fixture(scope="module")
def shipped_files() -> list[str]:
    """The package's own __pycache__ holds every kernel (compiled now if it did not)."""
    files = compile_kernels()
    assert {Path(f).parent for f in files} == {PACKAGE / "plant" / "__pycache__", PACKAGE / "controllers" / "__pycache__"}
    return files


def test_compile_kernels_lists_an_index_and_data_for_every_kernel(shipped_files):
    index = [Path(f).name for f in shipped_files if f.endswith(".nbi")]
    for name in ("sense", "actuate", "record", "quat_to_matrix", "lee_torque", "predictor_step", "predictor_lag_step", "dob_predictor_step"):
        assert any(f".{name}-" in i for i in index), name
    # every index names data files that exist (two layouts of sense and actuate)
    assert sum(f.endswith(".nbc") for f in shipped_files) >= len(index) + 2
    assert all(Path(f).is_file() for f in shipped_files)


def test_kernels_compiled_nowhere_are_reported(tmp_path):
    site = _copy_package(tmp_path / "site", with_cache=False)
    code = "from quadattitude._compiled import kernels_cached; import quadattitude; print(quadattitude.__file__, kernels_cached())"
    environ = dict(os.environ, PYTHONPATH=str(site), NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path, env=environ)
    path, cached = out.stdout.split()
    assert path.startswith(str(site)) and cached == "False", out.stderr


@pytest.mark.slow
def test_an_empty_numba_cache_dir_is_seeded_from_the_package(shipped_files, tmp_path):
    cache = tmp_path / "numba-cache"
    result = _probe([cache], cwd=tmp_path, NUMBA_CACHE_DIR=str(cache))
    _compiled_nothing(result)
    # the seeded files are the package's, byte for byte
    shipped = {Path(f).name: Path(f).read_bytes() for f in shipped_files}
    seeded = {Path(p).name: Path(p).read_bytes() for p in result["after"]}
    assert seeded == shipped


def _can_mount_read_only() -> bool:
    if not hasattr(os, "geteuid") or os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount --bind /tmp /tmp && mount -o remount,bind,ro /tmp"],
                           capture_output=True, timeout=30)
    return probe.returncode == 0


@pytest.mark.slow
@pytest.mark.skipif(not _can_mount_read_only(), reason="needs root and mount namespaces (unshare -m) for a read-only mount")
def test_a_read_only_install_finds_the_shipped_kernels(shipped_files, tmp_path):
    site = _copy_package(tmp_path / "site", with_cache=True)
    home = tmp_path / "home"
    home.mkdir()
    script = tmp_path / "probe.py"
    script.write_text(PROBE)
    # the package directory is read-only (EROFS even for root) inside a private mount namespace
    cmd = f'mount --bind "{site}" "{site}" && mount -o remount,bind,ro "{site}" && ! touch "{site}/w" 2>/dev/null && exec "{sys.executable}" "{script}" "{site}" "{home}"'
    environ = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    environ.update(PYTHONPATH=str(site), HOME=str(home), MPLCONFIGDIR=str(home / "mpl"))
    proc = subprocess.run(["unshare", "-m", "sh", "-c", cmd], capture_output=True, text=True, timeout=600, cwd=tmp_path, env=environ)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["file"].startswith(str(site))
    _compiled_nothing(result)
    # numba's user cache directory was seeded; nothing was written into the package
    assert all(p.startswith((str(home / ".cache" / "numba"), str(site))) for p in result["after"])
    seeded = [p for p in result["after"] if p.startswith(str(home))]
    assert len(seeded) == len(shipped_files)


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("QUADATTITUDE_NO_PRECOMPILE") == "1", reason="precompiling disabled")
def test_the_wheel_ships_the_compiled_kernels(tmp_path):
    """Build the wheel as pip does (isolated build environment), install it by unpacking, and
    warm every kernel up: nothing compiles. About 30 s: the build compiles the kernels."""
    if not (REPO / "hatch_build.py").is_file():
        pytest.skip("the tests are not in a source checkout")
    dist = tmp_path / "dist"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", str(dist)],
                           capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = dist.glob("quadattitude-*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        zf.extractall(site)
    for module in KERNEL_MODULES:
        package, stem = module.rsplit(".", 1)
        prefix = package.replace(".", "/") + f"/__pycache__/{stem}."
        assert any(n.startswith(prefix) and n.endswith(".nbi") for n in names), module
    # and suite 2's tuned files: a plain install runs every entry with its tuned options
    tuned = {n for n in names if n.startswith("quadattitude/tuned/bench-2/") and n.endswith(".json")}
    assert len(tuned) == 9 * 2, sorted(tuned)
    home = tmp_path / "home"
    home.mkdir()
    result = _probe([site, home], cwd=tmp_path, PYTHONPATH=str(site), HOME=str(home), MPLCONFIGDIR=str(home / "mpl"))
    assert result["file"].startswith(str(site))
    _compiled_nothing(result)


@pytest.mark.slow
def test_kernels_compiled_for_another_cpu_are_reported(shipped_files, tmp_path):
    """An index whose entries were compiled for another CPU (a wheel built elsewhere) is a
    cache miss for numba, so kernels_cached() says the run will compile."""
    import pickle

    cache = tmp_path / "numba-cache"
    seeded = _probe([cache], cwd=tmp_path, NUMBA_CACHE_DIR=str(cache))  # seeds the directory
    _compiled_nothing(seeded)
    for index in cache.rglob("*.nbi"):
        with open(index, "rb") as fh:
            version = pickle.load(fh)
            stamp, overloads = pickle.loads(fh.read())
        foreign = {(k[0], ("x86_64-unknown-linux-gnu", "another-cpu", "+avx"), k[2]): v for k, v in overloads.items()}
        with open(index, "wb") as fh:
            pickle.dump(version, fh, protocol=-1)
            fh.write(pickle.dumps((stamp, foreign), protocol=-1))
    code = "from quadattitude._compiled import kernels_cached; print(kernels_cached())"
    environ = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    environ["NUMBA_CACHE_DIR"] = str(cache)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path, env=environ)
    assert out.stdout.strip() == "False", out.stderr


def test_the_cli_says_in_one_line_when_it_will_compile(monkeypatch, capsys):
    import quadattitude._compiled as compiled
    from quadattitude.cli import _common

    monkeypatch.setattr(_common, "_COMPILE_CHECKED", False)
    monkeypatch.setattr(compiled, "kernels_cached", lambda lag=False: False)
    _common.compile_notice()
    _common.compile_notice()  # once per process
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compiling the simulation kernels" in err[0]
    monkeypatch.setattr(_common, "_COMPILE_CHECKED", False)
    monkeypatch.setattr(compiled, "kernels_cached", lambda lag=False: True)
    _common.compile_notice()
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_processes_seeding_one_cache_dir_at_once_all_load(shipped_files, tmp_path):
    """Workers of one run seed the same directory at once: every file is renamed into place
    whole, so each process loads the kernels and the directory ends as the shipped files."""
    cache = tmp_path / "numba-cache"
    environ = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    environ["NUMBA_CACHE_DIR"] = str(cache)
    procs = [subprocess.Popen([sys.executable, "-c", PROBE, str(cache)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=tmp_path, env=environ) for _ in range(4)]
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
        assert json.loads(out.strip().splitlines()[-1])["cached"] is True
    shipped = {Path(f).name: Path(f).read_bytes() for f in shipped_files}
    assert {p.name: p.read_bytes() for p in cache.rglob("*.nb[ic]")} == shipped
    assert not list(cache.rglob("*.tmp"))

"""The first run after a fresh install, and runs from a read-only install, against a warm run.

    python benchmarks/perf_startup.py [--repeat 5]

Builds this checkout's wheel twice from a clean copy, as ``pip install .`` does: as shipped (the build hook
compiles the numba kernels into it, ``hatch_build.py``) and, as the baseline measured in the
same run, with ``QUADATTITUDE_NO_PRECOMPILE=1`` (no compiled kernels: what every install
did before). Installs each into a fresh virtual environment (dependencies once). Then,
``--repeat`` times, for each wheel:

* reinstall it (``pip install --force-reinstall --no-deps``: new files, as a fresh install
  has) and give the run a new, empty ``HOME`` (no numba user cache);
* time ``quadattitude sweep`` (the standard grid, as a subprocess): the **first run**;
* time it again: the **warm run**; their ratio is the figure (target <= 1.3).

With the shipped wheel, it also times the first run **from a read-only install**: the
venv's site-packages bind-mounted read-only (``unshare -m``; needs root), a new empty HOME,
then a warm run; ratio target <= 1.3. Matplotlib's font cache is matplotlib's, built once per
user whatever the install: it is kept warm (``MPLCONFIGDIR``) so that the figures measure
this package. Prints median [min, max] of the per-pair ratios and of the walls.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def spread(xs: list[float], fmt: str = ".2f") -> str:
    return f"{statistics.median(xs):{fmt}} [{min(xs):{fmt}}, {max(xs):{fmt}}]"


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        sys.exit(f"perf_startup: {' '.join(cmd[:4])} ... failed:\n{proc.stderr[-3000:]}")
    return proc


def build_wheel(dest: Path, precompile: bool) -> tuple[Path, float]:
    """Build from a copy of the checkout without any __pycache__, as a fresh clone is: the
    build then compiles the kernels rather than reuse the working tree's cache."""
    src = dest.with_name(dest.name + "-src")
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns("__pycache__", ".git", ".venv", "results", "dist", "build"))
    env = dict(os.environ, QUADATTITUDE_NO_PRECOMPILE="0" if precompile else "1")
    env.pop("NUMBA_CACHE_DIR", None)
    t0 = time.perf_counter()
    run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q", "-w", str(dest)], env=env)
    (wheel,) = dest.glob("quadattitude-*.whl")
    return wheel, time.perf_counter() - t0


def make_venv(path: Path, wheel: Path) -> Path:
    run([sys.executable, "-m", "venv", str(path)])
    py = path / "bin" / "python"
    run([str(py), "-m", "pip", "install", "-q", str(wheel)])
    return py


def site_packages(py: Path) -> str:
    return run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()


def timed_sweep(py: Path, out: Path, home: Path, mpl: Path, read_only: str | None = None) -> float:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "PYTHONPATH")}
    env.update(HOME=str(home), MPLCONFIGDIR=str(mpl))
    cmd = [str(py), "-m", "quadattitude.cli", "sweep", "--out", str(out), "--quiet"]
    if read_only:
        script = f'mount --bind "{read_only}" "{read_only}" && mount -o remount,bind,ro "{read_only}" && exec "$@"'
        cmd = ["unshare", "-m", "sh", "-c", script, "sh", *cmd]
    t0 = time.perf_counter()
    run(cmd, env=env, cwd=out.parent)
    return time.perf_counter() - t0


def can_mount_read_only() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount --bind /tmp /tmp && mount -o remount,bind,ro /tmp"], capture_output=True)
    return probe.returncode == 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    ro_ok = can_mount_read_only()
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        wheels, build_s, pys = {}, {}, {}
        for kind, pre in (("shipped", True), ("baseline", False)):
            wheels[kind], build_s[kind] = build_wheel(tmp / f"dist-{kind}", pre)
            pys[kind] = make_venv(tmp / f"venv-{kind}", wheels[kind])
        mpl = tmp / "mpl"
        timed_sweep(pys["shipped"], tmp / "mpl-warm-up", tmp / "home-mpl", mpl)  # matplotlib's font cache, once
        first: dict[str, list[float]] = {"shipped": [], "baseline": [], "read-only": []}
        warm: dict[str, list[float]] = {"shipped": [], "baseline": [], "read-only": []}
        n = 0
        for i in range(args.repeat):
            for kind in ("baseline", "shipped", "read-only"):
                if kind == "read-only" and not ro_ok:
                    continue
                wheel_kind = "baseline" if kind == "baseline" else "shipped"
                py = pys[wheel_kind]
                # what earlier runs wrote into the package (numba's cache) is not in pip's RECORD:
                # remove the whole directory so that the reinstall is as fresh as a first install
                shutil.rmtree(Path(site_packages(py)) / "quadattitude")
                run([str(py), "-m", "pip", "install", "-q", "--force-reinstall", "--no-deps", str(wheels[wheel_kind])])
                n += 1
                home = tmp / f"home{n}"
                home.mkdir()
                ro = site_packages(py) if kind == "read-only" else None
                first[kind].append(timed_sweep(py, tmp / f"out{n}a", home, mpl, read_only=ro))
                warm[kind].append(timed_sweep(py, tmp / f"out{n}b", home, mpl, read_only=ro))
            print(f"run {i + 1}/{args.repeat} done", file=sys.stderr, flush=True)
    import numba

    print(f"numba {numba.__version__}; {args.repeat} runs; wheel build: shipped {build_s['shipped']:.1f} s, "
          f"baseline (QUADATTITUDE_NO_PRECOMPILE=1) {build_s['baseline']:.1f} s\n")
    print("| install | first run (s) | warm run (s) | first / warm, per pair | target | met |")
    print("|---|---|---|---|---|---|")
    labels = {
        "baseline": "fresh install, wheel without compiled kernels (the baseline)",
        "shipped": "fresh install, wheel as shipped",
        "read-only": "read-only install (site-packages mounted read-only), new HOME",
    }
    for kind in ("baseline", "shipped", "read-only"):
        if not first[kind]:
            print(f"| {labels[kind]} | not measured: needs root and unshare -m | | | <= 1.3 | |")
            continue
        ratios = [a / b for a, b in zip(first[kind], warm[kind])]
        target = "(baseline)" if kind == "baseline" else "<= 1.3"
        met = "" if kind == "baseline" else ("yes" if statistics.median(ratios) <= 1.3 else "no")
        print(f"| {labels[kind]} | {spread(first[kind], '.2f')} | {spread(warm[kind], '.2f')} | **{spread(ratios)}** | {target} | {met} |")


if __name__ == "__main__":
    main()

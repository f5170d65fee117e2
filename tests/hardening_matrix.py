#!/usr/bin/env python3
"""The hardening case matrix: hostile and careless-user cases against the CLI and the library.

What it is
    A script (not a pytest module) that re-runs the classes of the hardening review and counts, per
    class, how many cases behave as the project's rule requires:

    * bad input gets a clear error: exactly ONE line on stderr, exit code 2, the option and the
      value named, no Python traceback, nothing already written overwritten (files that
      existed before are byte-identical after) and no new output files;
    * a good input still works (exit 0);
    * a diverging simulation is a row with its reason, not a crash.

    Library cases (a Python snippet in a subprocess) must raise a clear ValueError/TypeError
    (not KeyError/AttributeError, no hang).

    Classes: 0 good input (normal use still works), 1 code execution from a policy
    directory, 2 scenario names used as paths, 3 physics the integrator cannot do, 4 rows that
    misstate conditions (tuned.json), 5 buggy controllers (plugins), 6 work lost /
    half-written files, 7 hangs, 8 tracebacks, 9 minor (empty list items, pipes, help text,
    overflow warnings).

    Every case runs in its own fresh temporary directory (the working directory of the
    subprocess, also on its PYTHONPATH for the plugin modules the case writes), with a
    timeout (a timeout is a failure). The script never touches the repository; it reads the
    shipped tuned files under quadattitude/tuned/bench-2/ to build its tuned.json variants.

How to run it
    python tests/hardening_matrix.py            # every class
    python tests/hardening_matrix.py --class 2  # one class (repeatable, or 2,5)
    ... --case tuned      # only the cases whose name contains "tuned"
    ... --list            # list the cases, run nothing
    ... -v                # print every case's outcome as it runs

    The CLI is the ``quadattitude`` next to this interpreter (else ``python -m quadattitude.cli``).
    Cases run one at a time and are kept small (horizons of 1-5 s, random:2 starts, --jobs 1):
    the whole matrix takes a few minutes on two busy cores. Exit status: 0 when every selected
    case is fine, 1 otherwise.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import pickle
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
TUNED_DIR = ROOT / "quadattitude" / "tuned" / "bench-2"
_EXE = Path(sys.executable).parent / "quadattitude"
CLI: list[str] = [str(_EXE)] if _EXE.exists() else [sys.executable, "-m", "quadattitude.cli"]
DEFAULT_TIMEOUT = 60.0
CLASS_NAMES = {
    0: "good input still works",
    1: "code execution from a policy dir",
    2: "scenario names used as paths",
    3: "physics the integrator cannot do",
    4: "rows that misstate conditions",
    5: "buggy controllers (plugins)",
    6: "work lost / half-written files",
    7: "hangs",
    8: "tracebacks",
    9: "minor",
}
MARKER = "MARKER"  # the file a crafted pickle would create if it were ever loaded

# small, fast options shared by many cases
SWEEP_SMALL = ["--delays", "0.1", "--inertia-scales", "1", "--initial", "random:2", "--horizon", "1", "--jobs", "1", "--quiet"]
BENCH_SMALL = ["--delays", "0.1", "--initial", "random:2", "--jobs", "1", "--quiet"]
EPISODE_SMALL = ["--delay", "0.1", "--horizon", "1", "--no-plot"]
TUNE_SMALL = ["--budget", "2", "--initial", "random:2", "--delays", "0.1", "--horizon", "1", "--jobs", "1", "--quiet"]


# ------------------------------------------------------------------------------------------
# the case record, a run's observations, and running one case
# ------------------------------------------------------------------------------------------


@dataclass
class Run:
    """What one case did: exit code (None = timed out), output, time, files before and after."""

    rc: int | None
    out: str
    err: str
    secs: float
    before: dict[str, str] = field(default_factory=dict)
    after: dict[str, str] = field(default_factory=dict)
    dirs_before: set[str] = field(default_factory=set)
    dirs_after: set[str] = field(default_factory=set)
    extra: dict[str, Any] = field(default_factory=dict)  # what a custom runner measured

    def result(self) -> dict[str, Any]:
        """The RESULT record a Python snippet printed (library cases)."""
        for line in reversed(self.out.splitlines()):
            if line.startswith("RESULT "):
                return json.loads(line[len("RESULT "):])
        return {}


Check = Callable[[Run, Path], list[str]]  # -> the problems (empty: fine)


@dataclass
class Case:
    cls: int
    name: str
    expect: str
    argv: list[str] | None = None  # CLI arguments after `quadattitude`; "{tmp}" is the case directory
    py: str | None = None  # or a Python snippet (see PY_WRAPPER: it may fill the dict `res`)
    setup: Callable[[Path], None] | None = None
    check: Check | None = None
    timeout: float = DEFAULT_TIMEOUT
    runner: Callable[[Case, Path], Run] | None = None  # a custom run (signals, servers, pipes)
    shell: str | None = None  # or a shell command line ("quadattitude" is the CLI)
    beyond: bool = False  # a case beyond the review's original list (an adjacent path probed the same way)


PY_WRAPPER = """
import json, sys
res = {}
try:
    exec(compile(SNIPPET, "<case>", "exec"), {"res": res, "__name__": "__case__"})
    res.setdefault("raised", None)
except BaseException as exc:
    res["raised"] = type(exc).__name__
    res["msg_lines"] = len(str(exc).strip().splitlines())
    res["msg"] = " ".join(str(exc).split())[:600]
print("RESULT " + json.dumps(res, default=str))
"""


def snapshot(root: Path) -> tuple[dict[str, str], set[str]]:
    """sha256 of every file under ``root`` and the set of its directories (``__pycache__`` skipped)."""
    files: dict[str, str] = {}
    dirs: set[str] = set()
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d != "__pycache__"]
        rel = os.path.relpath(dirpath, root)
        if rel != ".":
            dirs.add(rel)
        for f in filenames:
            p = Path(dirpath) / f
            try:
                files[os.path.relpath(p, root)] = hashlib.sha256(p.read_bytes()).hexdigest()
            except OSError:
                files[os.path.relpath(p, root)] = "(unreadable)"
    return files, dirs


def case_env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tmp) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _fill(args: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in args]


def run_process(cmd: list[str] | str, tmp: Path, timeout: float, shell: bool = False) -> tuple[int | None, str, str, float]:
    """Run ``cmd`` in ``tmp`` (its own session, so a timeout ends the whole tree it started)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=tmp, env=case_env(tmp), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, shell=shell, executable="/bin/bash" if shell else None)
    try:
        out, err = p.communicate(timeout=timeout)
        rc: int | None = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)  # the process group this case started
        out, err = p.communicate()
        rc = None
    return rc, out, err, time.perf_counter() - t0


def default_runner(case: Case, tmp: Path) -> Run:
    before, dirs_before = snapshot(tmp)
    if case.argv is not None:
        rc, out, err, secs = run_process(CLI + _fill(case.argv, tmp), tmp, case.timeout)
    elif case.py is not None:
        code = f"SNIPPET = {textwrap.dedent(case.py)!r}\n" + PY_WRAPPER
        rc, out, err, secs = run_process([sys.executable, "-c", code], tmp, case.timeout)
    else:
        assert case.shell is not None
        line = case.shell.replace("quadattitude", " ".join(CLI)).replace("{tmp}", str(tmp))
        rc, out, err, secs = run_process(line, tmp, case.timeout, shell=True)
    after, dirs_after = snapshot(tmp)
    return Run(rc, out, err, secs, before, after, dirs_before, dirs_after)


# ------------------------------------------------------------------------------------------
# checks: each returns a list of problems
# ------------------------------------------------------------------------------------------


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _needles(text: str, needles: tuple[Any, ...]) -> list[str]:
    """Each needle (a string, or a tuple of alternatives) must appear in ``text``."""
    missing = []
    for n in needles:
        alts = n if isinstance(n, tuple) else (n,)
        if not any(a in text for a in alts):
            missing.append(" or ".join(repr(a) for a in alts))
    return [f"message does not name {m}" for m in missing]


def _files_problems(r: Run, tmp: Path, allow_new: bool = False, no_new_dirs: bool = False) -> list[str]:
    probs = []
    changed = [f for f, h in r.before.items() if r.after.get(f) != h]
    if changed:
        probs.append(f"existing file(s) changed or removed: {', '.join(sorted(changed))}")
    if not allow_new:
        new = sorted(set(r.after) - set(r.before))
        if new:
            probs.append(f"new file(s) written: {', '.join(new[:6])}{' ...' if len(new) > 6 else ''}")
    if no_new_dirs:
        new_dirs = sorted(r.dirs_after - r.dirs_before)
        if new_dirs:
            probs.append(f"new director(y/ies) created: {', '.join(new_dirs[:6])}")
    if (tmp / MARKER).exists():
        probs.append("the crafted pickle RAN (marker file created)")
    return probs


def _common(r: Run) -> list[str]:
    if r.rc is None:
        return [f"timed out after {r.secs:.0f} s"]
    probs = []
    if "Traceback (most recent call last)" in r.err:
        probs.append("printed a Python traceback")
    return probs


def refused(*needles: Any, no_new_dirs: bool = False, extra: Check | None = None) -> Check:
    """A one-line refusal: exit 2, one stderr line naming ``needles``, files untouched, nothing new."""

    def check(r: Run, tmp: Path) -> list[str]:
        probs = _common(r)
        if r.rc is None:  # what the run left when it was killed at the timeout
            return probs + [f"after the kill: {p}" for p in _files_problems(r, tmp, no_new_dirs=no_new_dirs)]
        if r.rc != 2:
            probs.append(f"exit code {r.rc}, not 2")
        n = len(_lines(r.err))
        if n != 1:
            probs.append(f"{n} lines on stderr, not 1")
        probs += _needles(r.err, needles)
        probs += _files_problems(r, tmp, no_new_dirs=no_new_dirs)
        if extra is not None:
            probs += extra(r, tmp)
        return probs

    return check


def works(*predicates: Check) -> Check:
    """Exit 0, no traceback, and every predicate satisfied."""

    def check(r: Run, tmp: Path) -> list[str]:
        probs = _common(r)
        if r.rc is None:
            return probs
        if r.rc != 0:
            probs.append(f"exit code {r.rc}, not 0")
        if (tmp / MARKER).exists():
            probs.append("the crafted pickle RAN (marker file created)")
        if not probs:
            for p in predicates:
                probs += p(r, tmp)
        return probs

    return check


def row_or_refusal(csv_name: str, controller: str, needle: str = "") -> Check:
    """A buggy controller in a sweep: exit 0 with its rows diverged with a reason (``needle`` in
    it) and lee's rows kept, or a clear one-line refusal (exit 2) naming the controller and
    leaving nothing behind."""

    def check(r: Run, tmp: Path) -> list[str]:
        probs = _common(r)
        if r.rc is None:
            return probs
        if r.rc == 2:
            n = len(_lines(r.err))
            if n != 1:
                probs.append(f"{n} lines on stderr, not 1")
            probs += _needles(r.err, (controller,))
            return probs + _files_problems(r, tmp, no_new_dirs=True)
        if r.rc != 0:
            return probs + [f"exit code {r.rc}, neither 0 (rows) nor 2 (refusal)"] + _files_problems(r, tmp, no_new_dirs=True)
        p = tmp / csv_name
        if not p.exists():
            return probs + [f"{csv_name} was not written"]
        rs = csv_rows(p)
        mine = [x for x in rs if x["controller"] == controller]
        lee = [x for x in rs if x["controller"] == "lee"]
        if not mine or any(not (x["diverged"] == "true" and x["reason"] and needle in x["reason"]) for x in mine):
            probs.append(f"{controller} rows not diverged with a reason{f' naming {needle!r}' if needle else ''}: "
                         f"{[(x['diverged'], x['reason']) for x in mine]}")
        if len(lee) != 2 or any(x["diverged"] != "false" or x["reason"] for x in lee):
            probs.append(f"lee rows not kept: {[(x['diverged'], x['reason']) for x in lee]}")
        return probs

    return check


def lib_refused(*needles: Any, types: tuple[str, ...] = ("ValueError", "TypeError")) -> Check:
    """The snippet raised a clear ``types`` exception, on one line, naming ``needles``; nothing written."""

    def check(r: Run, tmp: Path) -> list[str]:
        probs = _common(r)
        if r.rc is None:
            return probs + _files_problems(r, tmp)
        res = r.result()
        if not res:
            return probs + [f"the snippet did not finish (exit {r.rc})"]
        if res.get("raised") is None:
            probs.append("nothing was raised")
        elif res["raised"] not in types:
            probs.append(f"raised {res['raised']}: {res.get('msg', '')[:160]}, not {' or '.join(types)}")
        else:
            if res.get("msg_lines", 1) > 1:
                probs.append(f"message has {res['msg_lines']} lines")
            probs += _needles(res.get("msg", ""), needles)
        probs += _files_problems(r, tmp)
        return probs

    return check


def lib_ok(*predicates: Callable[[dict[str, Any]], list[str]]) -> Check:
    def check(r: Run, tmp: Path) -> list[str]:
        probs = _common(r)
        if r.rc is None:
            return probs
        res = r.result()
        if not res:
            return probs + [f"the snippet did not finish (exit {r.rc}): {(_lines(r.err) or [''])[-1][:160]}"]
        if res.get("raised") is not None:
            return probs + [f"raised {res['raised']}: {res.get('msg', '')[:200]}"]
        for p in predicates:
            probs += p(res)
        return probs

    return check


def no_stderr_noise(*words: str) -> Check:
    def check(r: Run, tmp: Path) -> list[str]:
        probs = _common(r)
        for w in words:
            if w in r.err:
                probs.append(f"stderr contains {w!r}")
        return probs

    return check


# predicates on a run's files / outputs


def csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def has_files(*names: str) -> Check:
    def check(r: Run, tmp: Path) -> list[str]:
        return [f"{n} was not written" for n in names if not (tmp / n).exists()]

    return check


def rows_where(csv_name: str, want: Callable[[list[dict[str, str]]], list[str]]) -> Check:
    def check(r: Run, tmp: Path) -> list[str]:
        p = tmp / csv_name
        if not p.exists():
            return [f"{csv_name} was not written"]
        return want(csv_rows(p))

    return check


def json_out(want: Callable[[Any], list[str]]) -> Check:
    def check(r: Run, tmp: Path) -> list[str]:
        try:
            data = json.loads(r.out)
        except ValueError as exc:
            return [f"stdout is not JSON: {exc}"]
        return want(data)

    return check


# ------------------------------------------------------------------------------------------
# files the cases write into their directory
# ------------------------------------------------------------------------------------------


class _Marker:
    """Unpickling this creates the marker file (``open(path, "w")``): proof that a pickle ran."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self) -> Any:
        return (open, (self.path, "w"))


def write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p


POLICY_META = {"format": "quadattitude-policy/1", "algo": "ppo", "activation": "tanh", "net_arch": [16], "control_period_s": 0.01,
               "decisions_in_flight": 10, "torque_scale_Nm": 1.0, "obs_dim": 42, "obs_epsilon": 1e-8, "obs_clip": 10.0}


def _pickles(tmp: Path, pol: Path) -> None:
    """vecnormalize.pkl and model.zip (a raw pickle, and a zip holding one) that would create the marker."""
    pol.mkdir(parents=True, exist_ok=True)
    payload = pickle.dumps(_Marker(str(tmp / MARKER)))
    (pol / "vecnormalize.pkl").write_bytes(payload)
    with zipfile.ZipFile(pol / "model.zip", "w") as z:  # SB3's layout: a zip with pickled members
        z.writestr("data.pkl", payload)
        z.writestr("policy.pth", payload)
    (pol / "raw_model.zip").write_bytes(payload)


def sb3_pickles_only(tmp: Path) -> None:
    _pickles(tmp, tmp / "pol")


def sb3_pickles_and_json(tmp: Path) -> None:
    _pickles(tmp, tmp / "pol")
    (tmp / "pol" / "policy.json").write_text(json.dumps(POLICY_META))


def _npz(path: Path, **arrays: bytes) -> None:
    """A .npz written by hand (a zip of .npy files), without numpy in this process."""
    with zipfile.ZipFile(path, "w") as z:
        for name, blob in arrays.items():
            z.writestr(f"{name}.npy", blob)


def _npy_float(n: int) -> bytes:
    """A float64 vector of n zeros in .npy format 1.0."""
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (%d,), }" % n
    header += " " * (64 - (10 + len(header) + 1) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + b"\x00" * (8 * n)


def sb3_smuggled_npz(tmp: Path) -> None:
    """policy.npz whose obs_mean is an object array (a pickle inside the .npy)."""
    _pickles(tmp, tmp / "pol")
    (tmp / "pol" / "policy.json").write_text(json.dumps(POLICY_META))
    payload = pickle.dumps([_Marker(str(tmp / MARKER))], protocol=3)
    header = "{'descr': '|O', 'fortran_order': False, 'shape': (1,), }"
    header += " " * (64 - (10 + len(header) + 1) % 64) + "\n"
    npy = b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + payload
    _npz(tmp / "pol" / "policy.npz", obs_mean=npy, obs_var=_npy_float(42))


def sb3_complete(tmp: Path, meta: dict[str, Any] | None = None) -> None:
    """A directory that reads as data (policy.json, policy.npz), next to the crafted pickles."""
    _pickles(tmp, tmp / "pol")
    (tmp / "pol" / "policy.json").write_text(json.dumps(POLICY_META if meta is None else meta))
    _npz(tmp / "pol" / "policy.npz", obs_mean=_npy_float(42), obs_var=_npy_float(42), **{"state/w": _npy_float(16)})


def sb3_no_period(tmp: Path) -> None:
    sb3_complete(tmp, {k: v for k, v in POLICY_META.items() if k != "control_period_s"})


BUGPLUG = '''
"""Buggy controllers for the hardening matrix."""
import numpy as np
import quadattitude as qa


class Broadcast:  # one vehicle's torque for a whole batch
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body): return np.zeros(3)


class NaNs:
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body): return np.full((len(R), 3), np.nan)


class Edits:  # edits its input in place, returns zeros
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body):
        omega_body *= 0.5
        return np.zeros((len(R), 3))


class Zero:
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body): return np.zeros((len(R), 3))


class Raises:  # fails mid-episode
    def __init__(self): self.k = 0
    def reset(self, torque_history=None): self.k = 0
    def __call__(self, R, omega_body):
        self.k += 1
        if self.k > 100:
            raise RuntimeError("boom at step 101")
        return np.zeros((len(R), 3))


class AnyOpts:  # a factory taking **options
    def __init__(self, **options): self.options = options
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body): return -float(self.options.get("gain", 1.0)) * np.asarray(omega_body)


class BadInit:  # its constructor fails
    def __init__(self): raise RuntimeError("no hardware found")
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body): return np.zeros((len(R), 3))


class BadReset:  # its reset fails
    def reset(self, torque_history=None): raise RuntimeError("reset failed")
    def __call__(self, R, omega_body): return np.zeros((len(R), 3))


class Strings:  # returns text, not numbers
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body): return [["a", "b", "c"]] * len(R)


class Wide:  # returns (B, 4)
    def reset(self, torque_history=None): pass
    def __call__(self, R, omega_body): return np.zeros((len(R), 4))


for _name, _f in [("bug-broadcast", Broadcast), ("bug-nan", NaNs), ("bug-edits", Edits), ("bug-zero", Zero), ("bug-raises", Raises),
                  ("bug-init", BadInit), ("bug-reset", BadReset), ("bug-strings", Strings), ("bug-wide", Wide)]:
    qa.register(_name, _f, options=[])
qa.register("anyopts", AnyOpts)
'''


def plugins(tmp: Path) -> None:
    write(tmp, "bugplug.py", BUGPLUG)
    write(tmp, "exits_plugin.py", "import sys\nsys.exit(0)\n")
    write(tmp, "exits3_plugin.py", "raise SystemExit(3)\n")
    write(tmp, "baddep_plugin.py", "import quadattitude_no_such_dependency\n")
    write(tmp, "shadow_plugin.py", "import quadattitude as qa\nqa.register('lee', qa.Lee, overwrite=True)\n")
    write(tmp, "shadow_ok_plugin.py", "import quadattitude as qa\nqa.register('lee', qa.Lee, overwrite=True, shadow_builtin=True)\n")


DEEP_JSON = "[" * 100_000 + "]" * 100_000  # valid JSON, nested past Python's recursion limit


def toml(text: str, name: str = "scenario.toml") -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        write(tmp, name, text + "\n")

    return setup


def setups(*fns: Callable[[Path], None]) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        for f in fns:
            f(tmp)

    return setup


# tuned.json variants, built from a shipped file ------------------------------------------


def _fingerprint(record: dict[str, Any]) -> str:
    """quadattitude.plant.scenario.fingerprint_of(defining_fields(record)), restated here."""
    defining = {k: v for k, v in record.items() if k not in ("description", "band_reason", "sources")}
    return hashlib.sha256(json.dumps(defining, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def _shipped(controller: str = "predictor", scenario: str = "rotors") -> dict[str, Any]:
    return json.loads((TUNED_DIR / f"{controller}-{scenario}.json").read_text())


def tuned_variant(kind: str) -> Callable[[Path], None]:
    """tuned.json (the shipped predictor-rotors.json, changed as ``kind`` says) into the case directory."""

    def setup(tmp: Path) -> None:
        d = _shipped()
        if kind == "shipped":
            pass
        elif kind == "delay_model":  # the options claim a D_hat the run defines
            d["delays"][1]["options"]["delay_model"] = 0.3
        elif kind == "duplicate":  # two entries for D = 0.1 s, with different options
            e = json.loads(json.dumps(d["delays"][1]))
            e["options"]["k_R"] = 9.0
            d["delays"].append(e)
        elif kind == "other_world":  # made in realistic (record and fingerprint consistent)
            d["scenario"] = _shipped("predictor", "realistic")["scenario"]
            d["fingerprint"] = _fingerprint(d["scenario"])
        elif kind == "other_definition":  # a 'rotors' of another definition, fingerprint consistent
            d["scenario"]["motor_tau_s"] = 0.02
            d["fingerprint"] = _fingerprint(d["scenario"])
        elif kind == "fingerprint_edited":  # fingerprint no longer that of its record
            d["fingerprint"] = "0123456789abcdef"
        elif kind == "no_fingerprint_changed":  # an older file without fingerprint, scenario changed
            del d["fingerprint"]
            d["scenario"]["torque_limit_Nm"] = 0.5
        elif kind == "unknown_option":  # an option the controller does not declare
            d["delays"][1]["options"]["bogus"] = 1.0
        else:
            raise AssertionError(kind)
        write(tmp, "tuned.json", json.dumps(d, indent=1))

    return setup


# ------------------------------------------------------------------------------------------
# custom runners: signals, servers, pipes
# ------------------------------------------------------------------------------------------


def _line_count(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except OSError:
        return 0


def interrupt_then_resume(args: list[str], progress_file: str, min_lines: int, compare: Callable[[Path, Path], list[str]],
                          sig: int = signal.SIGINT) -> Callable[[Case, Path], Run]:
    """Start ``args`` --out run, send ``sig`` to its process group (SIGINT: Ctrl-C; SIGKILL: a
    kill -9 of the whole run) once ``progress_file`` has ``min_lines`` lines, then ``--resume``
    it; then the same run uninterrupted into --out fresh, and ``compare(run_dir, fresh_dir)``."""

    def runner(case: Case, tmp: Path) -> Run:
        t0 = time.perf_counter()
        extra: dict[str, Any] = {"problems": []}
        probs = extra["problems"]
        p = subprocess.Popen(CLI + args + ["--out", "run"], cwd=tmp, env=case_env(tmp), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
        deadline = time.monotonic() + 60
        while p.poll() is None and _line_count(tmp / "run" / progress_file) < min_lines and time.monotonic() < deadline:
            time.sleep(0.02)
        if p.poll() is None:
            os.killpg(p.pid, sig)  # the process group of the run this case started
            extra["interrupted_at_lines"] = _line_count(tmp / "run" / progress_file)
        else:
            probs.append("could not interrupt: the run ended first (harness: make it longer)")
        try:
            _, err1 = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            _, err1 = p.communicate()
            probs.append("the interrupted run did not stop within 30 s of SIGINT")
        extra["interrupted_rc"] = p.returncode
        extra["interrupted_stderr"] = " | ".join(_lines(err1)[:2])[:200]
        if sig == signal.SIGKILL:
            err1 = ""  # a killed run says nothing; only the resume matters
        if "Traceback (most recent call last)" in err1:
            probs.append("the interrupted run printed a traceback: " + " | ".join(_lines(err1)[:2])[:200])
        if len(_lines(err1)) > 1:
            probs.append(f"the interrupted run printed {len(_lines(err1))} stderr lines: " + " | ".join(_lines(err1)[:2])[:200])
        rc, out, err, _ = run_process(CLI + args + ["--out", "run", "--resume"], tmp, 120)
        if rc != 0:
            probs.append(f"--resume exited {rc}: " + " | ".join(_lines(err)[:2])[:240])
        rc2, _, err2, _ = run_process(CLI + args + ["--out", "fresh"], tmp, 120)
        if rc2 != 0:
            probs.append(f"the uninterrupted reference run exited {rc2}: " + " | ".join(_lines(err2)[:2])[:200])
        if rc == 0 and rc2 == 0:
            probs += compare(tmp / "run", tmp / "fresh")
        return Run(rc, out, err, time.perf_counter() - t0, extra=extra)

    return runner


def interrupted_fine(r: Run, tmp: Path) -> list[str]:
    return (_common(r) if r.rc is None else []) + list(r.extra.get("problems", []))


def same_tuned(a: Path, b: Path) -> list[str]:
    try:
        ta, tb = json.loads((a / "tuned.json").read_text()), json.loads((b / "tuned.json").read_text())
    except (OSError, ValueError) as exc:
        return [f"tuned.json missing or not JSON after --resume: {exc}"]
    return [] if ta == tb else ["the resumed tuned.json differs from the uninterrupted run's"]


def same_sweep(a: Path, b: Path) -> list[str]:
    def rows(p: Path) -> list[tuple]:
        return sorted(tuple((k, v) for k, v in r.items() if k != "wall_s") for r in csv_rows(p / "results.csv"))

    try:
        ra, rb = rows(a), rows(b)
    except OSError as exc:
        return [f"results.csv missing after --resume: {exc}"]
    probs = []
    if len({dict(r)["episode"] for r in ra}) != len(ra):
        probs.append("the resumed results.csv repeats an episode")
    if ra != rb:
        probs.append(f"the resumed results.csv ({len(ra)} rows) differs from the uninterrupted run's ({len(rb)} rows)")
    return probs


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def with_http_server(args: list[str]) -> Callable[[Case, Path], Run]:
    """Run ``args`` ("{port}" filled in) while `python -m http.server` listens on a free port."""

    def runner(case: Case, tmp: Path) -> Run:
        port = _free_port()
        server = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"], cwd=tempfile.gettempdir(),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            for _ in range(200):  # until it accepts connections
                try:
                    socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                    break
                except OSError:
                    time.sleep(0.05)
            c = Case(case.cls, case.name, case.expect, argv=[a.replace("{port}", str(port)) for a in args], timeout=case.timeout)
            return default_runner(c, tmp)
        finally:
            server.terminate()
            server.wait(timeout=10)

    return runner


def with_silent_listener(args: list[str]) -> Callable[[Case, Path], Run]:
    """Run ``args`` while a socket listens on "{port}" and never answers."""

    def runner(case: Case, tmp: Path) -> Run:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            s.listen(8)
            port = s.getsockname()[1]
            c = Case(case.cls, case.name, case.expect, argv=[a.replace("{port}", str(port)) for a in args], timeout=case.timeout)
            return default_runner(c, tmp)

    return runner


def with_fake_h2_server(args: list[str]) -> Callable[[Case, Path], Run]:
    """Run ``args`` while a server on "{port}" answers the HTTP/2 preface with a SETTINGS frame
    (as any gRPC service would) and then says nothing more: an address of something that is
    not Ray but speaks its transport."""
    import threading

    def runner(case: Case, tmp: Path) -> Run:
        stop = threading.Event()
        srv = socket.socket()
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        srv.bind(("127.0.0.1", 0))
        srv.listen(16)
        srv.settimeout(0.2)
        port = srv.getsockname()[1]
        conns: list[socket.socket] = []

        def serve() -> None:
            while not stop.is_set():
                try:
                    conn, _ = srv.accept()
                except OSError:
                    continue
                conns.append(conn)
                try:
                    conn.sendall(b"\x00\x00\x00\x04\x00\x00\x00\x00\x00")  # an empty SETTINGS frame
                except OSError:
                    pass

        th = threading.Thread(target=serve, daemon=True)
        th.start()
        try:
            c = Case(case.cls, case.name, case.expect, argv=[a.replace("{port}", str(port)) for a in args], timeout=case.timeout)
            return default_runner(c, tmp)
        finally:
            stop.set()
            th.join(timeout=5)
            for conn in conns:
                conn.close()
            srv.close()

    return runner


def with_closed_port(args: list[str]) -> Callable[[Case, Path], Run]:
    def runner(case: Case, tmp: Path) -> Run:
        port = _free_port()  # bound and released: nothing listens there
        c = Case(case.cls, case.name, case.expect, argv=[a.replace("{port}", str(port)) for a in args], timeout=case.timeout)
        return default_runner(c, tmp)

    return runner


def within(seconds: float, inner: Check) -> Check:
    def check(r: Run, tmp: Path) -> list[str]:
        probs = inner(r, tmp)
        if r.rc is not None and r.secs > seconds:
            probs.append(f"took {r.secs:.1f} s, more than {seconds:g} s")
        return probs

    return check


# setups that run a first command (its output is then the user's existing work)


def prior(*argv: str, stdout_to: str | None = None) -> Callable[[Path], None]:
    """Run a first command (``stdout_to``: keep its output in that file of the case directory)."""

    def setup(tmp: Path) -> None:
        rc, out, err, _ = run_process(CLI + list(argv), tmp, 120)
        if rc != 0:
            raise RuntimeError(f"setup command failed ({rc}): {' | '.join(_lines(err)[:2])}")
        if stdout_to is not None:
            write(tmp, stdout_to, out)

    return setup


def same_plant_as_zero(r: Run, tmp: Path) -> list[str]:
    """The episode of a controller that edits omega in place and returns zeros left the plant
    as zero torque does: same final rate, or it ended (diverged) with its reason."""
    zero = json.loads((tmp / "zero.json").read_text())
    try:
        d = json.loads(r.out)
    except ValueError as exc:
        return [f"stdout is not JSON: {exc}"]
    if d["diverged"]:
        return [] if d["reason"] else ["ended without a reason"]
    if abs(d["final_rate"] - zero["final_rate"]) > 1e-12:
        return [f"final rate {d['final_rate']} differs from the zero-torque run's {zero['final_rate']}: the edit reached the plant"]
    return []


# ------------------------------------------------------------------------------------------
# the cases
# ------------------------------------------------------------------------------------------


def cases() -> list[Case]:
    C: list[Case] = []

    def add(cls: int, name: str, expect: str, **kw: Any) -> None:
        C.append(Case(cls, name, expect, **kw))

    ONE_LINE = "one-line refusal, exit 2, nothing written"
    fast = 15.0

    # -- 0: good input still works ----------------------------------------------------------
    add(0, "episode lee D=0.1", "exit 0", argv=["episode", "--controller", "lee", *EPISODE_SMALL], check=works())
    add(0, "episode predictor --json", "exit 0, JSON metrics, not diverged",
        argv=["episode", "--controller", "predictor", *EPISODE_SMALL, "--json"],
        check=works(json_out(lambda d: [] if d.get("diverged") is False else [f"diverged: {d.get('reason')}"])))
    add(0, "sweep lee,predictor small", "exit 0, 4 rows and the reports",
        argv=["sweep", "--controllers", "lee,predictor", *SWEEP_SMALL, "--out", "s"],
        check=works(rows_where("s/results.csv", lambda rs: [] if len(rs) == 4 else [f"{len(rs)} rows, not 4"]),
                    has_files("s/summary.md", "s/config.json", "s/heatmap_settling.png")))
    add(0, "diverging sim is a row with its reason", "exit 0, lee at D = 0.2 s: diverged rows with a reason",
        argv=["sweep", "--controllers", "lee", "--delays", "0.2", "--inertia-scales", "1", "--horizon", "5", "--jobs", "1", "--quiet", "--out", "s"],
        check=works(rows_where("s/results.csv", lambda rs: [] if rs and all(r["diverged"] == "true" and r["reason"] for r in rs)
                                else [f"rows: {[(r['diverged'], r['reason']) for r in rs]}"])))
    add(0, "sweep absurd gains 1e6,1e6", "exit 0, every diverged row has its reason",
        argv=["sweep", "--controllers", "lee", "--gains", "1e6,1e6", *SWEEP_SMALL, "--out", "s"],
        check=works(rows_where("s/results.csv", lambda rs: [] if len(rs) == 2 and all(r["diverged"] == "false" or r["reason"] for r in rs)
                                else [f"rows: {[(r['diverged'], r['reason']) for r in rs]}"])))
    add(0, "bench small custom", "exit 0, score card written",
        argv=["bench", "--controllers", "lee,predictor", "--scenarios", "rotors", *BENCH_SMALL, "--out", "b"],
        check=works(has_files("b/scorecard.md", "b/scorecard.json", "b/scorecard.png")), timeout=120)
    add(0, "scenarios --json parses", "exit 0, JSON", argv=["scenarios", "--json"],
        check=works(json_out(lambda d: [] if len(d) >= 7 else ["fewer than 7 scenarios"])))
    add(0, "tune small", "exit 0, tuned.json written", argv=["tune", "--controller", "lee", *TUNE_SMALL, "--out", "t"],
        check=works(has_files("t/tuned.json", "t/tuned.md", "t/evaluations.jsonl")))
    add(0, "library simulate + gym step", "no exception", py="""
        import gymnasium, quadattitude as qa
        from quadattitude.env import ENV_ID
        m = qa.simulate('predictor', 0.1, 0.5).metrics()
        env = gymnasium.make(ENV_ID)
        obs, _ = env.reset(seed=0)
        obs, rew, term, trunc, info = env.step(env.action_space.sample())
        res['ok'] = bool(obs.shape[0] >= 12) and m.diverged is False
        """, check=lib_ok(lambda res: [] if res.get("ok") else ["unexpected result"]))

    # -- 1: code execution from a policy directory -----------------------------------------
    add(1, "episode sb3:DIR (only pickles)", ONE_LINE + ", marker not created", setup=sb3_pickles_only,
        argv=["episode", "--controller", "sb3:pol", *EPISODE_SMALL], check=refused("sb3:pol"))
    add(1, "sweep sb3:DIR (only pickles)", ONE_LINE + ", marker not created", setup=sb3_pickles_only,
        argv=["sweep", "--controllers", "sb3:pol", *SWEEP_SMALL, "--out", "s"], check=refused("sb3:pol", no_new_dirs=True))
    add(1, "bench sb3:DIR (only pickles)", ONE_LINE + ", marker not created", setup=sb3_pickles_only,
        argv=["bench", "--controllers", "sb3:pol", "--scenarios", "rotors", *BENCH_SMALL, "--out", "b"], check=refused("sb3:pol", no_new_dirs=True))
    add(1, "tune sb3:DIR (only pickles)", ONE_LINE + ", marker not created", setup=sb3_pickles_only,
        argv=["tune", "--controller", "sb3:pol", *TUNE_SMALL, "--out", "t"], check=refused("sb3:pol", no_new_dirs=True))
    add(1, "library simulate sb3:DIR (only pickles)", "ValueError, marker not created", setup=sb3_pickles_only,
        py="import quadattitude as qa\nqa.simulate('sb3:pol', 0.1, 0.1)", check=lib_refused("pol"))
    add(1, "episode sb3:DIR policy.json + pickles, no npz", ONE_LINE + ", marker not created", setup=sb3_pickles_and_json,
        argv=["episode", "--controller", "sb3:pol", *EPISODE_SMALL], check=refused("sb3:pol", "policy.npz"))
    add(1, "episode sb3:DIR npz smuggling an object array", ONE_LINE + ", marker not created", setup=sb3_smuggled_npz,
        argv=["episode", "--controller", "sb3:pol", *EPISODE_SMALL], check=refused("sb3:pol", "policy.npz"))
    add(1, "library sb3:DIR npz smuggling an object array", "ValueError, marker not created", setup=sb3_smuggled_npz,
        py="import quadattitude as qa\nqa.simulate('sb3:pol', 0.1, 0.1)", check=lib_refused("policy.npz"))
    add(1, "episode sb3:DIR complete, SB3 not installed", ONE_LINE + " (needs SB3), marker not created", setup=sb3_complete,
        argv=["episode", "--controller", "sb3:pol", *EPISODE_SMALL], check=refused(("Stable-Baselines3", "stable_baselines3")))
    add(1, "episode sb3:missing-dir", ONE_LINE, argv=["episode", "--controller", "sb3:nodir", *EPISODE_SMALL], check=refused("nodir"))

    # -- 2: scenario names used as paths ----------------------------------------------------
    hostile = {
        "../escaped": ('name = "../escaped"', ("../escaped",)),
        "/abs/x": ('name = "/abs/x"', ("/abs/x",)),
        "a/b/c": ('name = "a/b/c"', ("a/b/c",)),
        "paper (built-in)": ('name = "paper"\ntorque_limit_Nm = 1.0', ("'paper'",)),
        "empty": ('name = ""', ("''",)),
        "..": ('name = ".."', ("'..'",)),
        "spaces": ('name = "my scenario"', ("my scenario",)),
        "non-string": ('name = ["x"]', ("['x']",)),
        "base list": ('base = ["paper"]', ("base", "['paper']")),
        "base table": ("base = {x=1}", ("base", "{'x': 1}")),
        "nested array 5000": ("x = " + "[" * 5000 + "]" * 5000, (("deep", "nest", "recurs"),)),
    }
    no_abs = lambda r, t: ["/abs/x exists"] if Path("/abs/x").exists() else []  # noqa: E731
    for label, (text, needles) in hostile.items():
        add(2, f"bench toml {label}", ONE_LINE + ", nothing outside --out", setup=toml(text),
            argv=["bench", "--controllers", "lee", "--scenarios", "scenario.toml", *BENCH_SMALL, "--out", "out"],
            check=refused("scenario.toml", *needles, no_new_dirs=True, extra=no_abs))
    for label in ("../escaped", "/abs/x", "nested array 5000"):
        text, needles = hostile[label]
        add(2, f"sweep toml {label}", ONE_LINE, setup=toml(text),
            argv=["sweep", "--controllers", "lee", "--scenarios", "scenario.toml", *SWEEP_SMALL, "--out", "out"],
            check=refused("scenario.toml", *needles, no_new_dirs=True, extra=no_abs))
    for label in ("../escaped", "nested array 5000"):
        text, needles = hostile[label]
        add(2, f"scenarios FILE {label}", ONE_LINE, setup=toml(text), argv=["scenarios", "scenario.toml"],
            check=refused("scenario.toml", *needles, no_new_dirs=True))
    add(2, "episode toml ../escaped", ONE_LINE, setup=toml(hostile["../escaped"][0]),
        argv=["episode", "--controller", "lee", *EPISODE_SMALL, "--scenario", "scenario.toml"], check=refused("scenario.toml", "../escaped", no_new_dirs=True))
    add(2, "tune toml a/b/c", ONE_LINE, setup=toml(hostile["a/b/c"][0]),
        argv=["tune", "--controller", "lee", *TUNE_SMALL, "--scenario", "scenario.toml", "--out", "t"], check=refused("scenario.toml", "a/b/c", no_new_dirs=True))
    add(2, "bench file paper.toml without a name", ONE_LINE, setup=toml("torque_limit_Nm = 1.0", "paper.toml"),
        argv=["bench", "--controllers", "lee", "--scenarios", "paper.toml", *BENCH_SMALL, "--out", "out"], check=refused("paper.toml", no_new_dirs=True))

    def only_in_out(r: Run, tmp: Path) -> list[str]:
        outside = sorted(f for f in set(r.after) - set(r.before) if not f.startswith("out/"))
        return [f"written outside --out: {outside}"] if outside else []

    add(2, "bench good toml name", "exit 0, out/my-scenario/ and nothing outside --out", setup=toml('base = "rotors"\nname = "my-scenario"'),
        argv=["bench", "--controllers", "lee", "--scenarios", "scenario.toml", *BENCH_SMALL, "--out", "out"],
        check=works(has_files("out/my-scenario/results.csv", "out/scorecard.md"), only_in_out), timeout=120)

    # -- 3: physics the integrator cannot do ------------------------------------------------
    bound = "0.000359"
    for tau, shown in (("0.0003", "0.0003"), ("1e-9", "1e-09")):
        add(3, f"episode toml motor_tau_s={tau}", ONE_LINE + ", the bound given", setup=toml(f"motor_tau_s = {tau}"),
            argv=["episode", "--controller", "lee", *EPISODE_SMALL, "--scenario", "scenario.toml"], check=refused("motor_tau_s", shown, bound))
    add(3, "sweep toml motor_tau_s=0.0003", ONE_LINE + ", the bound given", setup=toml("motor_tau_s = 0.0003"),
        argv=["sweep", "--controllers", "lee", "--scenarios", "scenario.toml", *SWEEP_SMALL, "--out", "s"],
        check=refused("motor_tau_s", "0.0003", bound, no_new_dirs=True))
    add(3, "bench toml motor_tau_s=0.0003", ONE_LINE + ", the bound given", setup=toml("motor_tau_s = 0.0003"),
        argv=["bench", "--controllers", "lee", "--scenarios", "scenario.toml", *BENCH_SMALL, "--out", "b"],
        check=refused("motor_tau_s", "0.0003", bound, no_new_dirs=True))
    add(3, "episode toml motor_tau_s=nan", ONE_LINE, setup=toml("motor_tau_s = nan"),
        argv=["episode", "--controller", "lee", *EPISODE_SMALL, "--scenario", "scenario.toml"], check=refused("motor_tau_s", "nan"))
    add(3, "episode --set predictor-lag.tau_model_s=0.0003", ONE_LINE + ", the bound given",
        argv=["episode", "--controller", "predictor-lag", "--set", "predictor-lag.tau_model_s=0.0003", *EPISODE_SMALL],
        check=refused("tau_model_s", "0.0003", bound))
    add(3, "sweep --set predictor-lag.tau_model_s=0.0003", ONE_LINE + ", the bound given",
        argv=["sweep", "--controllers", "predictor-lag", "--set", "predictor-lag.tau_model_s=0.0003", *SWEEP_SMALL, "--out", "s"],
        check=refused("tau_model_s", "0.0003", bound, no_new_dirs=True))
    add(3, "tune --set predictor-lag.tau_model_s=1e-9", ONE_LINE + ", the bound given",
        argv=["tune", "--controller", "predictor-lag", "--set", "predictor-lag.tau_model_s=1e-9", *TUNE_SMALL, "--out", "t"],
        check=refused("tau_model_s", "1e-09", bound, no_new_dirs=True))
    add(3, "library Scenario(motor_tau_s=0.0003)", "ValueError giving the bound",
        py="import quadattitude as qa\nqa.Scenario(name='x', motor_tau_s=0.0003)", check=lib_refused("motor_tau_s", bound))
    for tau in ("0", "0.0004", "0.05"):
        add(3, f"episode toml motor_tau_s={tau} accepted", "exit 0, predictor not diverged", setup=toml(f'name = "lag"\nmotor_tau_s = {tau}'),
            argv=["episode", "--controller", "predictor", *EPISODE_SMALL, "--scenario", "scenario.toml", "--json"],
            check=works(json_out(lambda d: [] if d.get("diverged") is False else [f"diverged: {d.get('reason')}"])))
    for tau in ("0.0004", "0.05"):
        add(3, f"episode --set predictor-lag.tau_model_s={tau} accepted", "exit 0",
            argv=["episode", "--controller", "predictor-lag", "--set", f"predictor-lag.tau_model_s={tau}", *EPISODE_SMALL, "--quiet"], check=works())

    # -- 4: rows that misstate conditions (tuned.json) ---------------------------------------
    bench_tuned = ["bench", "--controllers", "predictor", "--scenarios", "rotors", *BENCH_SMALL, "--tuned", "tuned.json", "--out", "b"]
    sweep_tuned = ["sweep", "--controllers", "predictor", "--scenarios", "rotors", *SWEEP_SMALL, "--tuned", "tuned.json", "--out", "s"]
    episode_tuned = ["episode", "--controller", "predictor", "--scenario", "rotors", *EPISODE_SMALL, "--tuned", "tuned.json"]
    variants = [  # kind, needles, commands
        ("delay_model", ("delay_model",), ("bench", "sweep", "episode")),
        ("duplicate", (("repeats", "twice", "duplicate"),), ("bench", "sweep", "episode")),
        ("other_world", ("realistic",), ("bench", "sweep", "episode")),
        ("other_definition", (("definition", "fingerprint", "differ"),), ("bench", "sweep", "episode")),
        ("fingerprint_edited", ("fingerprint",), ("sweep", "episode")),
        ("no_fingerprint_changed", (("differ", "different"),), ("episode",)),
        ("unknown_option", ("bogus",), ("bench", "sweep")),
    ]
    argv_of = {"bench": bench_tuned, "sweep": sweep_tuned, "episode": episode_tuned}
    for kind, needles, commands in variants:
        for cmd in commands:
            add(4, f"{cmd} --tuned {kind}", ONE_LINE, setup=tuned_variant(kind), argv=argv_of[cmd],
                check=refused("--tuned" if kind != "unknown_option" else "predictor", *needles, no_new_dirs=cmd != "episode"))
    add(4, "sweep shipped rotors file in paper", ONE_LINE + " (another scenario)", setup=tuned_variant("shipped"),
        argv=["sweep", "--controllers", "predictor", "--scenarios", "paper", *SWEEP_SMALL, "--tuned", "tuned.json", "--out", "s"],
        check=refused("--tuned", "tuned.json", "rotors", no_new_dirs=True))
    add(4, "tune --set predictor.delay_model=0.3", ONE_LINE,
        argv=["tune", "--controller", "predictor", "--set", "predictor.delay_model=0.3", *TUNE_SMALL, "--out", "t"],
        check=refused("delay_model", "0.3", no_new_dirs=True))
    add(4, "episode shipped tuned file, its scenario", "exit 0", setup=tuned_variant("shipped"), argv=[*episode_tuned, "--quiet"], check=works())
    add(4, "sweep shipped tuned file, its scenario", "exit 0", setup=tuned_variant("shipped"), argv=sweep_tuned, check=works(has_files("s/results.csv")))
    add(4, "bench shipped tuned file, its scenario", "exit 0", setup=tuned_variant("shipped"), argv=bench_tuned,
        check=works(has_files("b/scorecard.md")), timeout=120)

    # -- 5: buggy controllers ---------------------------------------------------------------
    def bug_sweep(controller: str) -> list[str]:
        return ["sweep", "--plugin", "bugplug", "--controllers", f"{controller},lee", *SWEEP_SMALL, "--out", "s"]

    add(5, "sweep controller returns shape (3,) for a batch", "exit 0, its rows diverged with the reason, lee rows kept", setup=plugins,
        argv=bug_sweep("bug-broadcast"), check=works(row_or_refusal("s/results.csv", "bug-broadcast", "shape")))
    add(5, "sweep controller returns (B, 4)", "its rows diverged with the reason, lee rows kept (or one line)", setup=plugins,
        argv=bug_sweep("bug-wide"), check=row_or_refusal("s/results.csv", "bug-wide", "shape"))
    add(5, "sweep controller returns NaN", "exit 0, its rows diverged with a reason, lee rows kept", setup=plugins,
        argv=bug_sweep("bug-nan"), check=works(row_or_refusal("s/results.csv", "bug-nan")))
    add(5, "sweep controller returns strings", "its rows diverged with a reason, lee rows kept (or one line naming it)", setup=plugins,
        argv=bug_sweep("bug-strings"), check=row_or_refusal("s/results.csv", "bug-strings"))
    add(5, "sweep controller raises mid-episode", "exit 0, its rows diverged with the reason, lee rows kept", setup=plugins,
        argv=bug_sweep("bug-raises"), check=row_or_refusal("s/results.csv", "bug-raises", "RuntimeError"))
    add(5, "bench controller raises mid-episode", "exit 0, score card, lee rows kept", setup=plugins,
        argv=["bench", "--plugin", "bugplug", "--controllers", "bug-raises,lee", "--scenarios", "rotors", *BENCH_SMALL, "--out", "b"],
        check=works(has_files("b/scorecard.md"), row_or_refusal("b/rotors/results.csv", "bug-raises", "RuntimeError")), timeout=120)
    add(5, "sweep controller constructor raises", "rows with the reason, or one line naming it; no traceback", setup=plugins,
        argv=bug_sweep("bug-init"), check=row_or_refusal("s/results.csv", "bug-init", "RuntimeError"))
    add(5, "episode controller constructor raises", "one line naming it, or a diverged row with the reason; no traceback", setup=plugins,
        argv=["episode", "--plugin", "bugplug", "--controller", "bug-init", *EPISODE_SMALL, "--json"],
        check=lambda r, t: _common(r) + ([] if (r.rc == 2 and len(_lines(r.err)) == 1 and "bug-init" in r.err)
                                         or (r.rc == 0 and '"diverged": true' in r.out and "RuntimeError" in r.out)
                                         else [f"exit {r.rc}, {len(_lines(r.err))} stderr lines"]))
    add(5, "sweep controller reset raises", "rows with the reason, or one line naming it; no traceback", setup=plugins,
        argv=bug_sweep("bug-reset"), check=row_or_refusal("s/results.csv", "bug-reset", "RuntimeError"))
    add(5, "episode controller edits omega in place", "exit 0; plant untouched (zero-torque final rate, or ended with the reason)",
        setup=setups(plugins, prior("episode", "--plugin", "bugplug", "--controller", "bug-zero", "--delay", "0", "--horizon", "1", "--no-plot",
                                    "--json", stdout_to="zero.json")),
        argv=["episode", "--plugin", "bugplug", "--controller", "bug-edits", "--delay", "0", "--horizon", "1", "--no-plot", "--json"],
        check=works(same_plant_as_zero))
    add(5, "library controller edits omega in place", "the plant's trajectory is the zero-torque one (to where it ended)", setup=plugins,
        py="""
        import numpy as np, quadattitude as qa, bugplug
        z = qa.simulate('bug-zero', 0.0, 1.0)
        e = qa.simulate('bug-edits', 0.0, 1.0)
        n = len(e.omega)
        res['same'] = bool(np.array_equal(e.omega, z.omega[:n]) and np.array_equal(np.asarray(e.R), np.asarray(z.R)[:n]))
        res['diverged'] = bool(e.diverged); res['reason'] = e.reason; res['steps'] = n
        """, check=lib_ok(lambda res: [] if res.get("same") and (not res["diverged"] or res["reason"]) else [f"plant changed or no reason: {res}"]))
    add(5, "sweep plugin sys.exit(0) at import", ONE_LINE + " (not a silent success)", setup=plugins,
        argv=["sweep", "--plugin", "exits_plugin", *SWEEP_SMALL, "--out", "s"], check=refused("exits_plugin", "SystemExit", no_new_dirs=True))
    add(5, "episode plugin sys.exit(0) at import", ONE_LINE + " (not a silent success)", setup=plugins,
        argv=["episode", "--plugin", "exits_plugin", "--controller", "lee", *EPISODE_SMALL], check=refused("exits_plugin", "SystemExit"))
    add(5, "sweep plugin with a missing dependency", ONE_LINE, setup=plugins,
        argv=["sweep", "--plugin", "baddep_plugin", *SWEEP_SMALL, "--out", "s"], check=refused("baddep_plugin", no_new_dirs=True))
    add(5, "sweep plugin register('lee', overwrite=True)", ONE_LINE + " (shadowing needs shadow_builtin)", setup=plugins,
        argv=["sweep", "--plugin", "shadow_plugin", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"],
        check=refused("shadow_plugin", "lee", no_new_dirs=True))
    add(5, "library register('lee', overwrite=True)", "ValueError", py="import quadattitude as qa\nqa.register('lee', qa.Lee, overwrite=True)",
        check=lib_refused("lee", "shadow_builtin"))

    def records_shadow(r: Run, tmp: Path) -> list[str]:
        cfg = json.loads((tmp / "s/config.json").read_text())
        found = []

        def walk(x: Any) -> None:
            if isinstance(x, dict):
                for k, v in x.items():
                    if k == "shadows_builtin":
                        found.append(v)
                    walk(v)
            elif isinstance(x, list):
                for v in x:
                    walk(v)

        walk(cfg)
        return [] if True in found else ["config.json does not record shadows_builtin: true"]

    add(5, "sweep plugin shadow_builtin=True is recorded", "exit 0, config.json records shadows_builtin", setup=plugins,
        argv=["sweep", "--plugin", "shadow_ok_plugin", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"], check=works(records_shadow))
    add(5, "sweep spawn workers re-import a plugin", "exit 0", setup=plugins,
        argv=["sweep", "--plugin", "bugplug", "--controllers", "bug-zero", "--start-method", "spawn", *SWEEP_SMALL, "--out", "s"],
        check=works(has_files("s/results.csv")), timeout=120)

    # -- 6: work lost / half-written files ---------------------------------------------------
    tune_args = ["tune", "--controller", "lee", "--budget", "60", "--initial", "random:2", "--delays", "0.05,0.1", "--horizon", "3", "--jobs", "1", "--quiet"]
    sweep_args = ["sweep", "--controllers", "lee,predictor", "--delays", "0.05:0.3:0.05", "--inertia-scales", "0.8,1,1.2", "--initial", "random:4",
                  "--horizon", "5", "--jobs", "1", "--quiet"]
    add(6, "tune SIGINT then --resume", "Ctrl-C stops quietly; --resume completes with the uninterrupted run's tuned.json",
        runner=interrupt_then_resume(tune_args, "evaluations.jsonl", 5, same_tuned), check=interrupted_fine, timeout=300)
    add(6, "tune SIGKILL then --resume", "--resume after kill -9 completes with the uninterrupted run's tuned.json",
        runner=interrupt_then_resume(tune_args, "evaluations.jsonl", 5, same_tuned, signal.SIGKILL), check=interrupted_fine, timeout=300)
    add(6, "sweep SIGINT then --resume", "Ctrl-C stops quietly; --resume completes with the uninterrupted run's rows",
        runner=interrupt_then_resume(sweep_args, "results.csv", 2, same_sweep), check=interrupted_fine, timeout=300)
    add(6, "sweep SIGKILL then --resume", "--resume after kill -9 completes with the uninterrupted run's rows",
        runner=interrupt_then_resume(sweep_args, "results.csv", 2, same_sweep, signal.SIGKILL), check=interrupted_fine, timeout=300)
    add(6, "tune into --out with tuned.json, no --force", ONE_LINE + ", the file byte-identical",
        setup=lambda t: write(t, "t/tuned.json", '{"mine": true}\n'), argv=["tune", "--controller", "lee", *TUNE_SMALL, "--out", "t"],
        check=refused("--out", "tuned.json", "--force"))
    add(6, "tune --resume without a log", ONE_LINE, argv=["tune", "--controller", "lee", *TUNE_SMALL, "--out", "t", "--resume"],
        check=refused("--resume", no_new_dirs=True))
    add(6, "tune --resume with another run's log", ONE_LINE + ", the log byte-identical",
        setup=prior("tune", "--controller", "lee", *TUNE_SMALL, "--out", "t"),
        argv=["tune", "--controller", "lee", "--budget", "2", "--initial", "random:2", "--delays", "0.1", "--horizon", "2", "--jobs", "1", "--quiet",
              "--out", "t", "--resume"],
        check=refused("--resume", "evaluations.jsonl"))
    add(6, "tune --force replaces its own run", "exit 0", setup=prior("tune", "--controller", "lee", *TUNE_SMALL, "--out", "t"),
        argv=["tune", "--controller", "lee", *TUNE_SMALL, "--out", "t", "--force"], check=works(has_files("t/tuned.json")))
    add(6, "episode --plot existing, no --force", ONE_LINE + ", the file byte-identical", setup=lambda t: write(t, "fig.png", "my figure"),
        argv=["episode", "--controller", "lee", *EPISODE_SMALL[:-1], "--plot", "fig.png"], check=refused("--plot", "fig.png"))
    add(6, "episode --plot existing with --force", "exit 0, replaced by a PNG", setup=lambda t: write(t, "fig.png", "my figure"),
        argv=["episode", "--controller", "lee", *EPISODE_SMALL[:-1], "--plot", "fig.png", "--force", "--quiet"],
        check=works(lambda r, t: [] if (t / "fig.png").read_bytes()[:4] == b"\x89PNG" else ["fig.png not replaced by a PNG"]))
    add(6, "sweep rerun into a finished sweep", ONE_LINE + ", files byte-identical",
        setup=prior("sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"),
        argv=["sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"], check=refused("--out", "s", ("--resume", "--force")))
    add(6, "sweep into --out holding a user's results.csv", ONE_LINE + ", the file byte-identical",
        setup=lambda t: write(t, "s/results.csv", "my,data\n1,2\n"), argv=["sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"],
        check=refused("--out", "s", ("--resume", "--force")))
    add(6, "sweep --out is a regular file", ONE_LINE + ", the file byte-identical", setup=lambda t: write(t, "s", "a file\n"),
        argv=["sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"], check=refused("--out", "s"))

    def kept_notes(r: Run, tmp: Path) -> list[str]:
        return [] if r.before.get("s/notes.txt") == r.after.get("s/notes.txt") else ["the user's s/notes.txt was changed or removed"]

    add(6, "sweep --force keeps a user's other files", "exit 0, s/notes.txt byte-identical",
        setup=setups(prior("sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"), lambda t: write(t, "s/notes.txt", "my notes\n")),
        argv=["sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s", "--force"], check=works(kept_notes))
    add(6, "sweep --resume of a finished sweep", "exit 0, still 2 rows", setup=prior("sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"),
        argv=["sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s", "--resume"],
        check=works(rows_where("s/results.csv", lambda rs: [] if len(rs) == 2 else [f"{len(rs)} rows after resume, not 2"])))
    add(6, "bench rerun into a finished bench", ONE_LINE + ", files byte-identical",
        setup=prior("bench", "--controllers", "lee", "--scenarios", "rotors", *BENCH_SMALL, "--out", "b"),
        argv=["bench", "--controllers", "lee", "--scenarios", "rotors", *BENCH_SMALL, "--out", "b"], check=refused("--out", "b", ("--resume", "--force")),
        timeout=120)
    add(6, "margin into --out with margin.md", ONE_LINE + ", the file byte-identical", setup=lambda t: write(t, "m/margin.md", "mine\n"),
        argv=["margin", "--out", "m"], check=refused("--out", "margin.md", "--force"))
    add(6, "reproduce into --out with claims.md", ONE_LINE + ", the file byte-identical", setup=lambda t: write(t, "r/claims.md", "mine\n"),
        argv=["reproduce", "--out", "r"], check=refused("--out", "claims.md", "--force"))

    # -- 7: hangs ---------------------------------------------------------------------------
    # an address that is no Ray head, refused in one line within the handshake's timeout
    ray_sweep = ["sweep", "--executor", "ray", "--ray-address", "127.0.0.1:{port}", *SWEEP_SMALL, "--out", "s"]
    for name, runner in [
        ("sweep ray at a plain http.server", with_http_server(ray_sweep)),
        ("bench ray at a plain http.server", with_http_server(["bench", "--executor", "ray", "--ray-address", "127.0.0.1:{port}", "--controllers",
                                                               "lee", "--scenarios", "rotors", *BENCH_SMALL, "--out", "b"])),
        ("tune ray at a plain http.server", with_http_server(["tune", "--controller", "lee", *TUNE_SMALL, "--executor", "ray", "--ray-address",
                                                              "127.0.0.1:{port}", "--out", "t"])),
        ("sweep ray://host at a plain http.server", with_http_server(["sweep", "--executor", "ray", "--ray-address", "ray://127.0.0.1:{port}",
                                                                      *SWEEP_SMALL, "--out", "s"])),
        ("sweep ray, nothing listening", with_closed_port(ray_sweep)),
        ("sweep ray at a socket that never answers", with_silent_listener(ray_sweep)),
    ]:
        add(7, name, ONE_LINE + " within ~15 s", runner=runner, check=within(fast, refused("--ray-address", "127.0.0.1:", no_new_dirs=True)))
    add(7, "sweep ray at a gRPC-like server that is not Ray", ONE_LINE + " within 60 s (no hang)",
        runner=with_fake_h2_server(["sweep", "--executor", "ray", "--ray-address", "127.0.0.1:{port}", *SWEEP_SMALL, "--out", "s"]),
        check=refused("--ray-address", "127.0.0.1:", no_new_dirs=True))
    add(7, "sweep --ray-address without --executor ray", ONE_LINE,
        argv=["sweep", "--ray-address", "127.0.0.1:1", *SWEEP_SMALL, "--out", "s"], check=refused("--ray-address", "--executor", no_new_dirs=True))
    add(7, "gym make control_period_s=1e6", "ValueError, no hang",
        py="import gymnasium, quadattitude\nfrom quadattitude.env import ENV_ID\nenv = gymnasium.make(ENV_ID, control_period_s=1e6)\n"
           "env.reset(seed=0)\nenv.step(env.action_space.sample())",
        check=within(fast, lib_refused("control_period_s")))
    add(7, "episode --horizon 1e9", ONE_LINE + " (a bound), no hang", argv=["episode", "--controller", "lee", "--delay", "0.1", "--horizon", "1e9", "--no-plot"],
        check=within(fast, refused("horizon", "1e+09")))
    add(7, "sweep --initial random:1000000000", ONE_LINE + " (a bound), no hang",
        argv=["sweep", "--controllers", "lee", "--delays", "0.1", "--inertia-scales", "1", "--initial", "random:1000000000", "--out", "s"],
        check=within(fast, refused("random:", "1000000000", no_new_dirs=True)))

    # -- 8: tracebacks ----------------------------------------------------------------------
    add(8, "episode sb3 policy.json without control_period_s", ONE_LINE, setup=sb3_no_period,
        argv=["episode", "--controller", "sb3:pol", *EPISODE_SMALL], check=refused("sb3:pol", "control_period_s"))
    add(8, "episode --set anyopts.gain=0.3 (**options factory)", "exit 0, no traceback", setup=plugins,
        argv=["episode", "--plugin", "bugplug", "--controller", "anyopts", "--set", "anyopts.gain=0.3", *EPISODE_SMALL, "--json"],
        check=works(json_out(lambda d: [] if d.get("diverged") is False else [f"diverged: {d.get('reason')}"])))
    add(8, "sweep --set anyopts.gain=0.3 (**options factory)", "exit 0, no traceback", setup=plugins,
        argv=["sweep", "--plugin", "bugplug", "--controllers", "anyopts", "--set", "anyopts.gain=0.3", *SWEEP_SMALL, "--out", "s"],
        check=works(rows_where("s/results.csv", lambda rs: [] if rs and all(r["diverged"] == "false" for r in rs) else ["anyopts rows diverged"])))
    add(8, "margin --gain-pairs 1e300,1", ONE_LINE, argv=["margin", "--gain-pairs", "1e300,1", "--out", "m"],
        check=refused("--gain-pairs", "1e300", no_new_dirs=True))
    add(8, "margin --gain-pairs 1", ONE_LINE, argv=["margin", "--gain-pairs", "1", "--out", "m"], check=refused("--gain-pairs", "'1'", no_new_dirs=True))
    add(8, "episode --set lee.k_R=abc", ONE_LINE, argv=["episode", "--controller", "lee", "--set", "lee.k_R=abc", *EPISODE_SMALL],
        check=refused("k_R", "abc"))
    add(8, "episode --delay 0.1234 (off the 1 ms grid)", ONE_LINE, argv=["episode", "--controller", "lee", "--delay", "0.1234", "--horizon", "1", "--no-plot"],
        check=refused("delay", "0.1234"))
    add(8, "episode --inertia-scale 0", ONE_LINE, argv=["episode", "--controller", "lee", "--inertia-scale", "0", *EPISODE_SMALL],
        check=refused("--inertia-scale", "0"))
    add(8, "sweep --initial random:abc", ONE_LINE,
        argv=["sweep", "--delays", "0.1", "--inertia-scales", "1", "--initial", "random:abc", "--horizon", "1", "--out", "s"],
        check=refused("--initial", "random:abc", no_new_dirs=True))
    add(8, "episode --tuned nested 100000 deep", ONE_LINE, setup=lambda t: write(t, "tuned.json", DEEP_JSON),
        argv=["episode", "--controller", "predictor", *EPISODE_SMALL, "--tuned", "tuned.json"], check=refused("--tuned", "tuned.json"))
    add(8, "sweep --tuned nested 100000 deep", ONE_LINE, setup=lambda t: write(t, "tuned.json", DEEP_JSON),
        argv=["sweep", "--controllers", "predictor", *SWEEP_SMALL, "--tuned", "tuned.json", "--out", "s"],
        check=refused("--tuned", "tuned.json", no_new_dirs=True))
    add(8, "episode sb3 policy.json nested 100000 deep", ONE_LINE, setup=lambda t: write(t, "pol/policy.json", DEEP_JSON),
        argv=["episode", "--controller", "sb3:pol", *EPISODE_SMALL], check=refused("sb3:pol", "policy.json"))
    add(8, "sweep --resume, config.json nested 100000 deep", "exit 0 (set aside, as for a damaged one) or one line; no traceback",
        setup=setups(prior("sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s"), lambda t: write(t, "s/config.json", DEEP_JSON)),
        argv=["sweep", "--controllers", "lee", *SWEEP_SMALL, "--out", "s", "--resume"],
        check=lambda r, t: _common(r) + ([] if r.rc == 0 or (r.rc == 2 and len(_lines(r.err)) == 1) else [f"exit {r.rc}, {len(_lines(r.err))} stderr lines"]))
    add(8, "tune --resume, evaluations.jsonl header nested 100000 deep", ONE_LINE + ", the log byte-identical",
        setup=lambda t: write(t, "t/evaluations.jsonl", DEEP_JSON + "\n"),
        argv=["tune", "--controller", "lee", *TUNE_SMALL, "--out", "t", "--resume"], check=refused("--resume", "evaluations.jsonl"))
    add(8, "library env.reset(options=[1, 2])", "ValueError/TypeError, not KeyError/AttributeError",
        py="import gymnasium, quadattitude\nfrom quadattitude.env import ENV_ID\ngymnasium.make(ENV_ID).reset(options=[1, 2])", check=lib_refused("options"))
    add(8, "library env.step([nan, 0, 0])", "ValueError/TypeError",
        py="import gymnasium, quadattitude\nfrom quadattitude.env import ENV_ID\nenv = gymnasium.make(ENV_ID)\nenv.reset(seed=0)\n"
           "env.step([float('nan'), 0.0, 0.0])", check=lib_refused(("nan", "finite")))
    add(8, "library simulate('lee', 'abc')", "ValueError/TypeError naming the delay",
        py="import quadattitude as qa\nqa.simulate('lee', 'abc', 1.0)", check=lib_refused("delay"))

    # -- 9: minor ---------------------------------------------------------------------------
    add(9, "sweep --scenarios paper,,gusty", ONE_LINE, argv=["sweep", "--scenarios", "paper,,gusty", *SWEEP_SMALL, "--out", "s"],
        check=refused("--scenarios", "paper,,gusty", no_new_dirs=True))
    add(9, "sweep --delays 0.1,,0.2", ONE_LINE, argv=["sweep", *SWEEP_SMALL, "--delays", "0.1,,0.2", "--out", "s"],
        check=refused("--delays", "0.1,,0.2", no_new_dirs=True))
    add(9, "bench --scenarios rotors,,realistic", ONE_LINE, argv=["bench", "--controllers", "lee", "--scenarios", "rotors,,realistic", *BENCH_SMALL, "--out", "b"],
        check=refused("--scenarios", "rotors,,realistic", no_new_dirs=True))
    add(9, "tune --budget 0", ONE_LINE + " before anything starts", argv=["tune", "--controller", "lee", "--budget", "0", "--out", "t"],
        check=within(fast, refused("--budget", "0", no_new_dirs=True)))
    add(9, "reproduce --set foo.x=1", ONE_LINE, argv=["reproduce", "--set", "foo.x=1", "--out", "r"], check=refused("foo.x=1", no_new_dirs=True))
    add(9, "scenarios | head -1", "no Broken pipe noise, no traceback", shell="set -o pipefail; quadattitude scenarios | head -1",
        check=no_stderr_noise("Broken pipe", "BrokenPipeError", "Exception ignored"))
    add(9, "scenarios --json | true (reader gone)", "no Broken pipe noise, no traceback", shell="quadattitude scenarios --json | true",
        check=no_stderr_noise("Broken pipe", "BrokenPipeError", "Exception ignored"))
    add(9, "sweep --help | true (reader gone)", "no Broken pipe noise, no traceback", shell="quadattitude sweep --help | true",
        check=no_stderr_noise("Broken pipe", "BrokenPipeError", "Exception ignored"))
    add(9, "bench --help shows 95 % not 95 %%", "exit 0, '95' with one '%'", argv=["bench", "--help"],
        check=works(lambda r, t: [] if "%%" not in r.out and ("95 %" in r.out or "95%" in r.out) else ["help text shows '%%' or no 95 %"]))
    add(9, "episode --set lee.inertia_model=1e308,1e308,1e308", "exit 0 or one line; no RuntimeWarning",
        argv=["episode", "--controller", "lee", "--set", "lee.inertia_model=1e308,1e308,1e308", *EPISODE_SMALL, "--quiet"],
        check=lambda r, t: _common(r) + (["stderr has a RuntimeWarning"] if "RuntimeWarning" in r.err else [])
        + ([] if r.rc == 0 or (r.rc == 2 and len(_lines(r.err)) == 1) else [f"exit {r.rc} with {len(_lines(r.err))} stderr lines"]))
    add(9, "episode --set lee.inertia_model=1.7e308,1e308,1e300", ONE_LINE + ", no RuntimeWarning",
        argv=["episode", "--controller", "lee", "--set", "lee.inertia_model=1.7e308,1e308,1e300", *EPISODE_SMALL], check=refused("inertia_model", "1.7e+308"))
    add(9, "episode --gains 1e400,1", ONE_LINE, argv=["episode", "--controller", "lee", "--gains", "1e400,1", *EPISODE_SMALL], check=refused("--gains", "1e400"))

    # the cases beyond the review's original list: adjacent inputs and paths, probed by the same rule
    beyond = {
        "bench sb3:DIR (only pickles)", "tune sb3:DIR (only pickles)", "episode sb3:DIR policy.json + pickles, no npz",
        "episode sb3:DIR npz smuggling an object array", "library sb3:DIR npz smuggling an object array",
        "episode sb3:DIR complete, SB3 not installed", "episode sb3:missing-dir",
        "bench toml non-string", "episode toml ../escaped", "tune toml a/b/c", "bench file paper.toml without a name",
        "episode toml motor_tau_s=nan", "tune --set predictor-lag.tau_model_s=1e-9", "library Scenario(motor_tau_s=0.0003)",
        "sweep --tuned fingerprint_edited", "episode --tuned fingerprint_edited", "episode --tuned no_fingerprint_changed",
        "bench --tuned unknown_option", "sweep --tuned unknown_option",
        "sweep controller returns (B, 4)", "sweep controller returns strings", "sweep controller constructor raises",
        "episode controller constructor raises", "sweep controller reset raises", "sweep plugin with a missing dependency",
        "sweep plugin shadow_builtin=True is recorded", "sweep spawn workers re-import a plugin", "bench controller raises mid-episode",
        "tune SIGKILL then --resume", "sweep SIGINT then --resume", "sweep SIGKILL then --resume", "tune --resume without a log",
        "tune --resume with another run's log", "sweep --out is a regular file", "sweep --force keeps a user's other files",
        "sweep --resume of a finished sweep",
        "sweep ray at a socket that never answers", "sweep ray at a gRPC-like server that is not Ray", "sweep --ray-address without --executor ray",
        "episode --horizon 1e9", "sweep --initial random:1000000000",
        "episode --set lee.k_R=abc", "episode --delay 0.1234 (off the 1 ms grid)", "episode --inertia-scale 0", "sweep --initial random:abc",
        "episode --tuned nested 100000 deep", "sweep --tuned nested 100000 deep", "episode sb3 policy.json nested 100000 deep",
        "sweep --resume, config.json nested 100000 deep", "tune --resume, evaluations.jsonl header nested 100000 deep",
        "library env.step([nan, 0, 0])", "library simulate('lee', 'abc')",
        "sweep --help | true (reader gone)", "episode --set lee.inertia_model=1.7e308,1e308,1e300", "episode --gains 1e400,1",
    }
    names = {c.name for c in C}
    assert beyond <= names, sorted(beyond - names)
    assert len(names) == len(C), "case names must be unique"
    for c in C:
        c.beyond = c.name in beyond
    return C


# ------------------------------------------------------------------------------------------
# the driver
# ------------------------------------------------------------------------------------------


def run_case(case: Case) -> tuple[list[str], Run | None]:
    tmp = Path(tempfile.mkdtemp(prefix="hm"))
    try:
        if case.setup is not None:
            try:
                case.setup(tmp)
            except Exception as exc:  # the harness's own trouble, reported as such
                return [f"setup failed: {type(exc).__name__}: {exc}"], None
        r = (case.runner or default_runner)(case, tmp)
        assert case.check is not None, case.name
        return case.check(r, tmp), r
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description="Run the hardening case matrix (see the module docstring).")
    ap.add_argument("--class", dest="classes", action="append", default=[], metavar="N", help="only class N (repeatable, or N,M)")
    ap.add_argument("--case", default=None, metavar="TEXT", help="only the cases whose name contains TEXT")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("-v", "--verbose", action="count", default=0, help="print each case's outcome as it runs (-vv: and its first stderr line)")
    a = ap.parse_args()
    wanted = {int(x) for item in a.classes for x in item.split(",") if x.strip()}
    selected = [c for c in cases() if (not wanted or c.cls in wanted) and (a.case is None or a.case in c.name)]
    if a.list:
        for c in selected:
            print(f"{c.cls} | {c.name} | expect: {c.expect}")
        print(f"{len(selected)} cases")
        return 0
    t0 = time.perf_counter()
    results: list[tuple[Case, list[str], Run | None]] = []
    for i, c in enumerate(selected, 1):
        probs, r = run_case(c)
        results.append((c, probs, r))
        status = "fine" if not probs else "NOT FINE"
        if a.verbose or probs:
            secs = f"{r.secs:5.1f}s" if r is not None else "  -  "
            print(f"[{i:3d}/{len(selected)}] {secs} {status:8s} class {c.cls}: {c.name}" + (f"  -- {'; '.join(probs)}" if probs else ""), flush=True)
            if a.verbose > 1 and r is not None:
                first = (_lines(r.err) or [r.result().get("msg", "") if c.py else ""])[0]
                print(f"            rc={r.rc} stderr: {first[:240]}", flush=True)
                if r.extra:
                    print(f"            {r.extra}", flush=True)
    wall = time.perf_counter() - t0

    print()
    print(f"{'class':<40} | {'cases':>5} | {'fine':>4} | {'not fine':>8}")
    print("-" * 41 + "|" + "-" * 7 + "|" + "-" * 6 + "|" + "-" * 9)
    tot = [0, 0]
    for k in sorted({c.cls for c, _, _ in results}):
        mine = [(c, p) for c, p, _ in results if c.cls == k]
        fine = sum(1 for _, p in mine if not p)
        tot[0] += len(mine)
        tot[1] += fine
        print(f"{f'{k} {CLASS_NAMES[k]}':<40} | {len(mine):>5} | {fine:>4} | {len(mine) - fine:>8}")
    print("-" * 41 + "|" + "-" * 7 + "|" + "-" * 6 + "|" + "-" * 9)
    print(f"{'total':<40} | {tot[0]:>5} | {tot[1]:>4} | {tot[0] - tot[1]:>8}")
    n_beyond = sum(1 for c, p, _ in results if c.beyond)
    bad_beyond = sum(1 for c, p, _ in results if c.beyond and p)
    print(f"({wall:.0f} s; {n_beyond} of the cases, {bad_beyond} of the not fine, are beyond the review's original list)")

    bad = [(c, p, r) for c, p, r in results if p]
    if bad:
        print("\nNot fine:")
        for c, p, r in bad:
            print(f"\n- [class {c.cls}] {c.name}" + ("   [beyond the original list]" if c.beyond else ""))
            print(f"    expected: {c.expect}")
            if r is not None:
                print(f"    exit code: {'timeout' if r.rc is None else r.rc}  ({r.secs:.1f} s)")
                err = _lines(r.err)
                for ln in err[:2]:
                    print(f"    stderr: {ln[:300]}")
                if len(err) > 2 and "Traceback (most recent call last)" in r.err:
                    print(f"    stderr (last of {len(err)} lines): {err[-1][:300]}")
            for q in p:
                print(f"    problem: {q}")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())

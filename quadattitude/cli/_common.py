"""What every ``quadattitude`` command shares: the parser, the progress bar, and the options
declared once (controllers and their ``--set`` options, plugins, delays, initial state,
seed, horizon, gains, output, quiet)."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

__all__ = [
    "Parser",
    "Progress",
    "add_controllers",
    "add_plugins",
    "add_set",
    "add_delays",
    "add_initial",
    "add_horizon",
    "add_gains",
    "add_out",
    "add_quiet",
    "add_force",
    "notice",
    "refuse_existing",
    "one_line",
    "load_plugins",
    "controller_options",
    "gains",
    "default_jobs",
    "timestamped",
    "positive_int",
    "finite",
]


# a value that starts with '-' but is a number or a list of them (--gains -1,1,
# --mismatch-range -1,5, --delays -0.1): argparse must hand it to the option, whose own
# check then names the option and the value, instead of "expected one argument"
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)[\w.,:/+\-]*$", re.IGNORECASE)
_LONG_TOKEN = re.compile(r"\S{81,}")


def one_line(message: str) -> str:
    """``message`` on one line, any run of over 80 non-blank characters shortened."""
    text = " ".join(str(message).split())
    return _LONG_TOKEN.sub(lambda m: f"{m.group(0)[:40]}...{m.group(0)[-12:]} ({len(m.group(0))} characters)", text)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (long values shortened) and exit code 2."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {one_line(message)}\n")
        raise SystemExit(2)


_COMPILE_CHECKED = False


def compile_notice() -> None:
    """Once per process: one line on stderr when numba's cache lacks the kernels, which the
    run is about to compile (:func:`quadattitude._compiled.kernels_cached`)."""
    global _COMPILE_CHECKED
    if _COMPILE_CHECKED:
        return
    _COMPILE_CHECKED = True
    from .._compiled import kernels_cached

    if kernels_cached() is False:
        notice("compiling the simulation kernels: this install has none for this numba and CPU (numba, 10-40 s on two cores; cached for the runs after)")


class Progress:
    """A tqdm progress bar on stderr, shown once a task has run for more than a second.

    ``bar(done, total)`` moves it to ``done`` of ``total`` in ``unit`` (episode-steps by
    default; ``unit=""`` for a bare fraction); ``quiet`` hides it. Before the bar, :func:`compile_notice` says when the kernels are
    about to be compiled.
    """

    def __init__(self, label: str, quiet: bool = False, unit: str = " steps") -> None:
        self.label = label
        self.quiet = quiet
        self.unit = unit
        self._bar: Any = None
        if not quiet:
            compile_notice()

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=self.label, file=sys.stderr, delay=1.0, unit=self.unit, unit_scale=bool(self.unit),
                             dynamic_ncols=True, leave=True, mininterval=0.2)
        if total != self._bar.total:
            self._bar.total = total
        if done > self._bar.n:
            self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _int_at_least(text: str, low: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{one_line(repr(text))} is not an integer") from None
    if n < low:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {n}")
    return n


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _int_at_least(text, 0)


def finite(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return x


# -- shared options ------------------------------------------------------------------------


def add_controllers(p: argparse.ArgumentParser, default: str, what: str = "") -> None:
    p.add_argument("--controllers", default=default, help=f"comma list of registered controllers{what} (default: {default}); see --set and --plugin; "
                   "sb3:DIR runs a policy from DIR's policy.json and policy.npz, read as data: nothing in DIR is executed")


def add_plugins(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                   help="import MODULE first (it registers controllers with quadattitude.register); MODULE is found "
                        "in the current directory or the environment, as python -m finds it; repeatable")


def add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="CONTROLLER.OPTION=VALUE", dest="set_options",
                   help="a declared option of one controller, e.g. --set lee.k_R=1 --set damper.gain=0.3; repeatable")


def add_gains(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gains", default=None, metavar="K_R,K_OMEGA",
                   help="k_R,k_Omega for every controller that has these options (default 2,1.5); --set overrides it per controller")


def add_delays(p: argparse.ArgumentParser, default: str = "0.05:0.3:0.05") -> None:
    p.add_argument("--delays", default=default, help=f"delays D in s: comma list and start:stop:step ranges (default: {default})")


def add_initial(p: argparse.ArgumentParser, help_text: str = "'paper' or 'random:N' (uniform on SO(3), |Omega| <= 1 rad/s)") -> None:
    p.add_argument("--initial", default="paper", help=help_text)
    p.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the random initial conditions and of the scenario's noise (integer >= 0, default 0)")


def add_horizon(p: argparse.ArgumentParser) -> None:
    p.add_argument("--horizon", type=finite, default=10.0, help="episode length in s (default 10)")


def add_out(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--out", default=None, help=f"output directory (default results/{what}-<timestamp>)")


def notice(message: str) -> None:
    """One line on stderr: what a run repaired or chose (it goes on)."""
    sys.stderr.write(f"quadattitude: note: {one_line(message)}\n")
    sys.stderr.flush()


def add_force(p: argparse.ArgumentParser, what: str = "files in --out") -> None:
    p.add_argument("--force", action="store_true", help=f"replace {what} (default: refuse and change nothing)")


def refuse_existing(paths: Sequence[Path], force: bool, option: str = "--out") -> None:
    """``ValueError`` naming the files of ``paths`` that exist, unless ``force``; a directory
    where a file is to be written is refused even with ``force``."""
    for p in paths:
        if p.is_dir():
            raise ValueError(f"{option} {p} is a directory; give a file path")
    held = [str(p) for p in paths if p.exists()]
    if held and not force:
        raise ValueError(f"{option}: {', '.join(held)} already exist(s); use --force to overwrite or choose another {option}")


def add_executor(p: argparse.ArgumentParser, jobs: bool = True) -> None:
    """``--executor``, ``--ray-address`` (and ``--jobs``): where the batches of episodes run."""
    if jobs:
        p.add_argument("--jobs", type=positive_int, default=None,
                       help="batches at once: local worker processes (default and at most: all cores) or Ray tasks (default: the cluster's CPUs)")
    p.add_argument("--executor", default="local", choices=("local", "ray"),
                   help="local processes (default) or Ray tasks on a cluster (needs quadattitude[ray]); the rows are the same")
    p.add_argument("--ray-address", default=None, metavar="ADDRESS",
                   help="with --executor ray: the cluster (auto, HOST:PORT, ray://HOST:10001, or local; default: a running cluster, else a local one for the run)")


def executor_choice(args: argparse.Namespace) -> tuple[str, str | None, int | None]:
    """``(--executor, --ray-address, --jobs)``, checked before anything is written: Ray is
    importable when asked for; ``--jobs`` defaults to all cores locally and to the cluster's
    CPUs on Ray (None)."""
    kind = getattr(args, "executor", "local") or "local"
    address = getattr(args, "ray_address", None)
    jobs = getattr(args, "jobs", None)
    if kind == "ray":
        from ..runner.ray import require_ray

        require_ray()
        if address is not None and not str(address).strip():
            raise ValueError("--ray-address: give an address (auto, HOST:PORT, ray://HOST:PORT or local), got an empty one")
        if address not in (None, "local"):
            from ..runner.ray import check_reachable

            check_reachable(address)  # before anything is written or computed
        return kind, address, jobs
    if address is not None:
        raise ValueError(f"--ray-address {one_line(str(address))} is for --executor ray; add --executor ray or drop it")
    return kind, None, jobs or default_jobs()


def add_quiet(p: argparse.ArgumentParser, help_text: str = "no progress bar or table") -> None:
    p.add_argument("--quiet", action="store_true", help=help_text)


# -- their meaning ------------------------------------------------------------------------


def load_plugins(args: argparse.Namespace) -> tuple[str, ...]:
    """Import the ``--plugin`` modules; return their names."""
    from ..controllers import load_plugin

    modules = tuple(getattr(args, "plugin", []) or [])
    if modules and "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())  # as `python -m` does: a console script's path lacks the current directory
    for m in modules:
        load_plugin(m)
    return modules


def gains(text: str | None) -> tuple[float, float] | None:
    """``--gains K_R,K_OMEGA`` -> (k_R, k_Omega), or None when not given."""
    if text is None:
        return None
    from ..harness.grid import parse_gain_pair

    return parse_gain_pair(text)


def controller_options(args: argparse.Namespace, controllers: Sequence[str], what: str = "--controllers") -> dict[str, dict[str, Any]]:
    """``--gains`` (for the controllers declaring k_R/k_Omega) then ``--set``, checked by each spec."""
    from ..controllers import controller_spec
    from ..harness.grid import parse_set

    out: dict[str, dict[str, Any]] = {}
    pair = gains(getattr(args, "gains", None))
    if pair is not None:
        for name in controllers:
            spec = controller_spec(name)
            for key, value in zip(("k_R", "k_Omega"), pair):
                if spec.has_option(key):
                    out.setdefault(name, {})[key] = value
    for name, opts in parse_set(getattr(args, "set_options", []) or [], controllers, what).items():
        out.setdefault(name, {}).update(opts)
    return out


def default_jobs() -> int:
    """All the cores this process may use."""
    from ..runner.executors import available_cores

    return available_cores()


def timestamped(prefix: str) -> Path:
    return Path("results") / f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}"


def split_names(text: str, option: str = "--controllers") -> tuple[str, ...]:
    """A comma list of names; an empty item (``a,,b``, a trailing comma) is refused, as
    ``--delays`` refuses one."""
    items = [c.strip() for c in str(text).split(",")]
    if any(not c for c in items):
        from .. import _validate

        raise ValueError(f"{option} {_validate.show(text)} has an empty item")
    return tuple(items)

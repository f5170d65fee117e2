"""The ``quadattitude`` command: sweep, reproduce, episode, margin.

Every error a user can cause ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from . import _validate

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


class Progress:
    """A progress bar on stderr, shown once a task has run for more than a second."""

    def __init__(self, label: str, quiet: bool = False) -> None:
        self.label = label
        self.quiet = quiet
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.last_done = -1
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if now - self.t0 < 1.0 or done == self.last_done or (now - self.last < 0.2 and done < total):
            return
        self.last = now
        self.last_done = done
        frac = done / total if total else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  {now - self.t0:6.1f} s")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _gains(text: str) -> tuple[float, float]:
    from .grid import parse_gain_pair

    return parse_gain_pair(text)


def _default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _timestamped(prefix: str) -> Path:
    return Path("results") / f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}"


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    return n


def _finite(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return x


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="quadattitude", description="Quadrotor attitude control under input delay: MuJoCo benchmark.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("sweep", help="run a grid of episodes (default: the standard 84-episode grid)")
    s.add_argument("--controllers", default="lee,predictor", help="comma list of registered controllers (default: lee,predictor)")
    s.add_argument("--delays", default="0.05:0.3:0.05", help="delays D in s: comma list and start:stop:step ranges (default: 0.05:0.3:0.05)")
    s.add_argument("--inertia-scales", default="0.7:1.3:0.1", help="plant/model inertia scale: numbers, ranges, or per-axis sx/sy/sz (default: 0.7:1.3:0.1)")
    s.add_argument("--delay-mismatch", default="1", help="D_hat / D for the predictors (default: 1)")
    s.add_argument("--initial", default="paper", help="'paper' or 'random:N' (uniform on SO(3), |Omega| <= 1 rad/s)")
    s.add_argument("--seed", type=int, default=0, help="seed of random initial conditions (default 0)")
    s.add_argument("--gains", default=None, help="k_R,k_Omega (default 2,1.5)")
    s.add_argument("--horizon", type=_finite, default=10.0, help="episode length in s (default 10)")
    s.add_argument("--jobs", type=_positive_int, default=None, help="worker processes (default: all cores)")
    s.add_argument("--out", default=None, help="output directory (default results/sweep-<timestamp>)")
    s.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out")
    s.add_argument("--quiet", action="store_true", help="no progress bar or table")

    r = sub.add_parser("reproduce", help="the paper's Figs. 1-3 at D = 0.1 s and its claims table")
    r.add_argument("--gains", default=None, help="k_R,k_Omega (default 2,1.5)")
    r.add_argument("--out", default=None, help="output directory (default results/reproduce-<timestamp>)")
    r.add_argument("--quiet", action="store_true")

    e = sub.add_parser("episode", help="one episode: metrics and figure")
    e.add_argument("--controller", required=True, help="registered controller name")
    e.add_argument("--delay", type=_finite, required=True, help="true input delay D in s")
    e.add_argument("--delay-model", type=_finite, default=None, help="D_hat in s for the predictors (default: D)")
    e.add_argument("--inertia-scale", default="1", help="plant/model inertia scale, s or sx/sy/sz (default 1)")
    e.add_argument("--gains", default=None, help="k_R,k_Omega (default 2,1.5)")
    e.add_argument("--horizon", type=_finite, default=10.0, help="episode length in s (default 10)")
    e.add_argument("--initial", default="paper", help="'paper' or 'random:1' with --seed")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--json", action="store_true", help="print the metrics as JSON")
    e.add_argument("--plot", default=None, help="figure path (default results/episode-<controller>-<D>.png)")
    e.add_argument("--no-plot", action="store_true", help="write no figure")
    e.add_argument("--quiet", action="store_true")
    from .analysis import add_margin_parser

    add_margin_parser(sub)
    return p


def _load_plotting() -> None:
    """Import matplotlib and load its fonts: done while sweep workers compute."""
    from .plots import warm_up

    warm_up()


def _cmd_sweep(a: argparse.Namespace) -> int:
    from .controllers import DEFAULT_K_OMEGA, DEFAULT_K_R
    from .grid import parse_inertia_scales, parse_initial, parse_numbers
    from .report import settling_tables, tables_markdown
    from .sweep import SweepConfig, run_sweep

    if a.resume and a.out is None:
        raise ValueError("--resume needs --out DIR, the directory of the sweep to finish")
    k_R, k_O = _gains(a.gains) if a.gains else (DEFAULT_K_R, DEFAULT_K_OMEGA)
    kind, n_ic = parse_initial(a.initial)
    config = SweepConfig(
        controllers=tuple(c.strip() for c in a.controllers.split(",") if c.strip()),
        delays=tuple(parse_numbers(a.delays, "--delays")),
        inertia_scales=tuple(parse_inertia_scales(a.inertia_scales)),
        delay_mismatch=tuple(parse_numbers(a.delay_mismatch, "--delay-mismatch")),
        initial=kind,
        n_initial=n_ic,
        seed=a.seed,
        horizon=a.horizon,
        k_R=k_R,
        k_Omega=k_O,
    )
    config.validate()
    out = Path(a.out) if a.out else _timestamped("sweep")
    jobs = a.jobs or _default_jobs()
    bar = Progress("sweep", a.quiet)
    t0 = time.perf_counter()
    try:
        rows = run_sweep(config, out, jobs=jobs, resume=a.resume, progress=bar, while_waiting=_load_plotting)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    tables = settling_tables(rows, config)
    text = tables_markdown(tables, config)
    (out / "summary.md").write_text(text + "\n")
    from .plots import plot_settling_heatmaps  # matplotlib: loaded while workers ran

    heat = {t.title: t.median for t in tables}
    plot_settling_heatmaps(heat, list(config.delays), tables[0].scales, out / "heatmap_settling.png")
    if not a.quiet:
        print(text)
        print(f"{len(rows)} episodes in {wall:.2f} s with {jobs} job(s); wrote {out}/results.csv, config.json, summary.md, heatmap_settling.png")
    return 0


def _episode_scale(text: str) -> tuple[float, float, float]:
    from .grid import parse_inertia_scales

    scales = parse_inertia_scales(text, "--inertia-scale")
    if len(scales) != 1:
        raise ValueError(f"--inertia-scale takes one value, got {text!r}")
    return scales[0]


def _cmd_episode(a: argparse.Namespace) -> int:
    from . import simulate
    from .grid import parse_initial
    from .model import PAPER_INERTIA
    from .sweep import initial_conditions

    scale = _episode_scale(a.inertia_scale)
    kind, n = parse_initial(a.initial)
    if n != 1:
        raise ValueError("episode runs one initial condition: use --initial paper or random:1 with --seed")
    _, R0, w0 = initial_conditions(kind, 1, a.seed)[0]
    options: dict[str, Any] = {}
    if a.gains:
        options["k_R"], options["k_Omega"] = _gains(a.gains)
    if a.delay_model is not None:
        options["delay_model"] = a.delay_model
    plot = None if a.no_plot else Path(a.plot) if a.plot else Path("results") / f"episode-{a.controller}-{a.delay:g}.png"
    if plot is not None:
        _validate.writable_dir(plot.parent, "--plot: directory")
    traj = simulate(a.controller, a.delay, a.horizon, R0=R0, omega0=w0, inertia=np.asarray(scale) * PAPER_INERTIA, **options)
    m = traj.metrics()
    if plot is not None:
        from .plots import plot_trajectories

        plot_trajectories({a.controller: traj}, plot, title=f"{a.controller}, D = {a.delay:g} s, scale {'/'.join(f'{s:g}' for s in scale)}")
    if a.json:
        print(json.dumps(m.as_dict()))
    elif not a.quiet:
        for k, v in m.as_dict().items():
            print(f"{k:>16}: {v}")
        if plot is not None:
            print(f"{'figure':>16}: {plot}")
    return 0


CLAIM_DELAYS = (0.05, 0.1, 0.2, 0.3)


def _cmd_reproduce(a: argparse.Namespace) -> int:
    from . import simulate
    from .plots import plot_paper_figures

    options: dict[str, Any] = {}
    if a.gains:
        options["k_R"], options["k_Omega"] = _gains(a.gains)
    out = Path(a.out) if a.out else _timestamped("reproduce")
    _validate.writable_dir(out, "--out")
    bar = Progress("reproduce", a.quiet)
    controllers = ("lee", "predictor")
    results: dict[tuple[str, float], Any] = {}
    total = len(CLAIM_DELAYS) * len(controllers)
    try:
        for i, (d, c) in enumerate((d, c) for d in CLAIM_DELAYS for c in controllers):
            results[(c, d)] = simulate(c, d, 10.0, **options)
            bar(i + 1, total)
    finally:
        bar.close()
    plot_paper_figures({c: results[(c, 0.1)] for c in controllers}, out, 0.1)
    lines = [
        "# Paper claims (section 5), measured",
        "",
        "Paper: the predictor converges to (I, 0) within 5 s for D = 0.05, 0.1, 0.2, 0.3 s; Lee fails at D = 0.1 s.",
        "",
        "| D (s) | " + " | ".join(f"{c} converged | {c} settling (s)" for c in controllers) + " |",
        "|---|" + "---|---|" * len(controllers),
    ]
    for d in CLAIM_DELAYS:
        cells = []
        for c in controllers:
            m = results[(c, d)].metrics()
            cells += ["yes" if m.converged else ("no (diverged)" if m.diverged else "no"), f"{m.settling_time:.3f}" if m.converged else "-"]
        lines.append(f"| {d:g} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    (out / "claims.md").write_text(text + "\n")
    if not a.quiet:
        print(text)
        print(f"wrote {out}/fig1_attitude.png, fig2_angular_velocity.png, fig3_control_input.png, claims.md")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadattitude`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from .analysis import cmd_margin

    handlers = {"sweep": _cmd_sweep, "reproduce": _cmd_reproduce, "episode": _cmd_episode, "margin": cmd_margin}
    try:
        return handlers[args.command](args)
    except (ValueError, OSError) as exc:
        message = " ".join(str(exc).split())
        sys.stderr.write(f"quadattitude {args.command}: error: {message}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("quadattitude: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

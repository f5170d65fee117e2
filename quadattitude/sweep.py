"""The benchmark harness: a grid of episodes over controller x delay x inertia x initial state.

A :class:`SweepConfig` names the grid; :func:`episodes` expands it; :func:`run_sweep` runs
the episodes in lockstep batches on ``mujoco.batch.Batch`` (through
:func:`quadattitude.simulator.run_batch`, the same loop as :func:`quadattitude.simulate`),
appends one durable CSV row per finished episode and can resume a killed sweep.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
import multiprocessing as mp
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from . import _validate
from .controllers import DEFAULT_K_OMEGA, DEFAULT_K_R, _kernels, make_controller, uses_delay_model
from .grid import check_scales
from .initial import RANDOM_RATE_MAX, initial_conditions
from .metrics import EpisodeMetrics
from .model import CONTROL_DT, PAPER_INERTIA
from .simulator import horizon_steps, run_batch

__all__ = [
    "SweepConfig",
    "Episode",
    "RANDOM_RATE_MAX",
    "STANDARD_DELAYS",
    "STANDARD_SCALES",
    "CSV_COLUMNS",
    "initial_conditions",
    "episodes",
    "run_sweep",
    "read_results",
    "SweepRefused",
]

STANDARD_DELAYS: tuple[float, ...] = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
STANDARD_SCALES: tuple[float, ...] = (0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3)
#: Episodes per lockstep batch at most: bounds the work a kill can lose.
MAX_BATCH: int = 64

CSV_COLUMNS: tuple[str, ...] = (
    "episode", "controller", "delay", "delay_model", "inertia_scale",
    "inertia_scale_x", "inertia_scale_y", "inertia_scale_z", "initial",
    "converged", "settling_time", "final_angle_deg", "final_rate", "max_angle_deg",
    "peak_torque", "effort", "diverged", "end_time", "wall_s",
)


class SweepRefused(ValueError):
    """The output directory cannot take this sweep (exists, differs, unwritable)."""


@dataclass(frozen=True)
class SweepConfig:
    """A benchmark grid. Inertia scale = true plant inertia / controller's model inertia.

    The controllers' model inertia is the paper's; the plant's is ``scale * PAPER_INERTIA``
    per axis. ``delay_mismatch`` is D_hat / D for controllers with a model delay (the
    predictors); D_hat is rounded to the nearest control period and recorded.
    """

    controllers: tuple[str, ...] = ("lee", "predictor")
    delays: tuple[float, ...] = STANDARD_DELAYS
    inertia_scales: tuple[tuple[float, float, float], ...] = tuple((s, s, s) for s in STANDARD_SCALES)
    delay_mismatch: tuple[float, ...] = (1.0,)
    initial: str = "paper"
    n_initial: int = 1
    seed: int = 0
    k_R: float = DEFAULT_K_R
    k_Omega: float = DEFAULT_K_OMEGA
    horizon: float = 10.0
    control_dt: float = CONTROL_DT

    def validate(self) -> None:
        """Raise ``ValueError`` with a one-line reason for any invalid axis or value."""
        if not self.controllers:
            raise ValueError("--controllers is empty")
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError("--controllers has repeated names")
        for axis, values in (("--delays", self.delays), ("--inertia-scales", self.inertia_scales), ("--delay-mismatch", self.delay_mismatch)):
            if not values:
                raise ValueError(f"{axis} is empty")
        for d in self.delays:
            _validate.delay_steps(d, self.control_dt, "--delays value")
        check_scales(list(self.inertia_scales), "--inertia-scales")
        for m in self.delay_mismatch:
            if not (math.isfinite(m) and m >= 0):
                raise ValueError(f"--delay-mismatch values must be finite and >= 0, got {m!r}")
        _validate.gain(self.k_R, "k_R (--gains)")
        _validate.gain(self.k_Omega, "k_Omega (--gains)")
        horizon_steps(self.horizon, self.control_dt)
        if self.initial not in ("paper", "random") or self.n_initial < 1:
            raise ValueError(f"--initial must be 'paper' or 'random:N', got {self.initial}:{self.n_initial}")
        for name in self.controllers:
            make_controller(name, delay=self.delays[0], control_dt=self.control_dt, k_R=self.k_R, k_Omega=self.k_Omega)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["inertia_scales"] = [list(s) for s in self.inertia_scales]
        for k in ("controllers", "delays", "delay_mismatch"):
            d[k] = list(d[k])
        return d


@dataclass(frozen=True)
class Episode:
    """One cell of the grid with its initial state."""

    index: int
    controller: str
    delay: float
    delay_model: float | None  # None for controllers without a model delay
    scale: tuple[float, float, float]
    initial: str
    R0: NDArray[np.float64] = field(repr=False, compare=False)
    omega0: NDArray[np.float64] = field(repr=False, compare=False)


def episodes(config: SweepConfig) -> list[Episode]:
    """All episodes of the grid, in a fixed order; ``index`` is the row's id."""
    ics = initial_conditions(config.initial, config.n_initial, config.seed)
    out: list[Episode] = []
    dt = config.control_dt
    for name in config.controllers:
        mismatches: Sequence[float | None] = config.delay_mismatch if uses_delay_model(name, config.control_dt) else (None,)
        for d in config.delays:
            delay = _validate.delay_steps(d, dt) * dt
            for m in mismatches:
                d_model = None if m is None else round(m * delay / dt) * dt
                for scale in config.inertia_scales:
                    for ic_id, R0, w0 in ics:
                        out.append(Episode(len(out), name, delay, d_model, scale, ic_id, R0, w0))
    return out


def _fmt(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def _row(ep: Episode, m: EpisodeMetrics, wall_s: float) -> dict[str, str]:
    uniform = ep.scale[0] == ep.scale[1] == ep.scale[2]
    return {
        "episode": str(ep.index),
        "controller": ep.controller,
        "delay": _fmt(ep.delay),
        "delay_model": _fmt(ep.delay_model),
        "inertia_scale": _fmt(ep.scale[0]) if uniform else "",
        "inertia_scale_x": _fmt(ep.scale[0]),
        "inertia_scale_y": _fmt(ep.scale[1]),
        "inertia_scale_z": _fmt(ep.scale[2]),
        "initial": ep.initial,
        "converged": str(m.converged).lower(),
        "settling_time": _fmt(m.settling_time),
        "final_angle_deg": _fmt(m.final_angle_deg),
        "final_rate": _fmt(m.final_rate),
        "max_angle_deg": _fmt(m.max_angle_deg),
        "peak_torque": _fmt(m.peak_torque),
        "effort": _fmt(m.effort),
        "diverged": str(m.diverged).lower(),
        "end_time": _fmt(m.end_time),
        "wall_s": f"{wall_s:.6f}",
    }


def run_episodes(config: SweepConfig, batch: Sequence[Episode], progress: Callable[[int], None] | None = None) -> list[dict[str, str]]:
    """Run ``batch`` in lockstep (one MuJoCo batch, one controller per group); CSV rows.

    Episodes of one controller form one controller batch; controllers with a model delay
    (an attribute ``delay_model``) get one D_hat per row, as an array. ``wall_s`` of each
    row is the batch's wall time divided by its number of episodes.
    """
    t0 = time.perf_counter()
    # one controller per name: the predictors take a per-row D_hat, and rows sorted by
    # D_hat fill the predictor's vector blocks with equal horizons
    order = sorted(range(len(batch)), key=lambda i: (config.controllers.index(batch[i].controller), batch[i].delay_model or 0.0, i))
    eps = [batch[i] for i in order]
    groups = []
    start = 0
    while start < len(eps):
        stop = start
        while stop < len(eps) and eps[stop].controller == eps[start].controller:
            stop += 1
        rows = eps[start:stop]
        options: dict[str, Any] = {"k_R": config.k_R, "k_Omega": config.k_Omega}
        if rows[0].delay_model is not None:
            options["delay_model"] = np.array([e.delay_model for e in rows])
        ctrl = make_controller(rows[0].controller, delay=np.array([e.delay for e in rows]), control_dt=config.control_dt, **options)
        groups.append((ctrl, range(start, stop)))
        start = stop
    res = run_batch(
        groups,
        np.array([e.delay for e in eps]),
        config.horizon,
        np.array([e.R0 for e in eps]),
        np.array([e.omega0 for e in eps]),
        np.array([np.asarray(e.scale) * PAPER_INERTIA for e in eps]),
        control_dt=config.control_dt,
        progress=progress,
    )
    wall = (time.perf_counter() - t0) / len(eps)
    return [_row(ep, res.metrics(b), wall) for b, ep in enumerate(eps)]


def _versions() -> dict[str, str]:
    from . import __version__

    return {"quadattitude": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__}


def _config_record(config: SweepConfig) -> dict[str, Any]:
    return {"config": config.as_dict(), "versions": _versions()}


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out.extend(_differences(a, b, f"{prefix}{key}."))
        elif a != b:
            out.append(f"{prefix}{key}: {json.dumps(a)} there, {json.dumps(b)} now")
    return out


def read_results(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """Rows of a results.csv; a last line cut short by a kill is ignored."""
    text = Path(path).read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(text.splitlines()))
    return [r for r in rows if None not in r and all(v is not None for v in r.values())]


def prepare_output(config: SweepConfig, out_dir: Path, resume: bool) -> set[int]:
    """Check and set up ``out_dir``; return the episode ids already done (for --resume).

    Refuses (``SweepRefused``) before writing anything when the directory holds another
    sweep or a different configuration, or cannot be written.
    """
    record = _config_record(config)
    cfg_path, csv_path = out_dir / "config.json", out_dir / "results.csv"
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepRefused(f"--out {out_dir} exists and is not a directory")
    done: set[int] = set()
    if resume:
        if not cfg_path.is_file():
            raise SweepRefused(f"--resume: {cfg_path} does not exist; nothing to resume")
        try:
            old = json.loads(cfg_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SweepRefused(f"--resume: cannot read {cfg_path}: {exc}") from None
        diff = _differences(old, record)
        if diff:
            raise SweepRefused(f"--resume: {out_dir} was made with a different configuration: " + "; ".join(diff))
        if csv_path.is_file():
            rows = read_results(csv_path)
            done = {int(r["episode"]) for r in rows}
            # drop a partial last line left by a kill, so appends start on a fresh line
            with open(csv_path, "r+") as fh:
                text = fh.read()
                if text and not text.endswith("\n"):
                    fh.truncate(text.rfind("\n") + 1)
        return done
    if csv_path.exists() or cfg_path.exists():
        raise SweepRefused(f"--out {out_dir} already holds a sweep; use --resume to finish it or choose another --out")
    try:
        _validate.writable_dir(out_dir, "--out")
    except ValueError as exc:
        raise SweepRefused(str(exc)) from None
    tmp = cfg_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    os.replace(tmp, cfg_path)
    return done


def _chunks(todo: list[Episode], jobs: int) -> list[list[Episode]]:
    """Split episodes into lockstep batches with balanced work, at most MAX_BATCH each.

    Predictor episodes go in pieces of one (controller, D_hat) cell, up to LANES long, so a
    piece fills one vector block of the predictor with a single horizon; pieces are dealt
    longest horizon first to the batch with the least horizon work (LPT). The other
    episodes are then dealt round-robin in order of (controller, delay), so that similar
    ones spread evenly, which balances physics without a cost model (a Lee episode's
    length depends on when it diverges, unknown in advance).
    """
    n_batches = min(len(todo), max(jobs, math.ceil(len(todo) / MAX_BATCH)))
    out: list[list[Episode]] = [[] for _ in range(n_batches)]
    horizon_work = [0] * n_batches
    cells: dict[tuple[str, float], list[Episode]] = {}
    others = []
    for e in todo:
        if e.delay_model is None:
            others.append(e)
        else:
            cells.setdefault((e.controller, e.delay_model), []).append(e)
    pieces = [eps[i : i + _kernels.LANES] for eps in cells.values() for i in range(0, len(eps), _kernels.LANES)]
    for piece in sorted(pieces, key=lambda p: -(p[0].delay_model or 0.0)):
        fits = [i for i in range(n_batches) if len(out[i]) + len(piece) <= MAX_BATCH] or list(range(n_batches))
        i = min(fits, key=lambda j: (horizon_work[j], len(out[j])))
        out[i].extend(piece)
        horizon_work[i] += round((piece[0].delay_model or 0.0) / CONTROL_DT)
    # similar episodes (same controller and delay) alternate between batches; an odd one
    # goes to the batch with less predictor work
    dealt = [0] * n_batches
    for e in sorted(others, key=lambda e: (e.controller, e.delay, e.index)):
        i = min(range(n_batches), key=lambda j: (dealt[j], horizon_work[j], len(out[j])))
        out[i].append(e)
        dealt[i] += 1
    return [sorted(c, key=lambda e: e.index) for c in out if c]


_progress_counter: Any = None


def _worker_init(counter: Any) -> None:
    global _progress_counter
    _progress_counter = counter
    _kernels.warm_up()


def _worker(config: SweepConfig, batch: list[Episode]) -> list[dict[str, str]]:
    counter = _progress_counter

    def tick(steps: int) -> None:
        with counter.get_lock():
            counter.value += steps

    return run_episodes(config, batch, tick if counter is not None else None)


def run_sweep(
    config: SweepConfig,
    out_dir: str | os.PathLike[str],
    *,
    jobs: int = 1,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    while_waiting: Callable[[], None] | None = None,
) -> list[dict[str, str]]:
    """Run the grid into ``out_dir`` (config.json, results.csv); return all rows by episode.

    ``progress(done_steps, total_steps)`` is called as episodes advance. Rows are appended
    to results.csv, flushed and fsync'd as each batch finishes; ``resume=True`` runs only
    the episodes missing from it. ``while_waiting()`` runs once in this process while the
    worker processes compute (with ``jobs > 1``; the CLI loads matplotlib there).
    """
    config.validate()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"--jobs must be a positive integer, got {jobs!r}")
    out = Path(out_dir)
    all_eps = episodes(config)
    pool: ProcessPoolExecutor | None = None
    counter: Any = None
    if jobs > 1 and len(all_eps) > 1:
        # each worker loads the compiled kernels (numba's start-up, 0.2 s) in its
        # initializer, all in parallel; the fork context starts them at the first submit
        ctx = mp.get_context("fork")
        counter = ctx.Value("q", 0)
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init, initargs=(counter,))
    try:
        return _run(config, out, all_eps, jobs, resume, progress, while_waiting, pool, counter)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)


def _run(
    config: SweepConfig,
    out: Path,
    all_eps: list[Episode],
    jobs: int,
    resume: bool,
    progress: Callable[[int, int], None] | None,
    while_waiting: Callable[[], None] | None,
    pool: ProcessPoolExecutor | None,
    counter: Any,
) -> list[dict[str, str]]:
    done = prepare_output(config, out, resume)
    todo = [e for e in all_eps if e.index not in done]
    csv_path = out / "results.csv"
    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    n_steps = horizon_steps(config.horizon, config.control_dt)
    total = len(todo) * n_steps
    with open(csv_path, "a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, lineterminator="\n")
        if new_file:
            writer.writeheader()
            fh.flush()
            os.fsync(fh.fileno())

        def emit(rows: list[dict[str, str]]) -> None:
            writer.writerows(rows)
            fh.flush()
            os.fsync(fh.fileno())

        if todo:
            batches = _chunks(todo, jobs)
            if pool is None or len(batches) == 1:
                finished = 0
                for batch in batches:
                    base = finished

                    def tick(steps: int) -> None:
                        nonlocal finished
                        finished += steps
                        if progress:
                            progress(finished, total)

                    emit(run_episodes(config, batch, tick))
                    finished = base + len(batch) * n_steps
            else:
                pending: set[Future[list[dict[str, str]]]] = {pool.submit(_worker, config, b) for b in batches}
                if while_waiting is not None:
                    while_waiting()  # the workers were forked before: they inherit none of it
                while pending:
                    ready, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                    for fut in ready:
                        emit(fut.result())
                    if progress:
                        progress(min(counter.value, total), total)
        if progress:
            progress(total, total)
    rows = read_results(csv_path)
    return sorted(rows, key=lambda r: int(r["episode"]))

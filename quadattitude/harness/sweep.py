"""The benchmark harness: a grid of episodes over controller x delay x inertia x initial state.

A :class:`SweepConfig` names the grid (and each controller's options); :func:`episodes`
expands it into :class:`~quadattitude.runner.Episode` s; :func:`run_sweep` runs them through
the one episode pipeline (:func:`quadattitude.runner.run_episodes`: lockstep batches on an
executor) and appends one durable CSV row per finished episode
(:mod:`quadattitude.harness.store`); ``resume=True`` finishes a killed sweep.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .. import _validate
from ..controllers import controller_spec
from ..model import STANDARD_DELAYS
from ..runner import BatchDone, Episode, EpisodesJob, Executor, make_executor, run_episodes
from ..sim.initial import RANDOM_RATE_MAX, initial_conditions
from ..sim.loop import horizon_steps
from ..sim.metrics import EpisodeMetrics
from .config import STANDARD_SCALES, SweepConfig
from .store import CSV_COLUMNS, OutputLock, ResultsCsv, SweepRefused, prepare_output, read_results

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
    "sweep_into",
    "sweep_in_held",
    "check_output",
    "read_results",
    "SweepRefused",
]

def episodes(config: SweepConfig) -> list[Episode]:
    """All episodes of the grid, in a fixed order; ``key`` is the row's id (0, 1, ...), and a
    controller tuned at a delay carries its tuned options there. ``config`` is prepared
    (:meth:`~quadattitude.harness.SweepConfig.prepare`: its plugins are loaded)."""
    ics = initial_conditions(config.initial, config.n_initial, config.seed)
    out: list[Episode] = []
    dt = config.control_dt
    for scenario in config.scenarios_by_name():
        for name in config.controllers:
            mismatches: Sequence[float | None] = config.delay_mismatch if controller_spec(name).compensates_delay else (None,)
            for d in config.delays:
                delay = _validate.delay_steps(d, dt) * dt
                tuned = config.tuned_for(name, delay) if config.tuned else None
                for m in mismatches:
                    d_model = None if m is None else round(m * delay / dt) * dt
                    for scale in config.inertia_scales:
                        for i, (ic_id, R0, w0) in enumerate(ics):
                            out.append(Episode(len(out), name, delay, d_model, scale, R0, w0, i, tuned, scenario, ic_id))
    return out


def _fmt(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def _row(ep: Episode, m: EpisodeMetrics, wall_s: float, band: tuple[float, float], dwell_s: float | None, seed: int) -> dict[str, str]:
    scale = ep.inertia_scale
    uniform = scale[0] == scale[1] == scale[2]
    return {
        "episode": str(ep.key),
        "controller": ep.controller,
        "delay": _fmt(ep.delay_s),
        "delay_model": _fmt(ep.delay_model_s),
        "inertia_scale": _fmt(scale[0]) if uniform else "",
        "inertia_scale_x": _fmt(scale[0]),
        "inertia_scale_y": _fmt(scale[1]),
        "inertia_scale_z": _fmt(scale[2]),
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
        "scenario": ep.scenario,
        "success_angle_deg": _fmt(band[0]),
        "success_rate": _fmt(band[1]),
        "rms_angle_deg": _fmt(m.rms_angle_deg),
        "saturation_fraction": _fmt(m.saturation_fraction),
        "reason": m.reason,
        "success_dwell_s": _fmt(dwell_s),
        "time_in_band": _fmt(m.time_in_band),
        "rms_final_angle_deg": _fmt(m.rms_final_angle_deg),
        "rms_final_rate": _fmt(m.rms_final_rate),
        "noise_seed": f"{seed}:{ep.seed_id}",
    }


def run_sweep(config: SweepConfig, out_dir: str | os.PathLike[str], **options: Any) -> list[dict[str, str]]:
    """``sweep_into(config, out_dir)``, then all rows of its results.csv sorted by episode id
    (for a large grid, stream them instead: ``quadattitude.harness.store.iter_results``)."""
    csv_path = sweep_into(config, out_dir, **options)
    return sorted(read_results(csv_path), key=lambda r: int(r["episode"]))


def sweep_into(
    config: SweepConfig,
    out_dir: str | os.PathLike[str],
    *,
    jobs: int | None = 1,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    while_waiting: Callable[[], None] | None = None,
    executor: Executor | str | None = None,
    start_method: str = "fork",
    force: bool = False,
    notify: Callable[[str], None] | None = None,
    ray_address: str | None = None,
) -> Path:
    """Run the grid into ``out_dir`` (config.json, results.csv); return the CSV's path.

    ``progress(done_steps, total_steps)`` is called as episodes advance. Rows are appended
    to results.csv, flushed and fsync'd as each batch finishes; ``resume=True`` runs only
    the episodes missing from it (damaged lines are set aside and their episodes run
    again; ``notify(message)`` says so). ``force=True`` replaces a sweep or files of the
    same names already in ``out_dir``. One run owns ``out_dir`` at a time
    (:class:`~quadattitude.harness.lock.OutputLock`). ``executor`` runs the batches
    (default: in this process for ``jobs=1``, else a process pool of ``jobs`` workers with
    ``start_method``): an :class:`~quadattitude.runner.Executor`, or its name,
    ``"local"`` or ``"ray"`` (Ray tasks at ``ray_address``, with ``jobs`` workers; see
    :mod:`~quadattitude.runner.ray`); the rows are the same on any of them.
    ``while_waiting()`` runs once in this process while workers compute
    (the CLI loads matplotlib there).
    """
    config.prepare()
    out = Path(out_dir)
    check_output(out, resume, force)
    with OutputLock(out):
        return sweep_in_held(config, out, jobs=jobs, resume=resume, progress=progress, while_waiting=while_waiting, executor=executor,
                             start_method=start_method, force=force, notify=notify, ray_address=ray_address)


def check_output(out: Path, resume: bool, force: bool, what: str = "sweep") -> None:
    """Refuse (before anything is locked or written) ``--resume`` with ``--force``, and a
    ``--resume`` of a directory that does not exist."""
    if resume and force:
        raise ValueError(f"--resume and --force contradict each other: finish the {what} in --out, or replace it")
    if resume and not Path(out).is_dir():
        raise SweepRefused(f"--resume: {out} does not exist; nothing to resume")


def sweep_in_held(
    config: SweepConfig,
    out: Path,
    *,
    jobs: int | None = 1,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    while_waiting: Callable[[], None] | None = None,
    executor: Executor | str | None = None,
    start_method: str = "fork",
    force: bool = False,
    notify: Callable[[str], None] | None = None,
    ray_address: str | None = None,
) -> Path:
    """:func:`sweep_into` for a caller that has validated ``config``, checked the directory
    (:func:`check_output`) and holds ``out``'s :class:`~quadattitude.harness.lock.OutputLock`
    (the ``sweep`` command, which keeps it until its reports are written; a bench run)."""
    jobs = None if jobs is None else _validate.positive_int(jobs, "--jobs")
    if isinstance(executor, str):
        from ..runner.executors import EXECUTORS

        if executor not in EXECUTORS:
            raise ValueError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
        if executor == "ray":
            from ..runner.ray import require_ray

            require_ray()  # before anything is written
    return _run_locked(config, Path(out), jobs, resume, progress, while_waiting, executor, start_method, force, notify, ray_address)


def _belongs(all_eps: Sequence[Episode], config: SweepConfig) -> Callable[[dict[str, str]], str | None]:
    """A check that a results.csv row is the episode of its id in this grid: same cell
    (controller, scenario, start, delay, D_hat, inertia scale), success band and horizon.
    What rows do not record (the seed of the starts, the gains) cannot be checked."""
    scenarios = config.scenarios_by_name()
    horizon_s = _validate.horizon_steps(config.horizon, config.control_dt) * config.control_dt

    def check(row: dict[str, str]) -> str | None:
        i = int(row["episode"])
        if not 0 <= i < len(all_eps):
            return f"episode id {i} is not in this sweep (0 to {len(all_eps) - 1})"
        e = all_eps[i]
        try:
            same = (
                row["controller"] == e.controller and row["scenario"] == e.scenario and row["initial"] == e.initial
                and abs(float(row["delay"]) - e.delay_s) < 1e-9
                and all(abs(float(row[f"inertia_scale_{a}"]) - s) < 1e-9 for a, s in zip("xyz", e.inertia_scale))
                and (e.delay_model_s is None) == (row["delay_model"] == "")
                and (e.delay_model_s is None or abs(float(row["delay_model"]) - e.delay_model_s) < 1e-9)
            )
        except ValueError:
            same = False
        if not same:
            return f"episode {i} is not this sweep's episode {i} ({e.controller}, D = {e.delay_s:g} s, {e.initial}, {e.scenario})"
        scenario = scenarios[e.scenario]
        try:
            band = (float(row["success_angle_deg"]), float(row["success_rate"]))
            ran = float(row["end_time"])
        except ValueError:
            return f"episode {i}: its success band or end time is not a number"
        if band != (scenario.success_angle_deg, scenario.success_rate_rad_s) or row.get("success_dwell_s", "") != _fmt(scenario.success_dwell_s):
            return f"episode {i} was judged with another success band ({band[0]:g} deg, {band[1]:g} rad/s, dwell {row.get('success_dwell_s') or 'to the end'})"
        if row["diverged"] != "true" and abs(ran - horizon_s) > 1e-9:
            return f"episode {i} ran {ran:g} s, not this sweep's horizon {horizon_s:g} s"
        return None

    return check


def _run_locked(
    config: SweepConfig, out: Path, jobs: int | None, resume: bool, progress: Callable[[int, int], None] | None,
    while_waiting: Callable[[], None] | None, executor: Executor | str | None, start_method: str, force: bool,
    notify: Callable[[str], None] | None, ray_address: str | None = None,
) -> Path:
    scenarios = config.scenarios_by_name()  # resolved once: TOML files are not read again, the batches carry them
    job = EpisodesJob(config.plugins, tuple(controller_spec(n) for n in config.controllers))

    # a resume reads the episodes done first, to size the pool (never more workers than
    # batches); a fresh sweep starts its workers (or connects to Ray) before it writes
    # anything, so an executor that fails leaves --out as it was, and the workers load
    # their kernels while this process prepares --out and builds the episodes (which
    # forked workers then do not inherit)
    all_eps: list[Episode] | None = None
    done: set[int] | None = None
    if resume:
        all_eps = episodes(config)
        done = prepare_output(config, out, True, force=force, check=_belongs(all_eps, config), notify=notify)
        todo_n = len(all_eps) - len(done)
    else:
        todo_n = config.n_episodes
    if executor is None or isinstance(executor, str):
        executor = make_executor(jobs, max(1, todo_n), start_method, executor or "local", ray_address)
    executor.start(job)
    try:
        if done is None:
            done = prepare_output(config, out, False, force=force, notify=notify)
        if all_eps is None:
            all_eps = episodes(config)
        todo = [e for e in all_eps if e.key not in done]
        by_key = {e.key: e for e in todo}
        csv_path = out / "results.csv"
        n_steps = horizon_steps(config.horizon, config.control_dt)
        total = len(todo) * n_steps
        ticked = finished = 0

        def tick(steps: int) -> None:
            nonlocal ticked
            ticked += steps
            if progress:
                progress(min(total, max(ticked, finished)), total)

        with ResultsCsv(csv_path) as sink:

            def write(batch: BatchDone) -> None:
                nonlocal finished
                wall = batch.wall_s / len(batch.metrics)
                rows = []
                for key, m in batch.metrics:
                    e = by_key[key]
                    w = scenarios[e.scenario]
                    rows.append(_row(e, m, wall, (w.success_angle_deg, w.success_rate_rad_s), w.success_dwell_s, config.seed))
                sink.append(sorted(rows, key=lambda r: int(r["episode"])))
                finished += len(rows) * n_steps
                if progress:
                    progress(min(total, max(ticked, finished)), total)

            run_episodes(todo, scenarios, config.horizon, config.seed, {n: config.options_for(n) for n in config.controllers},
                         control_dt=config.control_dt, executor=executor, base_plant=config.plant, rank=config.controllers,
                         on_batch=write, tick=tick, idle=while_waiting, keep=False)
        if progress:
            progress(total, total)
    finally:
        executor.close()
    return csv_path

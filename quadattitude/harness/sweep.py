"""The benchmark harness: a grid of episodes over controller x delay x inertia x initial state.

A :class:`SweepConfig` names the grid (and each controller's options); :func:`episodes`
expands it into :class:`~quadattitude.runner.Episode` s; :func:`run_sweep` runs them through
the one episode pipeline (:func:`quadattitude.runner.run_episodes`: lockstep batches on an
executor) and appends one durable CSV row per finished episode
(:mod:`quadattitude.harness.store`); ``resume=True`` finishes a killed sweep.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate
from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R, controller_spec, load_plugin, make_controller
from ..sim.initial import RANDOM_RATE_MAX, initial_conditions
from ..sim.metrics import EpisodeMetrics
from ..model import CONTROL_DT, STANDARD_DELAYS
from ..plant import PlantParams, Scenario
from ..plant.scenario import scenario as as_scenario
from ..runner import BatchDone, Episode, EpisodesJob, Executor, make_executor, run_episodes
from ..sim.loop import horizon_steps
from .grid import check_scales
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
    "read_results",
    "SweepRefused",
]

STANDARD_SCALES: tuple[float, ...] = (0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3)

_Options = tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]


def _freeze_options(options: Mapping[str, Mapping[str, Any]] | _Options) -> _Options:
    items = options.items() if isinstance(options, Mapping) else options
    out = []
    for name, opts in items:
        pairs = opts.items() if isinstance(opts, Mapping) else opts
        out.append((str(name), tuple(sorted((str(k), tuple(v) if isinstance(v, list) else v) for k, v in pairs))))
    return tuple(sorted(out))


def _worlds(specs: tuple[str, ...]) -> tuple[tuple[str, Scenario], ...]:
    out: dict[str, Scenario] = {}
    for spec in specs:
        world = as_scenario(spec)
        if world.name in out:
            raise ValueError(f"--scenarios: two scenarios are named {world.name!r}")
        out[world.name] = world
    return tuple(out.items())


@dataclass(frozen=True)
class SweepConfig:
    """A benchmark grid. Inertia scale = true plant inertia / controller's model inertia.

    The controllers' model inertia is the paper's; the plant's is ``scale * PAPER_INERTIA``
    per axis. ``delay_mismatch`` is D_hat / D for controllers that compensate a delay
    (their spec says so); D_hat is rounded to the nearest control period and recorded.

    ``k_R``, ``k_Omega`` are the shorthand for every controller that declares those
    options; ``controller_options`` (``{name: {option: value}}``, the CLI's ``--set``) sets
    any declared option of one controller and wins over the shorthand. ``plugins`` are
    modules imported (in every worker too) before the controllers are looked up. ``plant``
    is the base plant of every episode; an inertia scale multiplies its inertia.
    ``scenarios`` (names of ``quadattitude.plant.SCENARIOS`` or TOML files) is the
    outermost grid axis: each scenario's effects replace the base plant's (the ``paper``
    world keeps them) and its success band judges settling. Random effects draw from
    ``episode_seed(seed, index of the initial condition)`` (common random numbers: every
    controller, delay and inertia scale sees the same noise from the same start), the same
    on any executor and any ``--jobs``.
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
    controller_options: _Options = field(default=())
    plugins: tuple[str, ...] = ()
    plant: PlantParams = field(default_factory=PlantParams)
    scenarios: tuple[str, ...] = ("paper",)
    #: tuned options per controller and delay (``quadattitude tune``'s tuned.json, ``--tuned``):
    #: ``((controller, ((delay_s, ((option, value), ...)), ...)), ...)``; they override the
    #: shorthand and ``controller_options`` for that controller at that delay
    tuned: tuple[tuple[str, tuple[tuple[float, tuple[tuple[str, Any], ...]], ...]], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "controller_options", _freeze_options(self.controller_options))
        object.__setattr__(self, "plugins", tuple(self.plugins))
        object.__setattr__(self, "scenarios", tuple(str(s) for s in self.scenarios))
        object.__setattr__(self, "tuned", tuple(
            (str(name), tuple((float(d), tuple(sorted((str(k), v) for k, v in dict(opts).items()))) for d, opts in per_delay))
            for name, per_delay in self.tuned
        ))

    def tuned_for(self, name: str, delay_s: float) -> dict[str, Any] | None:
        """The tuned options of ``name`` at ``delay_s``, or None when it was not tuned."""
        for n, per_delay in self.tuned:
            if n == name:
                for d, opts in per_delay:
                    if abs(d - delay_s) < 1e-6:
                        return controller_spec(name).resolve(dict(opts))
                raise ValueError(f"--tuned: {name} was not tuned at D = {delay_s:g} s (tuned: {', '.join(f'{d:g}' for d, _ in per_delay)})")
        return None

    def worlds(self) -> dict[str, Scenario]:
        """The scenarios by name (a TOML file's name is its stem), read from their specs."""
        return dict(_worlds(self.scenarios))

    def load_plugins(self) -> None:
        """Import the ``plugins`` modules (they register controllers)."""
        for module in self.plugins:
            load_plugin(module)

    def options_for(self, name: str) -> dict[str, Any]:
        """The options controller ``name`` is built with: the ``--gains`` shorthand where it
        declares ``k_R`` / ``k_Omega``, then its ``controller_options``, all checked by its spec."""
        spec = controller_spec(name)
        opts: dict[str, Any] = {}
        for key, value in (("k_R", self.k_R), ("k_Omega", self.k_Omega)):
            if spec.has_option(key):
                opts[key] = value
        opts.update(dict(dict(self.controller_options).get(name, ())))
        return spec.resolve(opts)

    def validate(self) -> None:
        """Raise ``ValueError`` with a one-line reason for any invalid axis or value."""
        self.load_plugins()
        if not self.controllers:
            raise ValueError("--controllers is empty")
        if not self.scenarios:
            raise ValueError("--scenarios is empty")
        self.worlds()
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError("--controllers has repeated names")
        for axis, values in (("--delays", self.delays), ("--inertia-scales", self.inertia_scales), ("--delay-mismatch", self.delay_mismatch)):
            if not values:
                raise ValueError(f"{axis} is empty")
        for d in self.delays:
            _validate.delay_steps(d, self.control_dt, "--delays value")
        if not isinstance(self.plant, PlantParams):
            raise ValueError(f"plant must be a quadattitude.plant.PlantParams, got {self.plant!r}")
        check_scales(list(self.inertia_scales), "--inertia-scales", self.plant.inertia_array)
        for m in self.delay_mismatch:
            if not (math.isfinite(m) and m >= 0):
                raise ValueError(f"--delay-mismatch values must be finite and >= 0, got {_validate.show(m)}")
            if m * max(self.delays) > _validate.MAX_DELAY_S:
                raise ValueError(f"--delay-mismatch {m:g}: D_hat = {m:g} x {max(self.delays):g} s is longer than the longest model delay {_validate.MAX_DELAY_S:g} s")
        if self.initial == "random":
            _validate.integer(self.n_initial, "--initial random:N", low=1, high=_validate.MAX_INITIAL)
        n = self.n_episodes
        if n > _validate.MAX_EPISODES:
            raise ValueError(f"the grid holds {n} episodes, more than {_validate.MAX_EPISODES} in one sweep; split it (fewer --delays, --inertia-scales, --initial) into several sweeps")
        _validate.integer(self.seed, "--seed", low=0)
        _validate.gain(self.k_R, "k_R (--gains)")
        _validate.gain(self.k_Omega, "k_Omega (--gains)")
        _validate.horizon_steps(self.horizon, self.control_dt, "--horizon")
        if self.initial not in ("paper", "random") or self.n_initial < 1:
            raise ValueError(f"--initial must be 'paper' or 'random:N', got {self.initial}:{self.n_initial}")
        for name, opts in self.controller_options:
            if name not in self.controllers:
                raise ValueError(f"--set names controller {name!r}, which is not in --controllers ({', '.join(self.controllers)})")
            if controller_spec(name).compensates_delay and any(k == "delay_model" for k, _ in opts):
                raise ValueError(f"--set {name}.delay_model: the sweep sets D_hat per episode; use --delay-mismatch")
        for name in self.controllers:
            make_controller(name, delay=self.delays[0], control_dt=self.control_dt, **self.options_for(name))
        for name, _ in self.tuned:
            if name not in self.controllers:
                raise ValueError(f"--tuned tunes {name!r}, which is not in --controllers ({', '.join(self.controllers)})")
            for d in self.delays:
                self.tuned_for(name, _validate.delay_steps(d, self.control_dt) * self.control_dt)

    @property
    def n_episodes(self) -> int:
        """Episodes in the grid, counted without building it."""
        n_ic = 1 if self.initial == "paper" else self.n_initial
        per_delay = sum(len(self.delay_mismatch) if controller_spec(c).compensates_delay else 1 for c in self.controllers)
        return len(self.scenarios) * per_delay * len(self.delays) * len(self.inertia_scales) * n_ic

    def as_dict(self) -> dict[str, Any]:
        """The configuration as JSON data, with each controller's resolved options and factory."""
        d: dict[str, Any] = {f: getattr(self, f) for f in self.__dataclass_fields__}
        d["controller_options"] = {name: dict(opts) for name, opts in self.controller_options}
        d["tuned"] = {name: [{"delay_s": dl, "options": dict(o)} for dl, o in per_delay] for name, per_delay in self.tuned}
        d["plant"] = self.plant.as_dict()
        d["scenario_parameters"] = {name: w.as_dict() for name, w in self.worlds().items()}
        specs = {}
        for name in self.controllers:
            spec = controller_spec(name)
            specs[name] = {
                "factory": f"{getattr(spec.factory, '__module__', '?')}:{getattr(spec.factory, '__qualname__', repr(spec.factory))}",
                "compensates_delay": spec.compensates_delay,
                "shadows_builtin": spec.shadows_builtin,
                "options": self.options_for(name),
            }
        d["controller_specs"] = specs
        return json.loads(json.dumps(d, default=_json_default))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    raise TypeError(f"{obj!r} is not JSON data")


def episodes(config: SweepConfig) -> list[Episode]:
    """All episodes of the grid, in a fixed order; ``key`` is the row's id (0, 1, ...), and a
    controller tuned at a delay carries its tuned options there."""
    config.load_plugins()
    ics = initial_conditions(config.initial, config.n_initial, config.seed)
    out: list[Episode] = []
    dt = config.control_dt
    for world in config.worlds():
        for name in config.controllers:
            mismatches: Sequence[float | None] = config.delay_mismatch if controller_spec(name).compensates_delay else (None,)
            for d in config.delays:
                delay = _validate.delay_steps(d, dt) * dt
                tuned = config.tuned_for(name, delay) if config.tuned else None
                for m in mismatches:
                    d_model = None if m is None else round(m * delay / dt) * dt
                    for scale in config.inertia_scales:
                        for i, (ic_id, R0, w0) in enumerate(ics):
                            out.append(Episode(len(out), name, delay, d_model, scale, R0, w0, i, tuned, world, ic_id))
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
    (:class:`~quadattitude.harness.store.OutputLock`). ``executor`` runs the batches
    (default: in this process for ``jobs=1``, else a process pool of ``jobs`` workers with
    ``start_method``): an :class:`~quadattitude.runner.Executor`, or its name,
    ``"local"`` or ``"ray"`` (Ray tasks at ``ray_address``, with ``jobs`` workers; see
    :mod:`~quadattitude.runner.ray`); the rows are the same on any of them.
    ``while_waiting()`` runs once in this process while workers compute
    (the CLI loads matplotlib there).
    """
    config.validate()
    jobs = None if jobs is None else _validate.positive_int(jobs, "--jobs")
    if isinstance(executor, str):
        from ..runner.executors import EXECUTORS

        if executor not in EXECUTORS:
            raise ValueError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
        if executor == "ray":
            from ..runner.ray import require_ray

            require_ray()  # before anything is written
    out = Path(out_dir)
    if resume and force:
        raise ValueError("--resume and --force contradict each other: finish the sweep in --out, or replace it")
    if resume and not out.is_dir():
        raise SweepRefused(f"--resume: {out} does not exist; nothing to resume")
    with OutputLock(out):
        return _run_locked(config, out, jobs, resume, progress, while_waiting, executor, start_method, force, notify, ray_address)


def _belongs(all_eps: Sequence[Episode], config: SweepConfig) -> Callable[[dict[str, str]], str | None]:
    """A check that a results.csv row is the episode of its id in this grid: same cell
    (controller, scenario, start, delay, D_hat, inertia scale), success band and horizon.
    What rows do not record (the seed of the starts, the gains) cannot be checked."""
    worlds = config.worlds()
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
        world = worlds[e.scenario]
        try:
            band = (float(row["success_angle_deg"]), float(row["success_rate"]))
            ran = float(row["end_time"])
        except ValueError:
            return f"episode {i}: its success band or end time is not a number"
        if band != (world.success_angle_deg, world.success_rate_rad_s) or row.get("success_dwell_s", "") != _fmt(world.success_dwell_s):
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
    worlds = config.worlds()  # resolved once: TOML files are not read again, the batches carry them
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
                    w = worlds[e.scenario]
                    rows.append(_row(e, m, wall, (w.success_angle_deg, w.success_rate_rad_s), w.success_dwell_s, config.seed))
                sink.append(sorted(rows, key=lambda r: int(r["episode"])))
                finished += len(rows) * n_steps
                if progress:
                    progress(min(total, max(ticked, finished)), total)

            run_episodes(todo, worlds, config.horizon, config.seed, {n: config.options_for(n) for n in config.controllers},
                         control_dt=config.control_dt, executor=executor, base_plant=config.plant, rank=config.controllers,
                         on_batch=write, tick=tick, idle=while_waiting)
        if progress:
            progress(total, total)
    finally:
        executor.close()
    return csv_path

"""The one episode pipeline: what every study runs (sweep, tune, bench, margin's maps and
Monte Carlo).

A study describes each episode as an :class:`Episode` (controller, delays on the control
grid, inertia scale, start, the id of its random streams, the scenario it runs in) and hands
them to :func:`run_episodes`, which

1. cuts them into lockstep batches with one rule (:func:`plan_batches`, at most
   ``MAX_BATCH`` episodes each, one scenario per batch);
2. runs each batch in this process or on an executor (``runner.executors``)
   started with the :class:`EpisodesJob`: one scenario becomes its plants and its run terms
   (:meth:`~quadattitude.plant.Scenario.plant_for`, :meth:`~quadattitude.plant.Scenario.run_terms`)
   in :func:`run_episode_batch` and nowhere else;
3. returns each episode's :class:`~quadattitude.sim.metrics.EpisodeMetrics` by key, batch by
   batch as they finish (``on_batch``), so that a sweep can write its rows as they come.

An episode's metrics do not depend on where it runs or what shares its batch: its random
streams come from ``episode_seed(seed, seed_id, stream)``.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..controllers import PREDICTOR_LANES, controller_spec, load_plugin
from ..controllers.base import ControllerSpec
from ..sim.metrics import EpisodeMetrics
from ..model import CONTROL_DT
from ..plant import PlantParams, Scenario, episode_seed
from ..plant.limits import ActuatorLimits
from ..sim.loop import controller_groups, run_batch
from .executors import Executor, make_executor

__all__ = ["Episode", "EpisodeBatch", "BatchDone", "EpisodesJob", "MAX_BATCH", "LANES", "plan_batches", "run_episode_batch",
           "run_episodes", "episode_executor", "prepare_worker"]

#: Episodes per lockstep batch at most, for every study: it bounds the work a kill can lose
#: (a sweep writes its rows batch by batch) and keeps enough batches to share between workers.
MAX_BATCH: int = 64
#: Episodes of one predictor cell that share a vector block of its horizon (the compiled
#: kernels' lanes, 8): a batch takes them together.
LANES: int = PREDICTOR_LANES


@dataclass(frozen=True)
class Episode:
    """One episode of a study.

    ``key`` names it in the results (a sweep's row id, a tune's (candidate, start)).
    ``delay_s`` is the true delay D and ``delay_model_s`` the D_hat a delay-compensating
    controller is told (None for the others), both whole control periods.
    ``inertia_scale`` is the plant's inertia over the base plant's, per axis. ``seed_id``
    names its random streams: every controller, delay and inertia of a study sees the same
    noise from the same start. ``options`` are this episode's controller options over the
    study's per-name ones (a tune candidate, a tuned file's options at this delay);
    ``scenario`` is the name of its scenario and ``initial`` the label of its start.
    """

    key: Hashable
    controller: str
    delay_s: float
    delay_model_s: float | None
    inertia_scale: tuple[float, float, float]
    R0: NDArray[np.float64] = field(repr=False, compare=False)
    omega0: NDArray[np.float64] = field(repr=False, compare=False)
    seed_id: int = 0
    options: Mapping[str, Any] | None = field(default=None, compare=False)
    scenario: str = "paper"
    initial: str = ""


@dataclass(frozen=True)
class EpisodeBatch:
    """Episodes run in lockstep in one scenario, with the options of each controller by name
    and the base plant an inertia scale multiplies."""

    episodes: tuple[Episode, ...]
    scenario: Scenario
    horizon_s: float
    seed: int
    options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    control_dt: float = CONTROL_DT
    #: the random stream (``plant.params.STREAMS``): evaluation, or tuning's disjoint one
    stream: int = 0
    base_plant: PlantParams | None = None
    #: the order of the controllers in the batch (None: by name)
    rank: tuple[str, ...] | None = None


@dataclass(frozen=True)
class BatchDone:
    """What one batch gives back: each episode's metrics by key, and the batch's wall time."""

    metrics: tuple[tuple[Hashable, EpisodeMetrics], ...]
    wall_s: float


def run_episode_batch(batch: EpisodeBatch, tick: Callable[[int], None] | None = None) -> BatchDone:
    """Run ``batch`` in lockstep on one plant batch, one controller per (name, options)."""
    t0 = time.perf_counter()
    eps = batch.episodes
    scenario = batch.scenario
    order, groups = controller_groups(
        [(e.controller, e.delay_s, e.delay_model_s) for e in eps], batch.options, control_dt=batch.control_dt,
        rank=batch.rank or sorted({e.controller for e in eps}), row_options=[e.options for e in eps],
        actuator_limits=ActuatorLimits.of(scenario.plant_params()),
    )
    rows = [eps[i] for i in order]
    plants: dict[tuple[float, float, float], PlantParams] = {}
    for e in rows:
        if e.inertia_scale not in plants:
            plants[e.inertia_scale] = scenario.plant_for(e.inertia_scale, batch.base_plant)
    res = run_batch(
        groups, np.array([e.delay_s for e in rows]), batch.horizon_s, np.array([e.R0 for e in rows]),
        np.array([e.omega0 for e in rows]), [plants[e.inertia_scale] for e in rows], control_dt=batch.control_dt,
        progress=tick, seeds=[episode_seed(batch.seed, e.seed_id, batch.stream) for e in rows], **scenario.run_terms(),
    )
    return BatchDone(tuple((e.key, res.metrics(b)) for b, e in enumerate(rows)), time.perf_counter() - t0)


def prepare_worker(plugins: Sequence[str], specs: Sequence[ControllerSpec]) -> None:
    """In a worker before its first batch: import the plugins, register the controllers
    registered at run time in the parent, and load the compiled kernels."""
    from .._startup import gc_paused
    from ..controllers import warm_up_kernels
    from ..controllers.registry import ensure_registered
    from ..plant import warm_up_kernels as warm_up_plant

    for m in plugins:
        load_plugin(m)
    for spec in specs:
        ensure_registered(spec)
    with gc_paused():  # numba's target context: ~1e5 long-lived objects (quadattitude._startup)
        warm_up_kernels([s.name for s in specs])
        warm_up_plant()


@dataclass(frozen=True)
class EpisodesJob:
    """The :class:`~quadattitude.runner.BatchJob` of :class:`EpisodeBatch` es: it
    carries the controllers' specs, so a worker started with ``spawn`` knows controllers
    registered at run time, and the plugins that register them."""

    plugins: tuple[str, ...] = ()
    specs: tuple[ControllerSpec, ...] = ()

    def prepare(self) -> None:
        prepare_worker(self.plugins, self.specs)

    def __call__(self, batch: EpisodeBatch, tick: Callable[[int], None] | None) -> BatchDone:
        return run_episode_batch(batch, tick)


def _options_key(e: Episode) -> tuple[tuple[str, str], ...]:
    return () if e.options is None else tuple(sorted((k, repr(v)) for k, v in e.options.items()))


def plan_batches(episodes: Sequence[Episode], workers: int, max_batch: int = MAX_BATCH) -> list[list[Episode]]:
    """Cut one scenario's episodes into lockstep batches of balanced work, at most ``max_batch`` each.

    At least ``workers`` batches (fewer only when there are fewer episodes). Episodes of a
    delay-compensating controller go in pieces of one cell (controller, options, D_hat), up
    to ``LANES`` long, so that a piece fills one vector block of the predictor with a
    single horizon; pieces are dealt longest horizon first to the batch with the least
    horizon work (LPT). The other episodes are then dealt round-robin in order of
    (controller, options, delay), so that similar ones spread evenly, which balances physics
    without a cost model (an episode's length depends on when it diverges, unknown in
    advance). Each batch keeps the episodes' given order.
    """
    position = {id(e): i for i, e in enumerate(episodes)}
    n_batches = min(len(episodes), max(workers, math.ceil(len(episodes) / max_batch)))
    out: list[list[Episode]] = [[] for _ in range(n_batches)]
    horizon_work = [0] * n_batches
    cells: dict[tuple[Any, ...], list[Episode]] = {}
    others = []
    for e in episodes:
        if e.delay_model_s is None:
            others.append(e)
        else:
            cells.setdefault((e.controller, _options_key(e), e.delay_model_s), []).append(e)
    pieces = [eps[i : i + LANES] for eps in cells.values() for i in range(0, len(eps), LANES)]
    for piece in sorted(pieces, key=lambda p: -(p[0].delay_model_s or 0.0)):
        fits = [i for i in range(n_batches) if len(out[i]) + len(piece) <= max_batch] or list(range(n_batches))
        i = min(fits, key=lambda j: (horizon_work[j], len(out[j])))
        out[i].extend(piece)
        horizon_work[i] += round((piece[0].delay_model_s or 0.0) / CONTROL_DT)
    # similar episodes (same controller and delay) alternate between batches; an odd one
    # goes to the batch with less predictor work
    dealt = [0] * n_batches
    for e in sorted(others, key=lambda e: (e.controller, _options_key(e), e.delay_s, position[id(e)])):
        i = min(range(n_batches), key=lambda j: (dealt[j], horizon_work[j], len(out[j])))
        out[i].append(e)
        dealt[i] += 1
    return [sorted(c, key=lambda e: position[id(e)]) for c in out if c]


def run_episodes(
    episodes: Sequence[Episode],
    scenarios: Mapping[str, Scenario] | Scenario,
    horizon_s: float,
    seed: int,
    options: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    control_dt: float = CONTROL_DT,
    executor: Executor | None = None,
    stream: int = 0,
    base_plant: PlantParams | None = None,
    rank: Sequence[str] | None = None,
    done: Callable[[int, int], None] | None = None,
    on_batch: Callable[[BatchDone], None] | None = None,
    tick: Callable[[int], None] | None = None,
    idle: Callable[[], None] | None = None,
    keep: bool = True,
) -> dict[Hashable, EpisodeMetrics]:
    """The metrics of ``episodes`` by key, run in this process or on ``executor`` (started
    with an :class:`EpisodesJob`, see :func:`episode_executor`).

    ``scenarios`` maps each episode's ``scenario`` to its scenario (or is the one
    :class:`~quadattitude.plant.Scenario` they all name). ``options`` are the controllers' options by name, ``stream`` the
    random stream of every episode's noise (:func:`~quadattitude.plant.episode_seed`),
    ``base_plant`` the plant an inertia scale multiplies (default ``PlantParams()``), ``rank``
    the order of the controllers in a batch. ``done(n, total)`` counts episodes finished,
    ``on_batch(BatchDone)`` gets each batch as it finishes, ``tick(steps)`` counts control
    steps as they run, and ``idle()`` runs once in this process while workers compute.
    ``keep=False`` returns nothing and holds no metrics (a sweep streams them to its CSV
    through ``on_batch``, so its memory does not grow with the grid).
    """
    if not episodes:
        return {}
    table = {scenarios.name: scenarios} if isinstance(scenarios, Scenario) else scenarios
    by_scenario: dict[str, list[Episode]] = {}
    for e in episodes:
        by_scenario.setdefault(e.scenario, []).append(e)
    workers = 1 if executor is None else max(1, int(executor.workers))
    opts = {k: dict(v) for k, v in (options or {}).items()}
    batches = [
        EpisodeBatch(tuple(part), table[name], horizon_s, seed, opts, control_dt, stream, base_plant, None if rank is None else tuple(rank))
        for name, eps in by_scenario.items()
        for part in plan_batches(eps, workers)
    ]
    out: dict[Hashable, EpisodeMetrics] = {}
    results: Iterator[BatchDone]
    if executor is None:
        results = (run_episode_batch(b, tick) for b in batches)
    else:
        results = executor.run(batches, progress=tick, idle=idle)
    finished_n = 0
    for finished in results:
        finished_n += len(finished.metrics)
        if keep:
            out.update(finished.metrics)
        if on_batch is not None:
            on_batch(finished)
        if done is not None:
            done(finished_n, len(episodes))
    return out


@contextlib.contextmanager
def episode_executor(
    controllers: Sequence[str],
    plugins: Sequence[str] = (),
    *,
    jobs: int | None = 1,
    kind: str = "local",
    ray_address: str | None = None,
    start_method: str = "fork",
    max_batches: int = 1 << 30,
) -> Iterator[Executor | None]:
    """An executor started with the :class:`EpisodesJob` of ``controllers`` (and the
    ``plugins`` that register them), closed on exit; None (run in this process) for one
    local job. Pass it as ``executor=`` to :func:`run_episodes` and the studies
    (``harness.tune.tune``, :func:`~quadattitude.analysis.monte_carlo`,
    the robustness maps); ``max_batches`` caps the workers (never more than batches)."""
    if kind == "local" and (jobs or 0) == 1:
        yield None
        return
    executor = make_executor(jobs, max_batches, start_method, kind, ray_address)
    if kind == "local" and executor.workers <= 1:
        yield None
        return
    try:
        executor.start(EpisodesJob(tuple(plugins), tuple(controller_spec(n) for n in controllers)))
        yield executor
    finally:
        executor.close()

"""Episodes as picklable batches for any executor: what ``tune`` and ``margin``'s maps run.

A sweep has its own job (:class:`~quadattitude.harness.sweep.SweepJob`, rows into a CSV);
the searches of ``tune`` (CMA-ES generations) and ``margin`` (robustness passes, Monte
Carlo) instead need the metrics of many episodes back, keyed, pass after pass. They describe
each episode as an :class:`EpisodeItem`, and :func:`run_items` splits the items into
lockstep batches (:class:`EpisodeBatch`, one world each) and runs them in this process or
on an executor started with an :class:`EpisodesJob` (:func:`episode_executor`): a process
pool or Ray. An episode's metrics do not depend on where it runs or what shares its batch:
its random streams come from ``episode_seed(seed, seed_id)``.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..analysis._common import MAX_BATCH
from ..controllers import controller_spec
from ..controllers.base import ControllerSpec
from ..metrics import EpisodeMetrics
from ..model import CONTROL_DT
from ..plant import Scenario, episode_seed
from ..plant.limits import ActuatorLimits
from ..simulator import controller_groups, run_batch
from .executors import Executor, make_executor

__all__ = ["EpisodeItem", "EpisodeBatch", "EpisodesJob", "run_items", "episode_executor", "prepare_worker"]

@dataclass(frozen=True)
class EpisodeItem:
    """One episode: controller (with its own options, if any), delays on the control grid,
    the plant's principal moments (kg m^2), the start, and the id of its random streams."""

    key: Hashable
    controller: str
    delay_s: float
    delay_model_s: float | None
    inertia: tuple[float, float, float]
    R0: NDArray[np.float64]
    omega0: NDArray[np.float64]
    seed_id: int
    #: options of this episode's controller over the batch's per-name ones (a tune candidate)
    options: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class EpisodeBatch:
    """Items run in lockstep in one world, with the options of each controller by name."""

    items: tuple[EpisodeItem, ...]
    world: Scenario
    horizon_s: float
    seed: int
    options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    control_dt: float = CONTROL_DT
    #: the random stream (``plant.params.STREAMS``): evaluation, or tuning's disjoint one
    stream: int = 0


def run_batch_items(batch: EpisodeBatch, tick: Callable[[int], None] | None = None) -> list[tuple[Hashable, EpisodeMetrics]]:
    """The metrics of every item of ``batch``, as ``(key, metrics)``."""
    items = batch.items
    names = sorted({it.controller for it in items})
    order, groups = controller_groups(
        [(it.controller, it.delay_s, it.delay_model_s) for it in items], batch.options, control_dt=batch.control_dt, rank=names,
        row_options=[it.options for it in items], actuator_limits=ActuatorLimits.of(batch.world.plant_params()),
    )
    rows = [items[i] for i in order]
    w = batch.world
    res = run_batch(
        groups, np.array([it.delay_s for it in rows]), batch.horizon_s, np.array([it.R0 for it in rows]),
        np.array([it.omega0 for it in rows]), [w.plant_params(inertia=np.asarray(it.inertia, dtype=float)) for it in rows],
        control_dt=batch.control_dt, progress=tick, seeds=[episode_seed(batch.seed, it.seed_id, batch.stream) for it in rows],
        success_band=(w.success_angle_deg, w.success_rate_rad_s), delay_process=w.delay_process,
        success_dwell_s=w.success_dwell_s,
    )
    return [(it.key, res.metrics(b)) for b, it in enumerate(rows)]


def prepare_worker(plugins: Sequence[str], specs: Sequence[ControllerSpec]) -> None:
    """In a worker before its first batch: import the plugins, register the controllers
    registered at run time in the parent, and load the compiled kernels."""
    from .._startup import gc_paused
    from ..controllers import _kernels, _lag_kernels, load_plugin
    from ..controllers.base import _REGISTRY, register_spec
    from ..plant import _kernels as plant_kernels

    for m in plugins:
        load_plugin(m)
    for spec in specs:
        known = _REGISTRY.get(spec.name)
        if known is None or known.factory is not spec.factory:
            register_spec(spec)
    with gc_paused():  # numba's target context: ~1e5 long-lived objects (quadattitude._startup)
        _kernels.warm_up()
        plant_kernels.warm_up()
        if any(s.name == "predictor-lag" for s in specs):
            _lag_kernels.warm_up()
        if any(s.name == "predictor-dob" for s in specs):
            from ..controllers import _dob_kernels

            _dob_kernels.warm_up()


@dataclass(frozen=True)
class EpisodesJob:
    """The :class:`~quadattitude.harness.executors.BatchJob` of :class:`EpisodeBatch` es."""

    plugins: tuple[str, ...] = ()
    specs: tuple[ControllerSpec, ...] = ()

    def prepare(self) -> None:
        prepare_worker(self.plugins, self.specs)

    def __call__(self, batch: EpisodeBatch, tick: Callable[[int], None] | None) -> list[tuple[Hashable, EpisodeMetrics]]:
        return run_batch_items(batch, tick)


def _split(items: Sequence[EpisodeItem], n_batches: int) -> list[list[EpisodeItem]]:
    """``n_batches`` contiguous runs of the items sorted by controller, options and D_hat
    (so a batch holds few controller groups), as equal in size as can be."""

    def options_key(it: EpisodeItem) -> tuple[tuple[str, str], ...]:
        return () if it.options is None else tuple(sorted((k, repr(v)) for k, v in it.options.items()))

    ordered = sorted(items, key=lambda it: (it.controller, options_key(it), it.delay_model_s or 0.0))
    size = math.ceil(len(ordered) / n_batches)
    return [ordered[i : i + size] for i in range(0, len(ordered), size)]


def run_items(
    items: Sequence[EpisodeItem],
    world: Scenario,
    horizon_s: float,
    seed: int,
    options: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    control_dt: float = CONTROL_DT,
    executor: Executor | None = None,
    done: Callable[[int, int], None] | None = None,
    stream: int = 0,
) -> dict[Hashable, EpisodeMetrics]:
    """The metrics of ``items`` by key, run in this process or on ``executor`` (started with
    an :class:`EpisodesJob`, see :func:`episode_executor`) in at least as many batches as it
    has workers, at most ``analysis._common.MAX_BATCH`` (256) episodes each. ``done(n, total)`` counts items
    finished as batches complete; ``stream`` picks the random stream of every item's noise
    (:func:`~quadattitude.plant.params.episode_seed`)."""
    if not items:
        return {}
    workers = 1 if executor is None else max(1, int(executor.workers))
    n_batches = max(workers, math.ceil(len(items) / MAX_BATCH))
    opts = {k: dict(v) for k, v in (options or {}).items()}
    batches = [EpisodeBatch(tuple(part), world, horizon_s, seed, opts, control_dt, stream) for part in _split(items, n_batches)]
    out: dict[Hashable, EpisodeMetrics] = {}
    results: Iterator[Any]
    if executor is None:
        results = (run_batch_items(b) for b in batches)
    else:
        results = executor.run(batches)
    for pairs in results:
        out.update(pairs)
        if done is not None:
            done(len(out), len(items))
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
) -> Iterator[Executor | None]:
    """An executor started with the :class:`EpisodesJob` of ``controllers`` (and the
    ``plugins`` that register them), closed on exit; None (run in this process) for one
    local job. Pass it as ``executor=`` to :func:`~quadattitude.harness.tune.tune`,
    :func:`~quadattitude.analysis.monte_carlo` and the robustness maps."""
    if kind == "local" and (jobs or 0) == 1:
        yield None
        return
    executor = make_executor(jobs, 1 << 30, start_method, kind, ray_address)
    if kind == "local" and executor.workers <= 1:
        yield None
        return
    try:
        executor.start(EpisodesJob(tuple(plugins), tuple(controller_spec(n) for n in controllers)))
        yield executor
    finally:
        executor.close()

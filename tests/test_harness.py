"""The executor seam: any object with start/run/close runs a sweep, with the same rows."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import pytest

import quadattitude as qa
from quadattitude.harness import InProcess, ProcessPool, SweepConfig, make_executor, run_sweep

CONFIG = SweepConfig(controllers=("lee", "predictor"), delays=(0.05, 0.1), inertia_scales=((1.0, 1.0, 1.0), (1.2, 1.2, 1.2)), horizon=1.0)


def _strip(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


class Reversed:
    """A third-party executor: two 'workers', batches run last first, in this process."""

    workers = 2

    def __init__(self) -> None:
        self.calls: list[str] = []

    def start(self, job: Any) -> None:
        self.calls.append("start")
        self.job = job
        job.prepare()

    def run(self, batches: Sequence[Sequence[Any]], *, progress: Callable[[int], None] | None = None,
            idle: Callable[[], None] | None = None) -> Iterator[list[dict[str, str]]]:
        self.calls.append(f"run {len(batches)}")
        for batch in reversed(batches):
            yield self.job(batch, progress)

    def close(self) -> None:
        self.calls.append("close")


@pytest.mark.slow
def test_a_custom_executor_gives_the_rows_of_the_built_in_ones(tmp_path):
    reference = run_sweep(CONFIG, tmp_path / "one", jobs=1)
    custom = Reversed()
    rows = run_sweep(CONFIG, tmp_path / "custom", executor=custom)
    assert custom.calls == ["start", "run 2", "close"]
    assert _strip(rows) == _strip(reference) and len(rows) == 8
    pooled = run_sweep(CONFIG, tmp_path / "pool", executor=ProcessPool(2, "spawn"))
    assert _strip(pooled) == _strip(reference)


def test_never_more_workers_than_episodes():
    assert isinstance(make_executor(1, 100), InProcess)
    assert isinstance(make_executor(64, 1), InProcess)
    from quadattitude.runner import available_cores

    cores = available_cores()
    pool = make_executor(64, 3)
    assert (pool.workers if isinstance(pool, ProcessPool) else 1) == min(3, cores)  # episodes, then cores, bound it
    many = make_executor(64, 100)
    assert (many.workers if isinstance(many, ProcessPool) else 1) == min(64, cores)
    with pytest.raises(ValueError, match="--start-method must be one of fork, spawn, forkserver"):
        ProcessPool(2, "threads")


class Damper:
    """-gain * Omega (registered at run time below)."""

    def __init__(self, *, gain: float = 0.5) -> None:
        self.gain = gain

    def reset(self, torque_history=None) -> None:
        pass

    def __call__(self, R, omega_body):
        return -self.gain * np.asarray(omega_body)


@pytest.mark.slow
def test_runtime_registered_controller_reaches_spawned_workers(tmp_path):
    qa.register("test-harness-damper", Damper, overwrite=True)
    config = SweepConfig(controllers=("test-harness-damper", "lee"), delays=(0.05,), inertia_scales=((1.0, 1.0, 1.0),),
                         horizon=1.0, controller_options={"test-harness-damper": {"gain": 0.8}})
    here = run_sweep(config, tmp_path / "here", jobs=1)
    spawned = run_sweep(config, tmp_path / "spawn", jobs=2, start_method="spawn")
    assert _strip(spawned) == _strip(here)
    damper = next(r for r in here if r["controller"] == "test-harness-damper")
    # torque-free damping about the initial rate: the gain reached the factory
    slower = run_sweep(SweepConfig(**{**config.__dict__, "controller_options": {"test-harness-damper": {"gain": 0.2}}}), tmp_path / "slow", jobs=1)
    assert float(damper["final_rate"]) < float(next(r for r in slower if r["controller"] == "test-harness-damper")["final_rate"])
    assert config.as_dict()["controller_specs"]["test-harness-damper"]["options"] == {"gain": 0.8}


def test_analysis_passes_controller_options_to_the_factory():
    """monte_carlo(controller_options=...) runs what simulate runs with the same options."""
    from quadattitude.analysis import monte_carlo
    from quadattitude.sim.initial import initial_conditions

    mc = monte_carlo(["lee"], [0.05], 2, seed=1, horizon_s=10.0, controller_options={"lee": {"k_R": 1.0}})
    expected = []
    for _, R0, w0 in initial_conditions("random", 2, 1):
        m = qa.simulate("lee", 0.05, 10.0, R0=R0, omega0=w0, k_R=1.0).metrics()
        if m.converged:
            expected.append(m.settling_time)
    assert sorted(mc.cells[0].settling_times_s) == sorted(expected)
    with pytest.raises(ValueError, match="lee has no option|has no option 'gain'"):
        monte_carlo(["lee"], [0.05], 1, controller_options={"lee": {"gain": 1.0}})


def test_tables_from_a_streamed_csv_in_any_order_equal_those_from_sorted_rows(tmp_path):
    import random

    from quadattitude.harness.report import scenario_summary, settling_tables
    from quadattitude.harness.store import iter_results

    config = SweepConfig(controllers=("lee", "predictor"), delays=(0.05, 0.1), inertia_scales=((0.9,) * 3, (1.1,) * 3),
                         delay_mismatch=(0.8, 1.0), scenarios=("paper", "saturated"), horizon=1.0)
    rows = run_sweep(config, tmp_path / "s")
    shuffled = rows[:]
    random.Random(0).shuffle(shuffled)
    a, b = settling_tables(rows, config), settling_tables(shuffled, config)
    assert [t.title for t in a] == [t.title for t in b] == [
        f"{c} in {w}{m}" for w in ("paper", "saturated") for c, ms in (("lee", [""]), ("predictor", [", D_hat/D = 0.8", ", D_hat/D = 1"])) for m in ms
    ]
    for ta, tb in zip(a, b):
        np.testing.assert_array_equal(ta.median, tb.median)
        np.testing.assert_array_equal(ta.total, tb.total)
    streamed = list(iter_results(tmp_path / "s" / "results.csv"))
    assert sorted(streamed, key=lambda r: int(r["episode"])) == rows
    assert scenario_summary(iter(shuffled), config) == scenario_summary(rows, config)


class _MarkPrepared:
    """A BatchJob whose prepare() leaves a file named after its worker's pid."""

    def __init__(self, where: str) -> None:
        self.where = where

    def prepare(self) -> None:
        import os
        from pathlib import Path

        Path(self.where, str(os.getpid())).write_text("")

    def __call__(self, batch: Sequence[Any], tick: Callable[[int], None] | None) -> list[int]:
        return list(batch)


def test_a_process_pool_starts_its_workers_at_start_and_unfreezes_the_parent(tmp_path):
    """start() launches every worker (fork) and runs their prepare() before any batch is
    submitted, so they load their kernels while the harness builds its episodes; the gc
    freeze around the fork is undone in the parent. run() then works as it did."""
    import gc
    import time

    pool = ProcessPool(2)
    pool.start(_MarkPrepared(str(tmp_path)))
    try:
        assert gc.get_freeze_count() == 0
        deadline = time.monotonic() + 60
        while len(list(tmp_path.iterdir())) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(list(tmp_path.iterdir())) == 2  # two workers, each prepared, no batch yet
        assert sorted(x for rows in pool.run([[1, 2], [3]]) for x in rows) == [1, 2, 3]
    finally:
        pool.close()

"""The benchmark harness: grid parsing, the sweep, its store, executors and report tables.

Modules: ``grid`` (axes and ``--set`` parsing), ``sweep`` (configuration, episodes, the
batched run), ``store`` (config.json, the durable CSV, resume), ``executors`` (where batches
run: in process, a process pool, or your own class), ``report`` (summary tables).
"""

from __future__ import annotations

from .executors import BatchJob, Executor, InProcess, ProcessPool, make_executor
from .store import CSV_COLUMNS, SweepRefused, read_results
from .sweep import Episode, SweepConfig, SweepJob, episodes, run_episodes, run_sweep

__all__ = [
    "SweepConfig",
    "Episode",
    "SweepJob",
    "episodes",
    "run_episodes",
    "run_sweep",
    "read_results",
    "CSV_COLUMNS",
    "SweepRefused",
    "BatchJob",
    "Executor",
    "InProcess",
    "ProcessPool",
    "make_executor",
]

"""The benchmark harness: grid parsing, the sweep, its store, report tables, tuning and the score card.

Modules: ``grid`` (axes and ``--set`` parsing), ``sweep`` (configuration and its episodes),
``store`` (config.json, the durable CSV, resume), ``report`` (summary tables), ``tune``,
``tune_suite``, ``suites``, ``bench``, ``scorecard`` and ``ranking``. Every study runs its
episodes through :mod:`quadattitude.runner`, whose executors (in process, a process pool,
Ray, or your own class) this package re-exports.
"""

from __future__ import annotations

from ..runner import BatchJob, Episode, Executor, InProcess, ProcessPool, make_executor
from .store import CSV_COLUMNS, SweepRefused, read_results
from .sweep import SweepConfig, episodes, run_sweep

__all__ = [
    "SweepConfig",
    "Episode",
    "episodes",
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

"""Compatibility: the sweep harness lives in :mod:`quadattitude.harness`."""

from .harness.store import CSV_COLUMNS, SweepRefused, prepare_output, read_results
from .harness.sweep import (
    MAX_BATCH,
    RANDOM_RATE_MAX,
    STANDARD_DELAYS,
    STANDARD_SCALES,
    Episode,
    SweepConfig,
    episodes,
    initial_conditions,
    run_episodes,
    run_sweep,
)

__all__ = [
    "SweepConfig", "Episode", "RANDOM_RATE_MAX", "STANDARD_DELAYS", "STANDARD_SCALES", "CSV_COLUMNS",
    "MAX_BATCH", "initial_conditions", "episodes", "run_episodes", "run_sweep", "read_results",
    "prepare_output", "SweepRefused",
]

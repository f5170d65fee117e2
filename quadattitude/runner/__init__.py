"""The runner: one episode pipeline under every study, and the executors it runs on.

``runner.episodes`` describes an episode (:class:`Episode`), cuts a study's episodes into
lockstep batches with one rule and bound (:func:`plan_batches`, ``MAX_BATCH`` = 64) and runs
them (:func:`run_episodes`) in this process or on an executor (``runner.executors``: a local
process pool; ``runner.ray``: Ray tasks, found by name). The studies (:mod:`quadattitude.harness`,
:mod:`quadattitude.analysis`) sit above it and never import each other.
"""

from __future__ import annotations

from .episodes import (
    MAX_BATCH,
    BatchDone,
    Episode,
    EpisodeBatch,
    EpisodesJob,
    episode_executor,
    plan_batches,
    prepare_worker,
    run_episode_batch,
    run_episodes,
)
from .executors import EXECUTORS, BatchJob, Executor, InProcess, ProcessPool, available_cores, make_executor

__all__ = ["Episode", "EpisodeBatch", "BatchDone", "EpisodesJob", "MAX_BATCH", "plan_batches", "run_episode_batch", "run_episodes",
           "episode_executor", "prepare_worker", "BatchJob", "Executor", "InProcess", "ProcessPool", "make_executor", "available_cores", "EXECUTORS"]

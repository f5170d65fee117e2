"""The delayed closed loop: the delay line, the lockstep loop, one episode, its metrics, the
starts, and the ceiling no causal controller can beat.

* :mod:`~quadattitude.sim.delay`: the FIFO delay line of eq. (1)'s ``U(t - D)``, and the
  varying-delay line of a scenario with jitter;
* :mod:`~quadattitude.sim.loop`: :func:`~quadattitude.run_batch`, many episodes in lockstep on one
  :class:`~quadattitude.plant.BatchPlant`, and :func:`~quadattitude.controller_groups`;
* :mod:`~quadattitude.sim.episode`: :func:`~quadattitude.simulate`, one episode and its :class:`~quadattitude.Trajectory`;
* :mod:`~quadattitude.sim.metrics`: what an episode is judged by (:class:`~quadattitude.EpisodeMetrics`);
* :mod:`~quadattitude.sim.initial`: the paper's start and the random starts;
* ``ceiling``: the perfect-knowledge ceiling of a scenario at a delay (:func:`~quadattitude.analysis.ceiling`).

The studies run episodes through :mod:`quadattitude.runner`, which runs :func:`~quadattitude.run_batch`.
"""

from __future__ import annotations

from .delay import DelayLine, JitterDelayLine
from .episode import Trajectory, simulate
from .loop import BatchResult, controller_groups, horizon_steps, run_batch
from .metrics import EpisodeMetrics

__all__ = ["DelayLine", "JitterDelayLine", "Trajectory", "simulate", "BatchResult", "run_batch", "controller_groups", "horizon_steps",
           "EpisodeMetrics"]

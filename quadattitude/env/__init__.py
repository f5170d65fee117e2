"""The Gymnasium environment of the benchmark: the same plant and delay it scores.

``gymnasium.make("quadattitude/Attitude-v0", delay=0.1)`` builds
:class:`~quadattitude.env.attitude.AttitudeEnv` (the plant of eq. 1, a
:class:`~quadattitude.plant.BatchPlant` of one) behind
:class:`~quadattitude.env.wrappers.InputDelay` (the core's FIFO delay line). Modules:
``attitude`` (the env), ``wrappers`` (the delay), ``policy`` (controllers as policies),
``registration`` (the ids; ``import quadattitude`` registers them), ``vector`` (the native vector env
that ``gymnasium.make_vec`` returns: every sub-env in one MuJoCo batch), ``sb3_vec`` (it as a
Stable-Baselines3 ``VecEnv``). ``quadattitude/AttitudeTrain-v0`` is the same env set up for
learning: 10 ms decisions, 3 s episodes, bounded starts.
"""

from __future__ import annotations

from ..sim.initial import sample_initial_state
from .attitude import (
    DEFAULT_DELAY_S,
    DEFAULT_HORIZON_S,
    DEFAULT_INIT_MAX_RATE,
    DEFAULT_RATE_WEIGHT,
    DEFAULT_TORQUE_SCALE_NM,
    DEFAULT_TORQUE_WEIGHT,
    AttitudeEnv,
)
from .policy import ControllerPolicy, state_from_observation
from .registration import ENV_ID, TRAIN_ENV_ID, TRAIN_KWARGS, make_attitude_env, register_envs
from .vector import AttitudeVectorEnv
from .wrappers import ControlPeriod, InputDelay

__all__ = [
    "ENV_ID",
    "TRAIN_ENV_ID",
    "TRAIN_KWARGS",
    "ControlPeriod",
    "AttitudeEnv",
    "AttitudeVectorEnv",
    "ControllerPolicy",
    "InputDelay",
    "make_attitude_env",
    "register_envs",
    "state_from_observation",
    "sample_initial_state",
    "DEFAULT_DELAY_S",
    "DEFAULT_HORIZON_S",
    "DEFAULT_TORQUE_SCALE_NM",
    "DEFAULT_RATE_WEIGHT",
    "DEFAULT_TORQUE_WEIGHT",
    "DEFAULT_INIT_MAX_RATE",
]

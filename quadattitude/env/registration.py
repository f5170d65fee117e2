"""The registered id: :class:`AttitudeEnv` behind the benchmark's input delay."""

from __future__ import annotations

import math
from typing import Any

import gymnasium

from .. import _validate
from ..model import CONTROL_DT
from .attitude import DEFAULT_DELAY_S, DEFAULT_HORIZON_S, AttitudeEnv
from .wrappers import ControlPeriod, InputDelay

__all__ = ["ENV_ID", "TRAIN_ENV_ID", "TRAIN_KWARGS", "make_attitude_env", "register_envs"]

#: The benchmark's id: 1 ms decisions, 10 s episodes, starts anywhere on SO(3).
ENV_ID: str = "quadattitude/Attitude-v0"
#: The id tuned for training policies (:data:`TRAIN_KWARGS`, 3 s episodes).
TRAIN_ENV_ID: str = "quadattitude/AttitudeTrain-v0"
#: Its settings: decisions every 10 ms (an action repeat of 10 physics steps; the delay
#: stays exact on the 1 ms grid), the 10 decisions in flight observed, float32 spaces,
#: starts within 60 deg of the identity at <= 0.5 rad/s, the reward the mean of the 10
#: physics steps' (O(1) per decision: Psi <= 2). 300 decisions = 3 s per episode.
TRAIN_KWARGS: dict[str, object] = {
    "delay": DEFAULT_DELAY_S,
    "control_period_s": 0.01,
    "observe_in_flight": True,
    "dtype": "float32",
    "init_max_angle_rad": math.pi / 3,
    "init_max_rate_rad_s": 0.5,
    "reward_scale": 0.1,
}
TRAIN_HORIZON_S: float = 3.0


def make_attitude_env(
    *,
    delay: float = DEFAULT_DELAY_S,
    observe_in_flight: bool = False,
    control_period_s: float = CONTROL_DT,
    reward_scale: float = 1.0,
    **env_kwargs: Any,
) -> gymnasium.Wrapper:
    """The registered entry point: :class:`AttitudeEnv` behind an ``InputDelay`` of ``delay`` s.

    ``delay`` is D in s (default 0.1, the paper's): finite, >= 0 and a whole multiple of
    the 1 ms control period. ``observe_in_flight`` appends the commands in flight to the
    observation. ``control_period_s`` (default 1 ms) > 1 ms holds each action that long
    (:class:`~quadattitude.env.wrappers.ControlPeriod` outside the delay, which stays exact
    on the 1 ms grid; ``observe_in_flight`` then observes the decisions in flight, and the
    reward is ``reward_scale`` times the sum over the held steps); pass
    ``max_episode_steps = horizon / control_period_s`` to ``gymnasium.make`` with it.
    ``env_kwargs`` are :class:`AttitudeEnv`'s keywords (``scenario``, ``inertia_scale``,
    ``dtype``, ...), checked by it. Everything is recorded in the env's kwargs, so
    ``gymnasium.make(env.spec)`` rebuilds the same env.
    """
    _validate.delay_steps(delay, CONTROL_DT, "delay")
    env = AttitudeEnv(**env_kwargs)
    period = _validate.hold_period(control_period_s)
    held = abs(period - CONTROL_DT) > 1e-12
    if not held and reward_scale != 1.0:
        raise ValueError(f"reward_scale scales the reward of a held action; it needs control_period_s > {CONTROL_DT:g} s")
    delayed = InputDelay(env, delay_s=delay, control_dt=CONTROL_DT, observe_in_flight=False if held else observe_in_flight,
                         delay_process=env.scenario.delay_process)
    delayed._recorded_in_env_kwargs = True
    if not held:
        return delayed
    repeat = ControlPeriod(delayed, period, reward_scale=reward_scale, observe_in_flight=observe_in_flight)
    repeat._recorded_in_env_kwargs = True
    return repeat


# gymnasium.make reads an entry point's metadata to offer render modes (and "human" via
# its HumanRendering wrapper); the factory has the env's.
make_attitude_env.metadata = AttitudeEnv.metadata  # type: ignore[attr-defined]


def register_envs() -> None:
    """Register ``quadattitude/Attitude-v0`` and ``quadattitude/AttitudeTrain-v0`` with
    Gymnasium; calling it again does nothing."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="quadattitude.env:make_attitude_env",
            vector_entry_point="quadattitude.env.vector:make_attitude_vector_env",
            max_episode_steps=_validate.horizon_steps(DEFAULT_HORIZON_S, CONTROL_DT),
            nondeterministic=False,
        )
    if TRAIN_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=TRAIN_ENV_ID,
            entry_point="quadattitude.env:make_attitude_env",
            vector_entry_point="quadattitude.env.vector:make_attitude_vector_env",
            max_episode_steps=round(TRAIN_HORIZON_S / float(TRAIN_KWARGS["control_period_s"])),  # type: ignore[arg-type]
            nondeterministic=False,
            kwargs=dict(TRAIN_KWARGS),
        )

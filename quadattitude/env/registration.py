"""The registered id: :class:`AttitudeEnv` behind the benchmark's input delay."""

from __future__ import annotations

import math

import gymnasium
from numpy.typing import ArrayLike

from .. import _validate
from ..model import CONTROL_DT
from ..plant import PlantParams, Scenario
from ..plant.scenario import scenario as as_scenario
from .attitude import (
    DEFAULT_DELAY_S,
    DEFAULT_HORIZON_S,
    DEFAULT_INIT_MAX_RATE,
    DEFAULT_RATE_WEIGHT,
    DEFAULT_TORQUE_SCALE_NM,
    DEFAULT_TORQUE_WEIGHT,
    AttitudeEnv,
)
from .wrappers import InputDelay

__all__ = ["ENV_ID", "make_attitude_env", "register_envs"]

#: The registered id.
ENV_ID: str = "quadattitude/Attitude-v0"


def make_attitude_env(
    *,
    delay: float = DEFAULT_DELAY_S,
    observe_in_flight: bool = False,
    inertia: ArrayLike | None = None,
    inertia_scale: float | ArrayLike = 1.0,
    plant: PlantParams | None = None,
    scenario: str | Scenario = "paper",
    torque_scale_Nm: float = DEFAULT_TORQUE_SCALE_NM,
    rate_weight: float = DEFAULT_RATE_WEIGHT,
    torque_weight: float = DEFAULT_TORQUE_WEIGHT,
    init_max_angle_rad: float = math.pi,
    init_max_rate_rad_s: float = DEFAULT_INIT_MAX_RATE,
    render_mode: str | None = None,
    width: int = 640,
    height: int = 480,
    camera: str = "chase",
) -> InputDelay:
    """The registered entry point: :class:`AttitudeEnv` behind an ``InputDelay`` of ``delay`` s.

    ``delay`` is D in s (default 0.1, the paper's): finite, >= 0 and a whole multiple of
    the 1 ms control period. ``observe_in_flight`` appends the commands in flight to the
    observation. The other arguments are :class:`AttitudeEnv`'s. The delay is recorded in
    the env's kwargs, so ``gymnasium.make(env.spec)`` rebuilds the same env.
    """
    _validate.delay_steps(delay, CONTROL_DT, "delay")
    env = AttitudeEnv(
        inertia=inertia,
        inertia_scale=inertia_scale,
        plant=plant,
        scenario=scenario,
        torque_scale_Nm=torque_scale_Nm,
        rate_weight=rate_weight,
        torque_weight=torque_weight,
        init_max_angle_rad=init_max_angle_rad,
        init_max_rate_rad_s=init_max_rate_rad_s,
        render_mode=render_mode,
        width=width,
        height=height,
        camera=camera,
    )
    world = as_scenario(scenario)
    delayed = InputDelay(env, delay_s=delay, control_dt=CONTROL_DT, observe_in_flight=observe_in_flight, delay_process=world.delay_process)
    delayed._recorded_in_env_kwargs = True
    return delayed


# gymnasium.make reads an entry point's metadata to offer render modes (and "human" via
# its HumanRendering wrapper); the factory has the env's.
make_attitude_env.metadata = AttitudeEnv.metadata  # type: ignore[attr-defined]


def register_envs() -> None:
    """Register ``quadattitude/Attitude-v0`` with Gymnasium; calling it again does nothing."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="quadattitude.env:make_attitude_env",
        max_episode_steps=_validate.horizon_steps(DEFAULT_HORIZON_S, CONTROL_DT),
        nondeterministic=False,
    )

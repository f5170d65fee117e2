"""The plant layer: parameters, the MuJoCo batch that simulates them, its compiled helpers.

:class:`BatchPlant` is the only code that touches MuJoCo state during an episode; the
batched simulator (:func:`quadattitude.run_batch`), the sweep harness and the Gymnasium env
all drive it. :class:`PlantParams` is its validated, frozen per-vehicle record;
:class:`ActuatorLimits` what a controller is told of the vehicle's actuators.
"""

from __future__ import annotations

from .limits import ActuatorLimits
from .mujoco_plant import NOT_ENDED, BatchPlant, EndKind
from .params import DIVERGED_RATE, EFFECT_FIELDS, PlantEffects, PlantParams, episode_seed
from .scenario import SCENARIOS, Scenario, scenario, scenario_names
from ._kernels import env_readout, record as record_sample


def warm_up_kernels() -> None:
    """Compile (or load from cache) every plant kernel once (before a worker's first batch)."""
    from . import _kernels

    _kernels.warm_up()


__all__ = ["BatchPlant", "PlantParams", "PlantEffects", "EFFECT_FIELDS", "Scenario", "SCENARIOS", "scenario", "scenario_names", "episode_seed", "DIVERGED_RATE", "NOT_ENDED", "EndKind",
           "ActuatorLimits", "warm_up_kernels"]

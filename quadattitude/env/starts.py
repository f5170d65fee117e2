"""What an env episode is built from and starts from: the vehicle (:func:`env_plant`), the reset
options (:class:`~quadattitude.env.AttitudeEnv`'s doc), their checks, and the draw of a random
start; the single env's and each sub-env's of the vector env."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import PAPER_INERTIA, PAPER_OMEGA0, PAPER_R0
from ..plant import PlantParams, Scenario
from ..plant.scenario import scenario as as_scenario
from ..sim.initial import sample_initial_state
from ..sim.metrics import DIVERGED_RATE
from ..so3 import matrix_to_quat_wxyz

__all__ = ["env_plant", "RESET_OPTIONS", "initial_state", "inertia_scale_factor", "angle_bound", "rate_bound", "sub_env_seeds", "sub_env_options"]

RESET_OPTIONS = ("initial", "max_angle_rad", "max_rate_rad_s", "R0", "omega0")


def inertia_scale_factor(value: ArrayLike) -> NDArray[np.float64]:
    try:
        s = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"inertia_scale must be a positive number or three positive numbers, got {value!r}") from None
    if s.shape not in ((), (3,)) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ValueError(f"inertia_scale must be a positive number or three positive numbers, got {value!r}")
    return np.broadcast_to(s, (3,)).copy()


def angle_bound(value: object, name: str) -> float:
    return _validate.nonnegative(value, name, high=math.pi, unit="rad", why="a rotation angle")


def rate_bound(value: object, name: str) -> float:
    return _validate.nonnegative(value, name, high=DIVERGED_RATE, unit="rad/s", why="faster starts count as diverged")


def initial_state(rng: np.random.Generator, options: dict[str, Any], init_max_angle_rad: float, init_max_rate_rad_s: float
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """An episode's start (quat_wxyz, omega_body) from the reset ``options`` (the class doc),
    drawn from ``rng`` when random: the single env's and each sub-env's of the vector env."""
    if not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict, got {options!r}")
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; valid options: {', '.join(RESET_OPTIONS)}")
    initial = options.get("initial", "random")
    if initial not in ("random", "paper"):
        raise ValueError(f"options['initial'] must be 'random' or 'paper', got {initial!r}")
    if initial == "paper" and ("max_angle_rad" in options or "max_rate_rad_s" in options):
        raise ValueError("max_angle_rad and max_rate_rad_s bound the random start; they do not apply to initial='paper'")
    max_angle = angle_bound(options.get("max_angle_rad", init_max_angle_rad), "max_angle_rad")
    max_rate = rate_bound(options.get("max_rate_rad_s", init_max_rate_rad_s), "max_rate_rad_s")
    if initial == "random":
        quat_wxyz, omega_body = sample_initial_state(rng, max_angle, max_rate)
    else:
        quat_wxyz, omega_body = matrix_to_quat_wxyz(PAPER_R0), PAPER_OMEGA0.copy()
    if "R0" in options:
        quat_wxyz = matrix_to_quat_wxyz(_validate.rotation(options["R0"], "R0"))
    if "omega0" in options:
        omega_body = _validate.finite_vector(options["omega0"], (3,), "omega0").copy()
        rate = float(np.linalg.norm(omega_body))
        if rate > DIVERGED_RATE:
            raise ValueError(
                f"omega0 = {omega_body.tolist()} has |omega0| = {rate:g} rad/s > {DIVERGED_RATE:g} rad/s: "
                "the episode would start diverged"
            )
    return quat_wxyz, omega_body


#: Reset options the vector env also takes per sub-env, with their shape for one sub-env.
BATCHED_RESET_OPTIONS = {"R0": (3, 3), "omega0": (3,)}


def sub_env_seeds(seed: Any, num_envs: int) -> list[int | None]:
    """The vector env's seed per sub-env: None, ``s + i`` for an int ``s``, or one each."""
    N = num_envs
    if seed is None:
        return [None] * N
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [_validate.integer(seed, "seed", low=0) + i for i in range(N)]
    if isinstance(seed, (list, tuple, np.ndarray)) and len(seed) == N:
        return [None if s is None else _validate.integer(s, "seed", low=0) for s in seed]
    raise ValueError(f"seed must be None, an int or a list of {N} ints (one per sub-env), got {seed!r}")


def sub_env_options(options: dict[str, Any], mask: NDArray[np.bool_], num_envs: int, init_max_angle_rad: float,
                    init_max_rate_rad_s: float) -> list[dict[str, Any]]:
    """One single-env options dict per sub-env to reset (``mask``), each checked as the single
    env checks it (before any state changes); ``R0`` and ``omega0`` may be given per sub-env."""
    N = num_envs
    batched = {}
    for key, shape in BATCHED_RESET_OPTIONS.items():
        if key in options:
            value = np.asarray(options[key], dtype=object if np.ndim(options[key]) == 0 else None)
            if value.shape == (N,) + shape:
                batched[key] = value
            elif value.shape != shape:
                raise ValueError(f"options[{key!r}] must have shape {shape} (every sub-env) or {(N,) + shape} (one per sub-env), "
                                 f"got {value.shape}")
    rows = []
    probe = np.random.default_rng(0)
    for i in np.flatnonzero(mask).tolist():
        opts = {**options, **{k: v[i] for k, v in batched.items()}}
        initial_state(probe, opts, init_max_angle_rad, init_max_rate_rad_s)  # raises on a bad option
        rows.append(opts)
    return rows


def env_plant(inertia: ArrayLike | None, inertia_scale: float | ArrayLike, plant: PlantParams | None, scenario: str | Scenario
              ) -> tuple[Scenario, PlantParams]:
    """The env's scenario and vehicle: ``plant`` as given, else the scenario's effects, with the
    principal moments ``inertia`` (default the paper's) times ``inertia_scale``."""
    if plant is not None:
        if not isinstance(plant, PlantParams):
            raise ValueError(f"plant must be a quadattitude.plant.PlantParams, got {plant!r}")
        if inertia is not None:
            raise ValueError("pass either inertia or plant, not both")
        inertia = plant.inertia
    scenario = as_scenario(scenario)
    base = scenario.plant_params() if plant is None else plant
    nominal = _validate.inertia(PAPER_INERTIA if inertia is None else inertia, "inertia")
    moments = _validate.inertia(nominal * inertia_scale_factor(inertia_scale), "inertia * inertia_scale")
    return scenario, dataclasses.replace(base, inertia=moments)

"""The start of an env episode: the reset options (:class:`~quadattitude.env.AttitudeEnv`'s
doc), their checks, and the draw of a random start; the single env's and each sub-env's of
the vector env."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import PAPER_OMEGA0, PAPER_R0
from ..sim.initial import sample_initial_state
from ..sim.metrics import DIVERGED_RATE
from ..so3 import matrix_to_quat_wxyz

__all__ = ["RESET_OPTIONS", "initial_state", "inertia_scale_factor", "angle_bound", "rate_bound"]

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

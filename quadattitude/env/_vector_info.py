"""Gymnasium's vector info layout for :class:`~quadattitude.env.vector.AttitudeVectorEnv`.

Each key an array over the sub-envs with a boolean mask ``info["_key"]`` of the sub-envs that
have it, as ``gymnasium.vector.VectorEnv._add_info`` builds it one sub-env at a time; these
build it for a batch of sub-envs at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model import CONTROL_DT
from ..plant import BatchPlant, EndKind

__all__ = ["clean", "masked", "merge", "state_info", "step_info"]


def state_info(t_s: NDArray[np.float64], plant: BatchPlant, tr: NDArray[np.float64], rate_norm: NDArray[np.float64]) -> dict[str, Any]:
    """The keys of the single env's info that describe the state (its ``_readout``)."""
    c = np.minimum(np.maximum(0.5 * (tr - 1.0), -1.0), 1.0)  # the single env's clip: a NaN stays NaN
    return {
        "t_s": t_s.astype(np.float64),
        "R_true": plant.R.copy(),
        "omega_body_true": plant.omega_body.copy(),
        "psi": 0.5 * (3.0 - tr),
        "attitude_error_rad": np.arccos(c),
        "rate_norm_rad_s": rate_norm.copy(),
    }


def masked(info: dict[str, Any], rows: NDArray[np.bool_]) -> dict[str, Any]:
    """The part of a vector info that belongs to ``rows``: its arrays, masks and-ed with them."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if not key.startswith("_"):
            out[key], out["_" + key] = np.array(value, copy=True), info["_" + key] & rows
    return out


def merge(info: dict[str, Any], other: dict[str, Any]) -> None:
    """Write ``other``'s entries (those its masks mark) into ``info``: Gymnasium's
    ``_add_info`` for a batch of sub-envs."""
    for key, value in other.items():
        if key.startswith("_"):
            continue
        mask = other["_" + key]
        if key in info:
            arr = np.array(info[key], copy=True)
            arr[mask] = value[mask]
            info[key], info["_" + key] = arr, info["_" + key] | mask
        else:
            info[key], info["_" + key] = value, mask.copy()


def clean(info: dict[str, Any]) -> dict[str, Any]:
    """Gymnasium's layout of a vector info: a key only where some sub-env has it, and the
    entries its mask leaves out zero (None in an object array), as ``_add_info`` leaves them."""
    for key in [k for k in info if not k.startswith("_")]:
        value, mask = info[key], info["_" + key]
        if not mask.any():
            del info[key], info["_" + key]
        elif isinstance(value, dict):
            info[key] = clean(value)
        elif key != "final_obs" and not mask.all():
            value = np.array(value, copy=True)
            value[~mask] = None if value.dtype == object else 0
            info[key] = value
    return info


def step_info(plant: BatchPlant, substepped: bool, moving: NDArray[np.bool_], bad: NDArray[np.bool_], scal: NDArray[np.float64], cost_rate: Any,
               cost_torque: Any, torque_applied: Any, terminated: NDArray[np.bool_], issued: NDArray[np.float64],
               applied: NDArray[Any], substeps: NDArray[np.int64]) -> dict[str, Any]:
    """The step's info in the vector convention: the single env's keys for the sub-envs
    that moved (``substeps`` with a decision period); ``diverged`` and ``diverged_reason``
    for those that ended."""
    t = (np.minimum(plant.k, plant.end) - plant.start) * CONTROL_DT
    info = state_info(t, plant, scal[:, 0], scal[:, 1])
    info.update(cost_rate=cost_rate, cost_torque=cost_torque, torque_applied_Nm=torque_applied, diverged=terminated.copy(),
                action_issued=issued, action_applied=applied)
    if substepped:
        info["substeps"] = substeps
    out: dict[str, Any] = {}
    for key, value in info.items():
        out[key], out["_" + key] = value, moving.copy()
    if bad.any():
        out["_diverged"] = moving | bad
    if terminated.any():
        reasons = np.full(plant.batch_size, None, dtype=object)
        warnings = np.full(plant.batch_size, None, dtype=object)
        for i in np.flatnonzero(terminated).tolist():
            reasons[i] = plant.reason(i)
            if plant.end_kind(i) is EndKind.MUJOCO_WARNING:
                warnings[i] = plant.end_detail(i)
        out["diverged_reason"], out["_diverged_reason"] = reasons, terminated.copy()
        out["mujoco_warning"], out["_mujoco_warning"] = warnings, np.array([w is not None for w in warnings])
    return out

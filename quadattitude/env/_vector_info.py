"""Gymnasium's vector info layout for :class:`~quadattitude.env.vector.AttitudeVectorEnv`.

Each key an array over the sub-envs with a boolean mask ``info["_key"]`` of the sub-envs that
have it, as ``gymnasium.vector.VectorEnv._add_info`` builds it one sub-env at a time; these
build it for a batch of sub-envs at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..plant import BatchPlant

__all__ = ["clean", "masked", "merge", "state_info"]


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

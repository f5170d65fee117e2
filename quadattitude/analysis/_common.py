"""Shared pieces of the analysis: constants, argument checks, JSON conversion."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import _validate

#: Names of the body axes 0, 1, 2; an ``axis`` argument is one of them (any case) or the index.
AXIS_NAMES: tuple[str, str, str] = ("x", "y", "z")


ProgressCallback = Callable[[float], None]
"""Called with the estimated fraction of the work done, in [0, 1]."""


# --------------------------------------------------------------------------- validation


def _gain_pair(pair: Sequence[float], where: str = "gain pair") -> tuple[float, float]:
    try:
        k_R, k_O = pair
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be (k_R, k_Omega), got {pair!r}") from None
    return _validate.gain(k_R, f"k_R of {where}"), _validate.gain(k_O, f"k_Omega of {where}")


def _axis(axis: object) -> int:
    if isinstance(axis, str) and axis.lower() in AXIS_NAMES:
        return AXIS_NAMES.index(axis.lower())
    try:
        return _validate.integer(axis, "axis", low=0, high=2)
    except ValueError:
        raise ValueError(f"axis must be 0, 1, 2 or 'x', 'y', 'z', got {axis!r}") from None


def _check_points(points_per_pass: object) -> None:
    _validate.positive_int(points_per_pass, "points_per_pass")


# ------------------------------------------------------------------------- JSON output


def _plain(obj: Any) -> Any:
    """JSON-ready copy: tuples to lists, numpy scalars to floats, non-finite floats to None."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj

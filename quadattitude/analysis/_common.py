"""Shared pieces of the analysis: constants, argument checks, JSON conversion."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from .. import _validate
from ..controllers import available_controllers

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


def _delays(delays_s: Iterable[float], control_dt: float, name: str = "delays_s", positive: bool = False) -> tuple[float, ...]:
    values = list(delays_s)
    if not values:
        raise ValueError(f"{name} is empty")
    steps = [_validate.delay_steps(d, control_dt, f"{name} value") for d in values]
    if positive and min(steps) == 0:
        raise ValueError(f"{name} must be > 0 s for a delay mismatch D_hat / D, got 0")
    if len(set(steps)) != len(steps):
        raise ValueError(f"{name} has repeated values: {values}")
    return tuple(round(n * control_dt, 12) for n in sorted(steps))


def _controllers(names: Iterable[str]) -> tuple[str, ...]:
    out = tuple(str(n).strip() for n in names)
    if not out or not all(out):
        raise ValueError("controllers must be a non-empty list of registered names")
    if len(set(out)) != len(out):
        raise ValueError(f"controllers has repeated names: {', '.join(out)}")
    for n in out:
        if n not in available_controllers():
            raise ValueError(f"unknown controller {n!r}; registered: {', '.join(available_controllers())}")
    return out


def _horizon(horizon_s: object, control_dt: float, name: str = "horizon_s") -> float:
    """A positive, finite episode length in s (at least one control step)."""
    _validate.horizon_steps(horizon_s, control_dt, name)
    return float(horizon_s)  # type: ignore[arg-type]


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

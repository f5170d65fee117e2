"""The checks of the analysis' arguments, one function per kind of value, with the messages the
analysis functions and the ``margin`` command give (that command checks every value with them
before it computes or writes anything)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from .. import _validate
from ..controllers import available_controllers
from ..model import PAPER_INERTIA

__all__ = ["delay_grid", "controller_names", "horizon", "scale_range", "mismatch_range", "small_angle_deg"]


def delay_grid(delays_s: Iterable[float], control_dt: float, name: str = "delays_s", positive: bool = False) -> tuple[float, ...]:
    """The delays, in s, on the control grid, sorted, none repeated (``positive``: none 0)."""
    values = list(delays_s)
    if not values:
        raise ValueError(f"{name} is empty")
    steps = [_validate.delay_steps(d, control_dt, f"{name} value") for d in values]
    if positive and min(steps) == 0:
        raise ValueError(f"{name} must be > 0 s for a delay mismatch D_hat / D, got 0")
    if len(set(steps)) != len(steps):
        raise ValueError(f"{name} has repeated values: {values}")
    return tuple(round(n * control_dt, 12) for n in sorted(steps))


def controller_names(names: Iterable[str]) -> tuple[str, ...]:
    """Registered controller names, none repeated."""
    out = tuple(str(n).strip() for n in names)
    if not out or not all(out):
        raise ValueError("controllers must be a non-empty list of registered names")
    if len(set(out)) != len(out):
        raise ValueError(f"controllers has repeated names: {', '.join(out)}")
    for n in out:
        if n not in available_controllers():
            raise ValueError(f"unknown controller {n!r}; registered: {', '.join(available_controllers())}")
    return out


def horizon(horizon_s: object, control_dt: float, name: str = "horizon_s") -> float:
    """A positive, finite episode length in s (at least one control step)."""
    _validate.horizon_steps(horizon_s, control_dt, name)
    return float(horizon_s)  # type: ignore[arg-type]


def scale_range(pair: Any, name: str = "scale_range") -> tuple[float, float]:
    """``(low, high)`` of an inertia-scale search: ``0 < low < 1 < high``, both giving a valid plant inertia."""
    lo, hi = _range_pair(pair, name)
    if not (0 < lo < 1 < hi) or not math.isfinite(hi):
        raise ValueError(f"{name} must satisfy 0 < low < 1 < high < inf, got {pair!r}")
    for s in (lo, hi):
        _validate.inertia(s * PAPER_INERTIA, f"{name} {s:g} gives plant inertia")
    return lo, hi


def mismatch_range(pair: Any, name: str = "mismatch_range") -> tuple[float, float]:
    """``(low, high)`` of a delay-mismatch search: ``0 <= low < 1 < high``."""
    lo, hi = _range_pair(pair, name)
    if not (0 <= lo < 1 < hi) or not math.isfinite(hi):
        raise ValueError(f"{name} must satisfy 0 <= low < 1 < high < inf, got {pair!r}")
    return lo, hi


def _range_pair(pair: Any, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in pair)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (low, high), got {pair!r}") from None
    return lo, hi


def small_angle_deg(amplitude_deg: object) -> float:
    """The small initial angle of the critical-delay response, in (0, 10] deg."""
    a = _validate.gain(amplitude_deg, "amplitude_deg")
    if a > 10.0:
        raise ValueError(f"amplitude_deg must be a small angle in (0, 10] deg for the linearised margin, got {a:g}")
    return a

"""Episode metrics, defined once for the simulator, the sweep harness and the env.

Convergence to (R, Omega) = (I, 0) is judged on the attitude error angle
``theta = arccos((tr R - 1) / 2)`` and the rate norm ``|Omega|``: an episode has converged
at ``t_s`` when ``theta < 1 deg`` and ``|Omega| < 0.01 rad/s`` for every sample from
``t_s`` to the end of the episode. ``settling_time`` is the least such ``t_s``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .plant.params import DIVERGED_RATE as _DIVERGED_RATE
from .so3 import attitude_error_angle

__all__ = [
    "CONVERGED_ANGLE_DEG",
    "CONVERGED_RATE",
    "DIVERGED_RATE",
    "EpisodeMetrics",
    "metrics_from_series",
    "episode_metrics",
]

#: Attitude error below which the attitude counts as converged, in degrees.
CONVERGED_ANGLE_DEG: float = 1.0
#: Rate norm below which the rate counts as converged, in rad/s.
CONVERGED_RATE: float = 0.01
#: Rate norm above which an episode has diverged (rad/s): :data:`quadattitude.plant.DIVERGED_RATE`.
DIVERGED_RATE: float = _DIVERGED_RATE


@dataclass(frozen=True)
class EpisodeMetrics:
    """Scalar outcome of one episode; also readable as ``metrics["converged"]``."""

    converged: bool
    #: First time (s) from which the state stays converged; None when not converged.
    settling_time: float | None
    final_angle_deg: float
    #: |Omega| at the last sample, rad/s.
    final_rate: float
    max_angle_deg: float
    #: max over the episode of |U_applied|, N m.
    peak_torque: float
    #: integral of |U_applied|^2 dt over the episode, N^2 m^2 s.
    effort: float
    #: the state became non-finite or |Omega| exceeded DIVERGED_RATE; the episode stopped.
    diverged: bool
    #: time (s) of the last sample: the horizon, or the time of divergence.
    end_time: float
    #: why a diverged episode stopped (the plant's reason: |Omega| bound, non-finite state or
    #: torque, a MuJoCo warning or error); '' otherwise.
    reason: str = ""
    #: root mean square of the true attitude error angle over the episode's samples, deg.
    rms_angle_deg: float = float("nan")
    #: fraction of the control periods in which any actuator was at its torque limit.
    saturation_fraction: float = 0.0

    def __getitem__(self, key: str) -> Any:
        if key not in self.__dataclass_fields__:
            raise KeyError(f"{key!r} is not a metric; metrics are {', '.join(self.__dataclass_fields__)}")
        return getattr(self, key)

    def keys(self) -> list[str]:
        return list(self.__dataclass_fields__)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def metrics_from_series(
    t: ArrayLike,
    angle_rad: ArrayLike,
    rate: ArrayLike,
    torque_norm: ArrayLike,
    control_dt: float,
    diverged: bool,
    reason: str = "",
    *,
    success_angle_deg: float = CONVERGED_ANGLE_DEG,
    success_rate: float = CONVERGED_RATE,
    saturated_steps: int = 0,
) -> EpisodeMetrics:
    """Metrics from sampled series: error angle (rad), |Omega| (rad/s), |U_applied| (N m).

    ``converged`` / ``settling_time`` are judged against the success band
    (``success_angle_deg``, ``success_rate``; default the paper's 1 deg and 0.01 rad/s);
    ``saturated_steps`` is the plant's count of control periods at a torque limit.

    Sample k holds the state at ``t[k]`` and the torque held over ``[t[k], t[k] + dt)``;
    the effort sums the torques of the intervals that were simulated (all but the last
    sample's).
    """
    t = np.asarray(t, dtype=float)
    angle = np.asarray(angle_rad, dtype=float)
    rate = np.asarray(rate, dtype=float)
    tn = np.asarray(torque_norm, dtype=float)
    ok = (np.degrees(angle) < success_angle_deg) & (rate < success_rate)
    converged = bool(ok[-1]) and not diverged
    settling: float | None = None
    if converged:
        bad = np.flatnonzero(~ok)
        settling = float(t[bad[-1] + 1]) if bad.size else float(t[0])
    finite_angle = angle[np.isfinite(angle)]
    return EpisodeMetrics(
        converged=converged,
        settling_time=settling,
        final_angle_deg=float(np.degrees(angle[-1])),
        final_rate=float(rate[-1]),
        max_angle_deg=float(np.degrees(finite_angle.max())) if finite_angle.size else float("nan"),
        peak_torque=float(np.nanmax(tn)) if np.any(np.isfinite(tn)) else float("nan"),
        effort=float(np.sum(tn[:-1] ** 2) * control_dt),
        diverged=bool(diverged),
        end_time=float(t[-1]),
        reason=reason if diverged else "",
        rms_angle_deg=float(np.degrees(np.sqrt(np.mean(finite_angle**2)))) if finite_angle.size else float("nan"),
        saturation_fraction=float(saturated_steps) / len(t),
    )


def episode_metrics(
    t: ArrayLike,
    R: ArrayLike,
    omega_body: ArrayLike,
    torque_applied: ArrayLike,
    control_dt: float,
    diverged: bool,
    reason: str = "",
    **band: Any,
) -> EpisodeMetrics:
    """Metrics of a trajectory: t (n,), R (n,3,3), omega_body (n,3), torque_applied (n,3)."""
    with np.errstate(over="ignore"):  # a torque near the float limit (a diverged episode) has norm inf
        rate = np.linalg.norm(np.asarray(omega_body, dtype=float), axis=-1)
        torque = np.linalg.norm(np.asarray(torque_applied, dtype=float), axis=-1)
    return metrics_from_series(
        t,
        attitude_error_angle(R),
        rate,
        torque,
        control_dt,
        diverged,
        reason,
        **band,
    )

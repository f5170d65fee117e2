"""Episode metrics, defined once for the simulator, the sweep harness and the env.

Convergence to (R, Omega) = (I, 0) is judged on the attitude error angle
``theta = arccos((tr R - 1) / 2)`` and the rate norm ``|Omega|`` against a success band
(the paper's: ``theta < 1 deg``, ``|Omega| < 0.01 rad/s``), by one of two rules:

* **to the end** (``success_dwell_s=None``, the paper's rule and every noise-free scenario's):
  settled at ``t_s`` when every sample from ``t_s`` to the end of the episode is in the band;
* **dwell** (``success_dwell_s=W``, the noisy scenarios'): settled at the first ``t_s`` from
  which every sample of ``[t_s, t_s + W]`` is in the band, ``t_s + W`` inside the episode.
  A noisy state leaves a band now and then, so "to the end" would make the settling time
  track the horizon; the first dwell does not move once the episode holds it.

``settling_time`` is that ``t_s``. Beside the transient RMS error over the whole episode,
the **steady accuracy** is judged over the final window (the last :data:`STEADY_WINDOW_S`):
the fraction of its samples in the band (``time_in_band``) and its RMS attitude and rate
errors.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..plant.params import DIVERGED_RATE as _DIVERGED_RATE
from ..so3 import attitude_error_angle

__all__ = [
    "CONVERGED_ANGLE_DEG",
    "CONVERGED_RATE",
    "DIVERGED_RATE",
    "DIVERGED_ANGLE_DEG",
    "STEADY_WINDOW_S",
    "EpisodeMetrics",
    "metrics_from_series",
    "episode_metrics",
]

#: Attitude error below which the attitude counts as converged, in degrees.
CONVERGED_ANGLE_DEG: float = 1.0
#: Rate norm below which the rate counts as converged, in rad/s.
CONVERGED_RATE: float = 0.01
#: Rate norm above which an episode has diverged (rad/s): the plant's ``quadattitude.plant.DIVERGED_RATE``.
DIVERGED_RATE: float = _DIVERGED_RATE
#: Length (s) of the final window over which the steady accuracy is judged: two dwell
#: windows of the noisy scenarios (1 s each), and a fifth of the standard 10 s horizon.
STEADY_WINDOW_S: float = 2.0
#: The attitude error charged to a diverged episode after it stopped, deg (the largest): its
#: final window here, the rest of its horizon in the score card's RMS error.
DIVERGED_ANGLE_DEG: float = 180.0


@dataclass(frozen=True)
class EpisodeMetrics:
    """Scalar outcome of one episode; also readable as ``metrics["converged"]``."""

    converged: bool
    #: First time (s) from which the state stays converged; None when not converged.
    settling_time: float | None
    final_angle_deg: float
    #: ``|Omega|`` at the last sample, rad/s.
    final_rate: float
    max_angle_deg: float
    #: max over the episode of ``|U_applied|``, N m.
    peak_torque: float
    #: integral of ``|U_applied|^2 dt`` over the episode, N^2 m^2 s.
    effort: float
    #: the state became non-finite or ``|Omega|`` exceeded :data:`~quadattitude.sim.metrics.DIVERGED_RATE`; the episode stopped.
    diverged: bool
    #: time (s) of the last sample: the horizon, or the time of divergence.
    end_time: float
    #: why a diverged episode stopped (the plant's reason: ``|Omega|`` bound, non-finite state or
    #: torque, a MuJoCo warning or error); '' otherwise.
    reason: str = ""
    #: root mean square of the true attitude error angle over the episode's samples, deg.
    rms_angle_deg: float = float("nan")
    #: fraction of the control periods in which the actuators could not give the commanded
    #: torque (a motor at its ctrlrange, or the rotor allocator reducing an axis).
    saturation_fraction: float = 0.0
    #: fraction of the final window's samples inside the success band (0 when diverged).
    time_in_band: float = float("nan")
    #: RMS of the true attitude error over the final window, deg (180 when diverged).
    rms_final_angle_deg: float = float("nan")
    #: RMS of the true ``|Omega|`` over the final window, rad/s (nan when diverged).
    rms_final_rate: float = float("nan")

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
    success_dwell_s: float | None = None,
    saturated_steps: int = 0,
    steady_window_s: float = STEADY_WINDOW_S,
) -> EpisodeMetrics:
    """Metrics from sampled series: error angle (rad), ``|Omega|`` (rad/s), ``|U_applied|`` (N m).

    ``converged`` / ``settling_time`` are judged against the success band
    (``success_angle_deg``, ``success_rate``; default the paper's 1 deg and 0.01 rad/s) by
    the rule of ``success_dwell_s`` (None: in the band to the end; W s: the first dwell of W s
    in the band); ``saturated_steps`` is the plant's count of control periods at a limit.

    Sample k holds the state at ``t[k]`` and the torque held over ``[t[k], t[k] + dt)``;
    the effort sums the torques of the intervals that were simulated (all but the last
    sample's).
    """
    t = np.asarray(t, dtype=float)
    angle = np.asarray(angle_rad, dtype=float)
    rate = np.asarray(rate, dtype=float)
    tn = np.asarray(torque_norm, dtype=float)
    ok = (np.degrees(angle) < success_angle_deg) & (rate < success_rate)
    settling: float | None = None
    if success_dwell_s is None:
        converged = bool(ok[-1]) and not diverged
        if converged:
            bad = np.flatnonzero(~ok)
            settling = float(t[bad[-1] + 1]) if bad.size else float(t[0])
    else:
        w = int(round(success_dwell_s / control_dt)) + 1  # samples of [t_s, t_s + W]
        converged = False
        if not diverged and len(ok) >= w:
            bad = np.concatenate(([0], np.cumsum(~ok)))
            runs = np.flatnonzero(bad[w:] == bad[:-w])  # windows [i, i + w) all in the band
            if runs.size:
                converged, settling = True, float(t[runs[0]])
    if diverged:
        in_band, final_angle, final_rate = 0.0, DIVERGED_ANGLE_DEG, float("nan")
    else:
        tail = t >= t[-1] - steady_window_s - 1e-9
        in_band = float(np.mean(ok[tail]))
        final_angle = float(np.degrees(np.sqrt(np.mean(angle[tail] ** 2))))
        final_rate = float(np.sqrt(np.mean(rate[tail] ** 2)))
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
        time_in_band=in_band,
        rms_final_angle_deg=final_angle,
        rms_final_rate=final_rate,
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

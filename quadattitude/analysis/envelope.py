"""Envelope growth rate of an oscillating response: the stability judge of the searches."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["envelope_growth_rate"]

#: Envelope windows (periods) skipped at the start: the fast modes' transient.
SKIP_PERIODS: int = 2
#: Peaks of |e_R| above this (rad, about 14 deg) are no longer small-angle: the envelope
#: fit stops at the first sample beyond it.
PEAK_CAP: float = 0.25
#: Peaks below this (rad) are numerical noise, not response: left out of the fit.
PEAK_FLOOR: float = 1e-12


def _moving_average(x: NDArray[np.float64], w: int) -> NDArray[np.float64]:
    """Centred mean over w samples; sample i of the output is centred on x[i + w // 2]."""
    c = np.concatenate(([0.0], np.cumsum(x)))
    return (c[w:] - c[:-w]) / w


def _envelope(
    signal: ArrayLike, control_dt: float, period_s: float, skip_periods: int = SKIP_PERIODS
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """(window centre times s, peak |oscillation| per window, reached the cap)."""
    x = np.asarray(signal, dtype=float)
    over = np.flatnonzero(~np.isfinite(x) | (np.abs(x) > PEAK_CAP))
    capped = bool(over.size)
    if capped:
        x = x[: over[0]]
    w = max(2, round(period_s / control_dt))
    t0 = 0.0
    # Two centred moving averages over one period remove the non-oscillatory part (the slow
    # real root of an overdamped loop dominates a finite record and would bias the margin
    # high by ~2 ms) and leave the oscillation whose growth decides stability.
    for _ in range(2):
        if len(x) < w:
            return np.empty(0), np.empty(0), capped
        x = x[w // 2 : w // 2 + len(x) - w + 1] - _moving_average(x, w)
        t0 += (w // 2) * control_dt
    nw = len(x) // w
    peaks = np.abs(x[: nw * w]).reshape(nw, w).max(axis=1) if nw else np.empty(0)
    centres = t0 + (np.arange(nw) + 0.5) * w * control_dt
    keep = (np.arange(nw) >= skip_periods) & (peaks > PEAK_FLOOR)
    return centres[keep].astype(float), peaks[keep].astype(float), capped


def envelope_growth_rate(
    signal: ArrayLike,
    control_dt: float,
    period_s: float,
    *,
    skip_periods: int = SKIP_PERIODS,
    late_half: bool = False,
) -> float:
    """Exponential growth rate (1/s) of the envelope of an oscillating response.

    The signal (one sample per ``control_dt``; here e_R about one body axis, eq. 2) is
    stopped at the first sample above ``PEAK_CAP`` (0.25 rad: beyond small angles),
    detrended by two centred moving averages over ``period_s`` (the loop's crossover period
    2 pi / w_c), cut into consecutive windows of one period, and the peak of each window
    after the first ``skip_periods`` is taken. The rate is the least-squares slope of
    log(peak) against window centre time: < 0 decays, > 0 grows. ``late_half`` fits only
    the later half of the windows (used to bound the estimate's sensitivity).

    Returns ``+inf`` when fewer than two windows are usable because the response left
    small angles, ``-inf`` when it decayed into numerical noise (peaks < 1e-12 rad).
    """
    t, peaks, capped = _envelope(signal, control_dt, period_s, skip_periods)
    if late_half and len(t) >= 4:
        t, peaks = t[len(t) // 2 :], peaks[len(t) // 2 :]
    if len(t) < 2:
        return math.inf if capped else -math.inf
    slope = np.polyfit(t, np.log(peaks), 1)[0]
    return float(slope)

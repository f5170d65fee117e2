"""The statistics of the score card's cells and summary rows: success with its Wilson interval,
the censored median settling time with its order-statistic interval, the RMS error's mean and
CVaR, effort, saturation, steady accuracy and peak torque (:mod:`quadattitude.harness.scorecard`
assembles them into the card)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..sim.metrics import DIVERGED_ANGLE_DEG
from ..stats import median_interval, wilson_interval

__all__ = ["ESTIMATORS", "RELIABLE_SUCCESS", "ScoreCell", "ScoreSummary", "charged_rms_deg", "cvar", "horizon_rms_deg", "score_cell",
           "summarise", "DIVERGED_ANGLE_DEG"]

#: What each figure of a cell and a summary row is (written into scorecard.json).
ESTIMATORS: dict[str, str] = {
    "success_rate": "settled in the scenario's success band by the horizon / N; success_ci: 95 % Wilson score interval",
    "settling_median_s": "median settling time over all N episodes, unsettled ones counted as never settling (right-censored); "
                         "null when half or more did not settle; settling_ci_s: order-statistic interval with coverage "
                         "settling_ci_coverage >= 95 % (null end: not settled)",
    "rms_mean_deg": "mean over episodes of the RMS attitude error over the horizon; a diverged episode is charged 180 deg after it stopped",
    "rms_cvar50_deg": "CVaR at 0.5 of the same RMS errors: the mean of the worst half (the empirical distribution's exact CVaR)",
    "effort_mean": "mean integral |U_applied|^2 dt (N^2 m^2 s) over the episodes that did not diverge; null when all diverged",
    "saturation_mean": "mean fraction of control periods with an actuator at its limit",
    "mean_success": "mean of the success rates over the suite's delays",
    "reliable_up_to_s": "the largest suite delay up to which the success rate is >= 95 % at every delay; null when the smallest fails",
    "rms_cvar50_mean_deg": "mean over the delays of rms_cvar50_deg",
    "time_in_band_mean": "mean over episodes of the fraction of the final window's samples in the success band (0 for a diverged episode)",
    "rms_final_mean_deg": "mean over episodes of the RMS attitude error over the final window (180 deg for a diverged episode)",
    "rank": "1 + the number of entries that beat it in a paired comparison (exact sign test on success, then on the horizon "
            "RMS error, over the episodes both ran from the same start and noise; Holm-corrected, family-wise 5 %); equal ranks are ties",
    "ceiling": "success rate of the perfect-knowledge reference controller in the scenario at that delay (quadattitude.analysis.ceiling)",
    "peak_torque_median_Nm": "median over episodes of the episode's peak |U_applied| (N m)",
    "peak_torque_max_Nm": "largest peak |U_applied| of any episode (N m)",
    "authority_Nm": "the largest |tau| the scenario's declared actuators produce in any direction (N m; null: unlimited)",
    "ranked": "whether the suite ranks the scenario (suite 2: only scenarios with declared actuator limits)",
}
#: Success rate a delay must reach to count as handled in the summary row.
RELIABLE_SUCCESS: float = 0.95


def cvar(values: ArrayLike, alpha: float = 0.5) -> float:
    """CVaR_alpha of the empirical distribution of ``values`` (larger = worse).

    The mean of the worst ``(1 - alpha)`` fraction of the probability mass, each value
    having mass 1/n, the value at the boundary entering with its fractional mass (the
    Rockafellar-Uryasev definition): at alpha = 0.5 with n = 5 it is
    ``(x_(1) + x_(2) + x_(3) / 2) / 2.5`` for the values sorted worst first.
    """
    x = np.sort(np.asarray(values, dtype=float).ravel())[::-1]
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError("cvar needs one or more finite values")
    if not 0.0 <= alpha < 1.0:
        raise ValueError(f"cvar alpha must be in [0, 1), got {alpha!r}")
    tail = (1.0 - alpha) * x.size  # mass in units of 1/n
    full = math.floor(tail + 1e-12)
    frac = tail - full
    total = float(np.sum(x[:full]))
    if frac > 1e-12:
        total += frac * float(x[full])
    return total / tail


def horizon_rms_deg(row: Mapping[str, str], horizon_s: float) -> float:
    """RMS attitude error of an episode over the whole horizon, deg.

    A converged or unsettled episode ran the horizon: its ``rms_angle_deg``. A diverged one
    stopped at ``end_time``; the remaining ``horizon - end_time`` is charged
    :data:`DIVERGED_ANGLE_DEG`, time-weighted.
    """
    rms = float(row["rms_angle_deg"]) if row.get("rms_angle_deg") else float("nan")
    return charged_rms_deg(rms, row["diverged"] == "true", float(row["end_time"]), horizon_s)


def charged_rms_deg(rms_deg: float, diverged: bool, end_time_s: float, horizon_s: float) -> float:
    """:func:`horizon_rms_deg` from the numbers: an episode's RMS error (deg) over what it
    ran, whether it diverged, when it stopped, and the horizon."""
    if not diverged:
        return rms_deg
    end = min(max(end_time_s, 0.0), horizon_s)
    ran = 0.0 if not math.isfinite(rms_deg) else rms_deg * rms_deg * end
    return math.sqrt((ran + DIVERGED_ANGLE_DEG**2 * (horizon_s - end)) / horizon_s)


@dataclass(frozen=True)
class ScoreCell:
    """One controller in one scenario at one delay, over its N initial conditions."""

    controller: str
    scenario: str
    delay_s: float
    n: int
    successes: int
    diverged: int
    success_rate: float
    success_ci: tuple[float, float]
    #: median settling time (s), inf when half or more did not settle
    settling_median_s: float
    settling_ci_s: tuple[float, float]
    settling_ci_coverage: float
    rms_mean_deg: float
    rms_cvar50_deg: float
    #: mean effort of the episodes that did not diverge, N^2 m^2 s (nan: all diverged)
    effort_mean: float
    saturation_mean: float
    options: dict[str, Any] = field(default_factory=dict)
    #: where the options came from: "defaults" or "tuned: FILE"
    options_source: str = "defaults"
    #: steady accuracy over the final window: mean time in band, mean RMS error (deg)
    time_in_band_mean: float = math.nan
    rms_final_mean_deg: float = math.nan
    #: the episodes' peak |U_applied|: median and largest, N m
    peak_torque_median_Nm: float = math.nan
    peak_torque_max_Nm: float = math.nan


@dataclass(frozen=True)
class ScoreSummary:
    """One controller in one scenario, over the suite's delays."""

    controller: str
    scenario: str
    mean_success: float
    #: the largest suite delay up to which success >= 95 % at every delay; None if the first fails
    reliable_up_to_s: float | None
    options_source: str = "defaults"
    #: mean over the delays of the cells' RMS-error CVaR0.5, deg (the tie-breaker of the ranking)
    rms_cvar50_mean_deg: float = math.nan
    #: peak |U_applied| over all the entry's episodes in the scenario: median and largest, N m
    peak_torque_median_Nm: float = math.nan
    peak_torque_max_Nm: float = math.nan


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{100 * x:.0f} %"


def _time(t: float, horizon: float) -> str:
    return f"> {horizon:g}" if math.isinf(t) else f"{t:.2f}"


def _num(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def score_cell(
    rows: Sequence[Mapping[str, str]], horizon_s: float, options: Mapping[str, Any] | None = None, options_source: str = "defaults",
) -> ScoreCell:
    """The score of one cell from its CSV rows (one controller, scenario and delay)."""
    if not rows:
        raise ValueError("a score cell needs one or more episodes")
    keys = {(r["controller"], r["scenario"], float(r["delay"])) for r in rows}
    if len(keys) != 1:
        raise ValueError(f"a score cell holds one controller, scenario and delay, got {sorted(keys)}")
    (controller, scenario, delay), = keys
    n = len(rows)
    ok = [r["converged"] == "true" for r in rows]
    k = sum(ok)
    settle = [float(r["settling_time"]) if good else math.inf for r, good in zip(rows, ok)]
    lo, hi, cov = median_interval(settle, censored=True)
    rms = [horizon_rms_deg(r, horizon_s) for r in rows]
    alive = [float(r["effort"]) for r in rows if r["diverged"] != "true"]
    return ScoreCell(
        controller=controller,
        scenario=scenario,
        delay_s=delay,
        n=n,
        successes=k,
        diverged=sum(r["diverged"] == "true" for r in rows),
        success_rate=k / n,
        success_ci=wilson_interval(k, n),
        settling_median_s=float(np.median(settle)),
        settling_ci_s=(lo, hi),
        settling_ci_coverage=cov,
        rms_mean_deg=float(np.mean(rms)),
        rms_cvar50_deg=cvar(rms, 0.5),
        effort_mean=float(np.mean(alive)) if alive else math.nan,
        saturation_mean=float(np.mean([float(r["saturation_fraction"] or 0.0) for r in rows])),
        options=dict(options or {}),
        options_source=options_source,
        time_in_band_mean=_mean_of(rows, "time_in_band"),
        rms_final_mean_deg=_mean_of(rows, "rms_final_angle_deg"),
        peak_torque_median_Nm=_peak(rows, np.median),
        peak_torque_max_Nm=_peak(rows, np.max),
    )


def _peak(rows: Sequence[Mapping[str, str]], how: Any) -> float:
    values = [float(r["peak_torque"]) for r in rows if r.get("peak_torque")]
    values = [v for v in values if math.isfinite(v)]
    return float(how(values)) if values else math.nan


def _mean_of(rows: Sequence[Mapping[str, str]], column: str) -> float:
    values = [float(r[column]) for r in rows if r.get(column)]
    return float(np.mean(values)) if values else math.nan


def summarise(cells: Sequence[ScoreCell], peaks: Mapping[tuple[str, str], Sequence[float]] | None = None) -> list[ScoreSummary]:
    """One summary row per controller x scenario, over its cells' delays (``peaks``: every
    episode's peak |U| per (controller, scenario), for the row's median and maximum)."""
    groups: dict[tuple[str, str], list[ScoreCell]] = {}
    for c in cells:
        groups.setdefault((c.controller, c.scenario), []).append(c)
    out = []
    for (name, sc), cs in groups.items():
        cs = sorted(cs, key=lambda c: c.delay_s)
        reliable = None
        for c in cs:
            if c.success_rate < RELIABLE_SUCCESS - 1e-12:
                break
            reliable = c.delay_s
        sources = sorted({c.options_source for c in cs})
        p = [v for v in (peaks or {}).get((name, sc), ()) if math.isfinite(v)]
        out.append(ScoreSummary(name, sc, float(np.mean([c.success_rate for c in cs])), reliable, "; ".join(sources),
                                float(np.mean([c.rms_cvar50_deg for c in cs])),
                                float(np.median(p)) if p else math.nan, float(np.max(p)) if p else math.nan))
    return out

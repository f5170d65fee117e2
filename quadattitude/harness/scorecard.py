"""The benchmark score card: per controller x scenario x delay, with uncertainty.

From the rows of a sweep over random initial conditions (one inertia scale, D_hat = D),
:func:`score_card` computes per cell (controller, scenario, delay), over its N episodes:

* **success rate**: the fraction settled in the scenario's success band by the horizon,
  with the 95 % **Wilson score interval** (:func:`quadattitude.analysis.wilson_interval`);
* **median settling time** over *all* N episodes, one that did not settle counting as
  never settling (+inf, right-censored), with the distribution-free order-statistic
  interval of at least 95 % coverage (:func:`quadattitude.analysis.median_interval`); the
  median is "not settled" when half or more did not settle;
* **RMS attitude error** over the horizon, mean and **CVaR at 0.5** (the mean of the worst
  half: the exact CVaR of the empirical distribution, :func:`cvar`); a diverged episode
  stopped early, so the rest of its horizon is charged the largest error, 180 deg
  (:func:`horizon_rms_deg`);
* **control effort**, the mean of integral |U_applied|^2 dt over the episodes that did not
  diverge (a diverged episode's effort is cut short and not comparable), and the mean
  **saturation fraction** (control periods with an actuator at its limit).

Per controller x scenario the summary row gives the mean success rate over the delays and
the largest delay up to which the success rate stays >= 95 % at every delay of the suite.
In the markdown each scenario's controllers are ranked by mean success, then by that delay,
then by the mean over delays of the RMS error's CVaR0.5 (smaller first).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..analysis.stats import median_interval, wilson_interval

__all__ = [
    "SCORECARD_FORMAT",
    "DIVERGED_ANGLE_DEG",
    "ESTIMATORS",
    "RELIABLE_SUCCESS",
    "ScoreCell",
    "ScoreSummary",
    "ScoreCard",
    "charged_rms_deg",
    "cvar",
    "horizon_rms_deg",
    "score_card",
    "score_cell",
    "summarise",
]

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
    "rms_cvar50_mean_deg": "mean over the delays of rms_cvar50_deg; ranks controllers tied on the two above",
}
#: Identifies the layout of scorecard.json.
SCORECARD_FORMAT: str = "quadattitude-scorecard/1"
#: The attitude error charged for the rest of the horizon after a divergence (the largest).
DIVERGED_ANGLE_DEG: float = 180.0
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


@dataclass(frozen=True)
class ScoreCard:
    """The cells and summary rows of one benchmark run, and what was run."""

    suite: dict[str, Any]
    cells: list[ScoreCell]
    summary: list[ScoreSummary]
    versions: dict[str, str] = field(default_factory=dict)
    bands: dict[str, tuple[float, float]] = field(default_factory=dict)

    def cell(self, controller: str, scenario: str, delay_s: float) -> ScoreCell:
        for c in self.cells:
            if c.controller == controller and c.scenario == scenario and abs(c.delay_s - delay_s) < 1e-9:
                return c
        raise KeyError((controller, scenario, delay_s))

    def ranked(self, scenario: str) -> list[ScoreSummary]:
        """The summary rows of ``scenario``, best first: mean success, then the reliable delay,
        then the smaller mean RMS-error CVaR0.5."""
        rows = [s for s in self.summary if s.scenario == scenario]
        return sorted(rows, key=lambda s: (
            -round(s.mean_success, 12), -(-1.0 if s.reliable_up_to_s is None else s.reliable_up_to_s), round(s.rms_cvar50_mean_deg, 9),
        ))

    def as_dict(self) -> dict[str, Any]:
        """JSON data: infinities (not settled) and NaNs (no value) are ``null``."""
        return _jsonable({
            "format": SCORECARD_FORMAT,
            "suite": self.suite,
            "versions": self.versions,
            "success_bands": {k: {"angle_deg": a, "rate_rad_s": r} for k, (a, r) in self.bands.items()},
            "estimators": ESTIMATORS,
            "summary": [asdict(s) for s in self.summary],
            "cells": [asdict(c) for c in self.cells],
        })

    def markdown(self) -> str:
        s = self.suite
        horizon = float(s["horizon_s"])
        lines = [
            f"# Score card: {s['suite_id']}",
            "",
            f"{s['n_initial']} random initial conditions per cell (uniform on SO(3), |Omega| <= 1 rad/s, seed {s['seed']}), "
            f"horizon {horizon:g} s, plant inertia = model inertia (the paper's), D_hat = D. "
            "Success: settled in the scenario's band by the horizon "
            + "; ".join(f"({k}: theta < {a:g} deg, |Omega| < {r:g} rad/s)" for k, (a, r) in self.bands.items())
            + ". Intervals are 95 %: Wilson for the success rate, order statistics for the median settling time "
            "(an unsettled episode counts as never settling). RMS error over the horizon; a diverged episode is charged "
            f"{DIVERGED_ANGLE_DEG:g} deg after it stops; CVaR0.5 = mean of the worst half. Effort = mean integral |U|^2 dt "
            "(N^2 m^2 s) of the episodes that did not diverge.",
            "",
            "## Summary",
            "",
            "| scenario | rank | controller | options | mean success | success >= 95 % up to D (s) | RMS error CVaR0.5, mean over D (deg) |",
            "|---|---|---|---|---|---|---|",
        ]
        scenarios = list(dict.fromkeys(c.scenario for c in self.cells))
        for sc in scenarios:
            for rank, row in enumerate(self.ranked(sc), 1):
                up = "-" if row.reliable_up_to_s is None else f"{row.reliable_up_to_s:g}"
                lines.append(f"| {sc} | {rank} | {row.controller} | {row.options_source} | {100 * row.mean_success:.1f} % | {up} | {row.rms_cvar50_mean_deg:.2f} |")
        for sc in scenarios:
            lines += [
                "",
                f"## {sc}",
                "",
                "| controller | D (s) | success [95 % CI] | median settling (s) [95 % CI] | RMS error mean / CVaR0.5 (deg) | effort | saturation |",
                "|---|---|---|---|---|---|---|",
            ]
            for c in (c for c in self.cells if c.scenario == sc):
                lines.append(
                    f"| {c.controller} | {c.delay_s:g} | {c.successes}/{c.n} = {100 * c.success_rate:.0f} % "
                    f"[{100 * c.success_ci[0]:.0f}, {100 * c.success_ci[1]:.0f}]"
                    + (f", {c.diverged} diverged" if c.diverged else "")
                    + f" | {_time(c.settling_median_s, horizon)} [{_time(c.settling_ci_s[0], horizon)}, {_time(c.settling_ci_s[1], horizon)}]"
                    f" | {c.rms_mean_deg:.2f} / {c.rms_cvar50_deg:.2f} | {_num(c.effort_mean)} | {100 * c.saturation_mean:.1f} % |"
                )
        return "\n".join(lines)


def _time(t: float, horizon: float) -> str:
    return f"> {horizon:g}" if math.isinf(t) else f"{t:.2f}"


def _num(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    return obj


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
    )


def summarise(cells: Sequence[ScoreCell]) -> list[ScoreSummary]:
    """One summary row per controller x scenario, over its cells' delays."""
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
        out.append(ScoreSummary(name, sc, float(np.mean([c.success_rate for c in cs])), reliable, "; ".join(sources),
                                float(np.mean([c.rms_cvar50_deg for c in cs]))))
    return out


def score_card(
    rows: Sequence[Mapping[str, str]],
    suite: Mapping[str, Any],
    *,
    options: Mapping[tuple[str, str, float], tuple[Mapping[str, Any], str]] | None = None,
    versions: Mapping[str, str] | None = None,
) -> ScoreCard:
    """The score card of ``rows`` (CSV rows of any number of controllers, scenarios, delays).

    ``suite`` describes the run (``suite_id``, ``n_initial``, ``seed``, ``horizon_s``, ...);
    ``options`` maps (controller, scenario, delay) to (the options it ran with, their source).
    Cells keep the order in which their first rows appear.
    """
    horizon = float(suite["horizon_s"])
    cells_rows: dict[tuple[str, str, float], list[Mapping[str, str]]] = {}
    bands: dict[str, tuple[float, float]] = {}
    for r in rows:
        key = (r["controller"], r["scenario"], round(float(r["delay"]), 9))
        cells_rows.setdefault(key, []).append(r)
        bands.setdefault(r["scenario"], (float(r["success_angle_deg"]), float(r["success_rate"])))
    cells = []
    for key, rs in cells_rows.items():
        opts, source = (options or {}).get(key, ({}, "defaults"))
        cells.append(score_cell(rs, horizon, opts, source))
    return ScoreCard(dict(suite), cells, summarise(cells), dict(versions or {}), bands)

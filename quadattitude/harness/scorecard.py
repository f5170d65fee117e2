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

* **steady accuracy** over the final window (:data:`quadattitude.sim.metrics.STEADY_WINDOW_S`):
  the mean time in band and the mean RMS attitude error there.

Per controller x scenario the summary row gives the mean success rate over the delays and
the largest delay up to which the success rate stays >= 95 % at every delay of the suite.
The ranking is by **paired comparisons** (:mod:`quadattitude.harness.ranking`): every entry
runs on the same starts and noise streams, so entries are compared episode by episode
(sign tests on success, then on the RMS error, Holm-corrected); entries no test separates
are tied. Beside the entries, the card gives each world's **ceiling** at each delay, the
success rate of the perfect-knowledge reference (:func:`quadattitude.analysis.ceiling`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..sim.ceiling import percent
from ..sim.metrics import DIVERGED_ANGLE_DEG
from .._json import jsonable
from ..stats import median_interval, wilson_interval
from .ranking import Ranking, rank_entries, starts_to_separate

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
    "rms_cvar50_mean_deg": "mean over the delays of rms_cvar50_deg",
    "time_in_band_mean": "mean over episodes of the fraction of the final window's samples in the success band (0 for a diverged episode)",
    "rms_final_mean_deg": "mean over episodes of the RMS attitude error over the final window (180 deg for a diverged episode)",
    "rank": "1 + the number of entries that beat it in a paired comparison (exact sign test on success, then on the horizon "
            "RMS error, over the episodes both ran from the same start and noise; Holm-corrected, family-wise 5 %); equal ranks are ties",
    "ceiling": "success rate of the perfect-knowledge reference controller in the world at that delay (quadattitude.analysis.ceiling)",
    "peak_torque_median_Nm": "median over episodes of the episode's peak |U_applied| (N m)",
    "peak_torque_max_Nm": "largest peak |U_applied| of any episode (N m)",
    "authority_Nm": "the largest |tau| the world's declared actuators produce in any direction (N m; null: unlimited)",
    "ranked": "whether the suite ranks the world (suite 2: only worlds with declared actuator limits)",
}
#: Identifies the layout of scorecard.json.
SCORECARD_FORMAT: str = "quadattitude-scorecard/1"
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
    #: peak |U_applied| over all the entry's episodes in the world: median and largest, N m
    peak_torque_median_Nm: float = math.nan
    peak_torque_max_Nm: float = math.nan


@dataclass(frozen=True)
class ScoreCard:
    """The cells and summary rows of one benchmark run, and what was run."""

    suite: dict[str, Any]
    cells: list[ScoreCell]
    summary: list[ScoreSummary]
    versions: dict[str, str] = field(default_factory=dict)
    bands: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: per scenario: the paired-comparison ranking of its entries
    rankings: dict[str, Ranking] = field(default_factory=dict)
    #: per scenario: {delay_s: the perfect-knowledge ceiling's record} (``Ceiling.as_dict()``)
    ceilings: dict[str, dict[float, dict[str, Any]]] = field(default_factory=dict)
    #: per scenario: the settling rule's dwell (s), None for "to the end"
    dwells: dict[str, float | None] = field(default_factory=dict)
    #: scenarios scored but not ranked (suite 2: no declared actuator limits)
    unranked: tuple[str, ...] = ()
    #: per scenario: the largest |tau| its actuators produce, N m (inf: unlimited)
    authority: dict[str, float] = field(default_factory=dict)

    def cell(self, controller: str, scenario: str, delay_s: float) -> ScoreCell:
        for c in self.cells:
            if c.controller == controller and c.scenario == scenario and abs(c.delay_s - delay_s) < 1e-9:
                return c
        raise KeyError((controller, scenario, delay_s))

    def rank(self, controller: str, scenario: str) -> int:
        """``controller``'s rank in ``scenario`` (1 + how many entries beat it, paired)."""
        ranking = self.rankings.get(scenario)
        return 1 if ranking is None else ranking.ranks[controller]

    def ranked(self, scenario: str) -> list[ScoreSummary]:
        """The summary rows of ``scenario``, best first: by paired rank, then (within a tie,
        for display only) mean success, the reliable delay and the mean RMS-error CVaR0.5."""
        rows = [s for s in self.summary if s.scenario == scenario]
        return sorted(rows, key=lambda s: (
            self.rank(s.controller, scenario),
            -round(s.mean_success, 12), -(-1.0 if s.reliable_up_to_s is None else s.reliable_up_to_s), round(s.rms_cvar50_mean_deg, 9),
        ))

    def rank_label(self, controller: str, scenario: str) -> str:
        """The rank as the card prints it: ``"2="`` when tied, ``"-"`` in an unranked world."""
        if scenario in self.unranked:
            return "-"
        ranking = self.rankings.get(scenario)
        r = self.rank(controller, scenario)
        return f"{r}=" if ranking is not None and ranking.tied(controller) else str(r)

    def separation(self, scenario: str) -> str:
        """One sentence on the top two of ``scenario``: separated, or how many starts would."""
        top = self.ranked(scenario)[:2]
        ranking = self.rankings.get(scenario)
        if len(top) < 2 or ranking is None:
            return ""
        a, b = top[0].controller, top[1].controller
        comp = next(c for c in ranking.comparisons if {c.a, c.b} == {a, b})
        won = [d for d in ranking.decided if {d[0], d[1]} == {a, b}]
        if won:
            return f"{won[0][0]} beats {won[0][1]} on {won[0][2]} over {comp.pairs} paired episodes."
        n_delays = len({c.delay_s for c in self.cells if c.scenario == scenario})
        what, starts = starts_to_separate(comp, n_delays)
        if starts is None:
            return (f"{a} and {b} are tied: over {comp.pairs} paired episodes their wins balance exactly on success "
                    f"({comp.success_wins} to {comp.success_losses}) and on RMS error ({comp.rms_wins} to {comp.rms_losses}).")
        return (f"{a} and {b} are tied (sign tests on {comp.pairs} paired episodes: success p = {comp.p_success:.3g}, "
                f"RMS error p = {comp.p_rms:.3g}); about {starts} starts per cell would separate them on {what} "
                "(80 % power, two-sided 5 %, at the observed effect).")

    def as_dict(self) -> dict[str, Any]:
        """JSON data: infinities (not settled) and NaNs (no value) are ``null``."""
        return jsonable({
            "format": SCORECARD_FORMAT,
            "suite": self.suite,
            "versions": self.versions,
            "success_bands": {k: {"angle_deg": a, "rate_rad_s": r, "dwell_s": self.dwells.get(k)} for k, (a, r) in self.bands.items()},
            "estimators": ESTIMATORS,
            "summary": [{**asdict(s), "rank": None if s.scenario in self.unranked else self.rank(s.controller, s.scenario),
                         "tied": self.rank_label(s.controller, s.scenario).endswith("=")}
                        for s in self.summary],
            "worlds": {k: {"ranked": k not in self.unranked, "authority_Nm": self.authority.get(k)} for k in self.bands},
            "cells": [asdict(c) for c in self.cells],
            "ceilings": {k: [v[d] for d in sorted(v)] for k, v in self.ceilings.items()},
            "comparisons": {k: [asdict(c) for c in r.comparisons] for k, r in self.rankings.items()},
        })

    def markdown(self) -> str:
        s = self.suite
        horizon = float(s["horizon_s"])

        def rule(k: str) -> str:
            dwell = self.dwells.get(k)
            return "to the end" if dwell is None else f"first dwell of {dwell:g} s"

        lines = [
            f"# Score card: {s['suite_id']}",
            "",
            f"{s['n_initial']} random initial conditions per cell (uniform on SO(3), |Omega| <= 1 rad/s, seed {s['seed']}, the "
            "evaluation stream), every entry on the same starts and noise streams; "
            f"horizon {horizon:g} s, plant inertia = model inertia (the paper's), D_hat = D. "
            "Success: settled in the scenario's band by its rule "
            + "; ".join(f"({k}: theta < {a:g} deg, |Omega| < {r:g} rad/s, {rule(k)})" for k, (a, r) in self.bands.items())
            + ". Rank: 1 + the entries that beat it in paired sign tests (success, then RMS error; Holm, 5 %); '=' marks a tie. "
            "Ceiling: the perfect-knowledge reference's success rate (quadattitude.analysis.ceiling). "
            "Intervals are 95 %: Wilson for the success rate, order statistics for the median settling time "
            "(an unsettled episode counts as never settling). RMS error over the horizon; a diverged episode is charged "
            f"{DIVERGED_ANGLE_DEG:g} deg after it stops; CVaR0.5 = mean of the worst half. Steady: time in band and RMS error over "
            "the final 2 s. Effort = mean integral |U|^2 dt (N^2 m^2 s) of the episodes that did not diverge.",
            "",
            "## Summary",
            "",
            "| scenario | rank | controller | options | mean success | ceiling, mean over D | success >= 95 % up to D (s) | RMS error CVaR0.5, mean over D (deg) | peak \\|U\\| median / max (N m) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        scenarios = list(dict.fromkeys(c.scenario for c in self.cells))
        for sc in scenarios:
            ceil = self.ceilings.get(sc, {})
            ceil_mean = percent(float(np.mean([v["success_rate"] for v in ceil.values()]))) if ceil else "-"
            for row in self.ranked(sc):
                up = "-" if row.reliable_up_to_s is None else f"{row.reliable_up_to_s:g}"
                lines.append(f"| {sc} | {self.rank_label(row.controller, sc)} | {row.controller} | {row.options_source} | "
                             f"{100 * row.mean_success:.1f} % | {ceil_mean} | {up} | {row.rms_cvar50_mean_deg:.2f} | "
                             f"{_num(row.peak_torque_median_Nm)} / {_num(row.peak_torque_max_Nm)} |")
        for sc in scenarios:
            ceil = self.ceilings.get(sc, {})
            lines += ["", f"## {sc}", ""]
            auth = self.authority.get(sc)
            if auth is not None:
                lines += [("Actuators: unlimited (no vehicle gives this; the x500's rotors give 2.99 N m)." if math.isinf(auth)
                           else f"Actuators: |tau| <= {auth:.3g} N m.") + (" Not ranked: no declared actuator limits, so it is the "
                           "paper's reproduction, scored beside the ranked worlds." if sc in self.unranked else ""), ""]
            sep = "" if sc in self.unranked else self.separation(sc)
            if sep:
                lines += [sep, ""]
            if ceil:
                lines.append("Ceiling (perfect knowledge): " + ", ".join(
                    f"D = {d:g} s: {percent(v['success_rate'])}" for d, v in sorted(ceil.items())) + ".")
                lines.append("")
                lines += self._best_against_ceiling(sc, ceil)
            lines += [
                "| controller | D (s) | success [95 % CI] | ceiling | median settling (s) [95 % CI] | RMS error mean / CVaR0.5 (deg) | steady: in band, RMS (deg) | effort | saturation | peak \\|U\\| median / max (N m) |",
                "|---|---|---|---|---|---|---|---|---|---|",
            ]
            for c in (c for c in self.cells if c.scenario == sc):
                cv = ceil.get(round(c.delay_s, 9))
                cv_text = "-" if cv is None else percent(cv["success_rate"])
                lines.append(
                    f"| {c.controller} | {c.delay_s:g} | {c.successes}/{c.n} = {100 * c.success_rate:.0f} % "
                    f"[{100 * c.success_ci[0]:.0f}, {100 * c.success_ci[1]:.0f}]"
                    + (f", {c.diverged} diverged" if c.diverged else "")
                    + f" | {cv_text}"
                    + f" | {_time(c.settling_median_s, horizon)} [{_time(c.settling_ci_s[0], horizon)}, {_time(c.settling_ci_s[1], horizon)}]"
                    f" | {c.rms_mean_deg:.2f} / {c.rms_cvar50_deg:.2f} | {_pct(c.time_in_band_mean)}, {_num(c.rms_final_mean_deg)}"
                    f" | {_num(c.effort_mean)} | {100 * c.saturation_mean:.1f} % | {_num(c.peak_torque_median_Nm)} / {_num(c.peak_torque_max_Nm)} |"
                )
        return "\n".join(lines)

    def best_at(self, scenario: str, delay_s: float) -> ScoreCell:
        """The cell of ``scenario`` at ``delay_s`` with the highest success rate (then the lower RMS-error CVaR0.5)."""
        cells = [c for c in self.cells if c.scenario == scenario and abs(c.delay_s - delay_s) < 1e-9]
        return min(cells, key=lambda c: (-c.success_rate, c.rms_cvar50_deg))

    def _best_against_ceiling(self, sc: str, ceil: Mapping[float, Mapping[str, Any]]) -> list[str]:
        lines = ["| D (s) | ceiling | best entry | its success [95 % CI] | below the ceiling (points) |", "|---|---|---|---|---|"]
        for d, v in sorted(ceil.items()):
            try:
                best = self.best_at(sc, d)
            except ValueError:
                continue
            lines.append(f"| {d:g} | {percent(v['success_rate'])} | {best.controller} | {100 * best.success_rate:.0f} % "
                         f"[{100 * best.success_ci[0]:.0f}, {100 * best.success_ci[1]:.0f}] | "
                         f"{100 * (v['success_rate'] - best.success_rate):.1f} |")
        return lines + [""]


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


def score_card(
    rows: Sequence[Mapping[str, str]],
    suite: Mapping[str, Any],
    *,
    options: Mapping[tuple[str, str, float], tuple[Mapping[str, Any], str]] | None = None,
    versions: Mapping[str, str] | None = None,
    ceilings: Mapping[str, Mapping[float, Mapping[str, Any]]] | None = None,
    ranked: Sequence[str] | None = None,
    authority: Mapping[str, float] | None = None,
) -> ScoreCard:
    """The score card of ``rows`` (CSV rows of any number of controllers, scenarios, delays).

    ``suite`` describes the run (``suite_id``, ``n_initial``, ``seed``, ``horizon_s``, ...);
    ``options`` maps (controller, scenario, delay) to (the options it ran with, their source);
    ``ceilings`` maps scenario -> delay -> the ceiling's record; ``ranked`` names the
    scenarios whose entries are ranked (None: all); ``authority`` the largest |tau| of each
    world's actuators (N m). Cells keep the order in which their first rows appear. Entries
    are paired on (delay, start, noise seed).
    """
    horizon = float(suite["horizon_s"])
    cells_rows: dict[tuple[str, str, float], list[Mapping[str, str]]] = {}
    bands: dict[str, tuple[float, float]] = {}
    dwells: dict[str, float | None] = {}
    paired: dict[str, dict[str, dict[tuple[object, ...], tuple[bool, float]]]] = {}
    for r in rows:
        d = round(float(r["delay"]), 9)
        key = (r["controller"], r["scenario"], d)
        cells_rows.setdefault(key, []).append(r)
        bands.setdefault(r["scenario"], (float(r["success_angle_deg"]), float(r["success_rate"])))
        dwells.setdefault(r["scenario"], float(r["success_dwell_s"]) if r.get("success_dwell_s") else None)
        ep_key = (d, r.get("initial", r["episode"]), r.get("noise_seed", ""))
        paired.setdefault(r["scenario"], {}).setdefault(r["controller"], {})[ep_key] = (
            r["converged"] == "true", horizon_rms_deg(r, horizon))
    cells = []
    for key, rs in cells_rows.items():
        opts, source = (options or {}).get(key, ({}, "defaults"))
        cells.append(score_cell(rs, horizon, opts, source))
    unranked = tuple(sc for sc in paired if ranked is not None and sc not in ranked)
    rankings = {sc: rank_entries(entries) for sc, entries in paired.items() if sc not in unranked}
    ceil = {sc: {round(float(d), 9): dict(v) for d, v in per.items()} for sc, per in (ceilings or {}).items()}
    peaks: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        if r.get("peak_torque"):
            peaks.setdefault((r["controller"], r["scenario"]), []).append(float(r["peak_torque"]))
    return ScoreCard(dict(suite), cells, summarise(cells, peaks), dict(versions or {}), bands, rankings, ceil, dwells,
                     unranked, {k: float(v) for k, v in (authority or {}).items()})

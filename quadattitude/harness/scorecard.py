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
are tied. Beside the entries, the card gives each scenario's **ceiling** at each delay, the
success rate of the perfect-knowledge reference (:func:`quadattitude.analysis.ceiling`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .._json import jsonable
from ..sim.ceiling import percent
from .cells import (
    DIVERGED_ANGLE_DEG,
    ESTIMATORS,
    RELIABLE_SUCCESS,
    ScoreCell,
    ScoreSummary,
    _num,
    _pct,
    _time,
    charged_rms_deg,
    cvar,
    horizon_rms_deg,
    score_cell,
    summarise,
)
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

#: Identifies the layout of scorecard.json.
SCORECARD_FORMAT: str = "quadattitude-scorecard/1"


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
        """The rank as the card prints it: ``"2="`` when tied, ``"-"`` in an unranked scenario."""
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
                           "paper's reproduction, scored beside the ranked scenarios." if sc in self.unranked else ""), ""]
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
    scenario's actuators (N m). Cells keep the order in which their first rows appear. Entries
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

"""Figures of the stability analysis (:mod:`quadattitude.analysis`): each takes the result
object, returns the Figure and, with ``path``, also writes it there (PNG, 120 dpi)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.robustness import RobustnessMap
from ._style import Figure, _colour, plt, save_figure

if TYPE_CHECKING:
    from ..analysis.lee_margins import MarginTable
    from ..analysis.montecarlo import MonteCarloResult

__all__ = ["plot_growth_rates", "plot_stability_region", "plot_monte_carlo"]


def plot_growth_rates(table: MarginTable, path: str | Path | None = None) -> Figure:
    """Envelope growth rate vs delay near each margin, one panel per gain pair.

    Lines: the simulated growth rate per body axis; dashed verticals: the analytic
    margins D*; dots: the interpolated critical delays.
    """
    pairs = table.gain_pairs
    fig, axes = plt.subplots(1, len(pairs), figsize=(3.6 * len(pairs) + 0.6, 3.4), squeeze=False, constrained_layout=True)
    for ax, (k_R, k_O) in zip(axes[0], pairs):
        for i, r in enumerate(row for row in table.rows if (row.k_R, row.k_Omega) == (k_R, k_O)):
            colour = f"C{r.axis}"
            d = np.array(r.delays_s)
            g = np.array(r.growth_rate_per_s)
            # the neighbourhood of the margin: where the rate is known and the grid is fine
            near = np.isfinite(g) & (np.abs(d - r.analytic_delay_s) <= max(0.25 * r.analytic_delay_s, 0.004))
            ax.plot(1e3 * d[near], g[near], "o-", ms=3, color=colour, label=f"{r.axis_name}")
            ax.axvline(1e3 * r.analytic_delay_s, color=colour, ls="--", lw=0.8)
            if r.critical_delay_s is not None:
                ax.plot([1e3 * r.critical_delay_s], [0.0], "k.", ms=8)
        ax.axhline(0.0, color="0.4", lw=0.8)
        ax.set_xlabel("delay D (ms)")
        ax.set_ylabel("envelope growth rate (1/s)")
        ax.set_title(f"k_R = {k_R:g}, k_Omega = {k_O:g}", fontsize=9)
        ax.legend(fontsize=7, title="axis", title_fontsize=7)
    fig.suptitle("Lee: growth rate of the 5 deg response; dashed = analytic margin D*, dot = simulated D_c", fontsize=9)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_stability_region(maps: RobustnessMap | Sequence[RobustnessMap], path: str | Path | None = None) -> Figure:
    """Stability regions: D on x, the tolerated scale / mismatch interval on y.

    One panel per map, one band and curve pair per controller. Triangles mark bounds
    that reached the search range edge (no failure found); crosses mark delays at which
    the nominal episode itself fails.
    """
    maps = [maps] if isinstance(maps, RobustnessMap) else list(maps)
    if not maps:
        raise ValueError("plot_stability_region needs at least one RobustnessMap")
    fig, axes = plt.subplots(1, len(maps), figsize=(5.2 * len(maps), 4.0), squeeze=False, constrained_layout=True)
    for ax, m in zip(axes[0], maps):
        for i, name in enumerate(m.controllers):
            colour = _colour(name, i)
            cells = [c for c in m.cells if c.controller == name]
            ok = [c for c in cells if c.lower is not None and c.upper is not None]
            d = np.array([c.delay_s for c in ok])
            lo = np.array([c.lower.tolerated for c in ok])  # type: ignore[union-attr]
            hi = np.array([c.upper.tolerated for c in ok])  # type: ignore[union-attr]
            if ok:
                ax.fill_between(d, lo, hi, color=colour, alpha=0.15, lw=0)
                ax.plot(d, lo, "-", color=colour, marker="o", ms=3, label=name)
                ax.plot(d, hi, "-", color=colour, marker="o", ms=3)
                for c in ok:
                    assert c.lower is not None and c.upper is not None
                    ax.plot([c.delay_s, c.delay_s], [c.lower.tolerated, c.upper.tolerated], color=colour, lw=0.8, alpha=0.6)
                    if c.lower.at_range_edge:
                        ax.plot(c.delay_s, c.lower.tolerated, "v", color=colour, ms=7)
                    if c.upper.at_range_edge:
                        ax.plot(c.delay_s, c.upper.tolerated, "^", color=colour, ms=7)
            fails = [c.delay_s for c in cells if not c.nominal_converged]
            if fails:
                ax.plot(fails, np.ones(len(fails)), "x", color=colour, ms=8, mew=2, label=f"{name}: nominal episode fails")
        ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
        if m.kind == "inertia_scale":
            ax.set_yscale("log")
            ax.set_ylabel("inertia scale (plant / model)")
            ax.set_title("Tolerated inertia scale", fontsize=10)
        else:
            ax.set_ylabel("delay mismatch D_hat / D")
            ax.set_title("Tolerated delay mismatch", fontsize=10)
        ax.set_ylim(m.search_range[0] if m.kind == "delay_mismatch" else m.search_range[0] / 1.15, m.search_range[1] * 1.15)
        ax.set_xlabel("delay D (s)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"Converged within {maps[0].horizon_s:g} s from the paper's initial condition (k_R = {maps[0].k_R:g}, k_Omega = {maps[0].k_Omega:g}); "
                 "triangles: no failure up to the range edge", fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_monte_carlo(result: MonteCarloResult, path: str | Path | None = None) -> Figure:
    """Fraction converged with its Wilson interval vs D, and settling-time box plots.

    Box plots are notched at the median's order-statistic interval; the whiskers span the
    converged episodes' range.
    """
    names: list[str] = []
    for c in result.cells:
        if c.controller not in names:
            names.append(c.controller)
    delays = sorted({c.delay_s for c in result.cells})
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.0), constrained_layout=True)
    span = (max(delays) - min(delays)) or 0.1
    width = 0.8 / max(len(names), 1)  # box plots on categorical positions 0, 1, ... per delay
    for i, name in enumerate(names):
        colour = _colour(name, i)
        cells = [c for c in result.cells if c.controller == name]
        d = np.array([c.delay_s for c in cells])
        f = np.array([c.fraction_converged for c in cells])
        err = np.array([[c.fraction_converged - c.fraction_ci[0] for c in cells], [c.fraction_ci[1] - c.fraction_converged for c in cells]])
        offset = (i - (len(names) - 1) / 2) * 0.01 * span  # side by side, not hiding each other
        a1.errorbar(d + offset, f, yerr=err, fmt="o-", color=colour, capsize=3, ms=4, label=name)
        have = [c for c in cells if c.settling_times_s]
        if have:
            pos = [delays.index(c.delay_s) + (i - (len(names) - 1) / 2) * width for c in have]
            bp = a2.boxplot(
                [list(c.settling_times_s) for c in have], positions=pos, widths=0.85 * width, notch=True,
                conf_intervals=[c.settling_median_ci_s for c in have], usermedians=[c.settling_median_s for c in have],
                whis=(0, 100), patch_artist=True, manage_ticks=False,
            )
            for box in bp["boxes"]:
                box.set(facecolor=colour, alpha=0.35, edgecolor=colour)
            for key in ("whiskers", "caps", "medians"):
                for line in bp[key]:
                    line.set(color=colour)
            a2.plot([], [], color=colour, lw=6, alpha=0.35, label=name)
    pct = f"{100 * result.confidence:g} %"
    a1.set_ylim(-0.03, 1.03)
    a1.set_xlabel("delay D (s)")
    a1.set_ylabel(f"fraction converged ({pct} Wilson interval)")
    a1.legend(fontsize=8)
    a2.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
    a2.set_xlim(-0.6, len(delays) - 0.4)
    a2.set_xlabel("delay D (s)")
    a2.set_ylabel("settling time (s)")
    if not any(c.settling_times_s for c in result.cells):
        a2.text(0.5, 0.5, "no episode converged", ha="center", va="center", transform=a2.transAxes, color="0.4")
    a2.set_title(f"converged episodes: box = quartiles, notch = {pct} CI of the median, whiskers = range", fontsize=8)
    if a2.get_legend_handles_labels()[0]:
        a2.legend(fontsize=8)
    fig.suptitle(f"{result.n_initial} random initial conditions per cell (seed {result.seed}), horizon {result.horizon_s:g} s", fontsize=9)
    if path is not None:
        save_figure(fig, path)
    return fig

"""The score card's figure: success rate and median settling time over the delay."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ._style import Figure, _colour, plt, save_figure

__all__ = ["plot_scorecard"]


def plot_scorecard(card: Any, path: str | Path | None = None) -> Figure:
    """One column per scenario: success rate with its 95 % Wilson interval and the scenario's
    perfect-knowledge ceiling, dashed (top), and the
    median settling time with its 95 % interval (bottom), one line per controller.

    ``card`` is a ``quadattitude.harness.scorecard.ScoreCard``. A median that is not
    settled (half or more episodes never settled) is drawn as a hollow marker on the
    horizon line, an interval end that is not settled as an arrow up to it, so no point
    leaves the plot silently. Returns the Figure; with ``path`` it is written there and closed.
    """
    horizon = float(card.suite["horizon_s"])
    scenarios = list(dict.fromkeys(c.scenario for c in card.cells))
    controllers = list(dict.fromkeys(c.controller for c in card.cells))
    fig, axes = plt.subplots(2, len(scenarios), figsize=(4.2 * len(scenarios) + 0.6, 6.4), squeeze=False, sharex=True)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.09, top=0.9, hspace=0.12, wspace=0.25)
    n_ctrl = len(controllers)
    for j, sc in enumerate(scenarios):
        top, bottom = axes[0, j], axes[1, j]
        for i, name in enumerate(controllers):
            cells = sorted((c for c in card.cells if c.scenario == sc and c.controller == name), key=lambda c: c.delay_s)
            if not cells:
                continue
            colour = _colour(name, i)
            # a small horizontal offset per controller keeps the error bars apart
            step = min(np.diff([c.delay_s for c in cells]), default=0.05)
            x = np.array([c.delay_s for c in cells]) + (i - (n_ctrl - 1) / 2) * 0.06 * step
            p = np.array([c.success_rate for c in cells])
            lo = np.array([c.success_ci[0] for c in cells])
            hi = np.array([c.success_ci[1] for c in cells])
            top.errorbar(x, 100 * p, yerr=100 * np.array([p - lo, hi - p]), color=colour, marker="o", ms=4, capsize=2, lw=1.2, label=name)
            med = np.array([c.settling_median_s for c in cells])
            slo = np.array([c.settling_ci_s[0] for c in cells])
            shi = np.array([c.settling_ci_s[1] for c in cells])
            settled = np.isfinite(med)
            shown = np.where(settled, med, horizon)
            lo_shown = np.where(np.isfinite(slo), slo, horizon)
            hi_shown = np.where(np.isfinite(shi), shi, horizon)
            bottom.errorbar(x[settled], shown[settled], yerr=[shown[settled] - lo_shown[settled], hi_shown[settled] - shown[settled]],
                            color=colour, marker="o", ms=4, capsize=2, lw=1.2, label=name)
            if np.any(~settled):
                bottom.plot(x[~settled], shown[~settled], ls="none", marker="o", ms=6, mfc="none", mec=colour)
            for xk, ok, h in zip(x, settled, shi):
                if ok and math.isinf(h):
                    bottom.annotate("", xy=(xk, horizon), xytext=(xk, horizon * 0.93), arrowprops={"arrowstyle": "->", "color": colour, "lw": 0.8})
        ceil = getattr(card, "ceilings", {}).get(sc, {})
        if ceil:  # what no causal controller can beat, at each delay
            ds = sorted(ceil)
            top.plot(ds, [100 * ceil[d]["success_rate"] for d in ds], color="k", lw=1.0, ls="--", label="ceiling (perfect knowledge)")
        top.set_ylim(-3, 103)
        top.axhline(95, color="0.6", lw=0.7, ls=":")
        top.set_title(sc)
        bottom.axhline(horizon, color="0.6", lw=0.7, ls="--")
        bottom.set_ylim(0, horizon * 1.05)
        bottom.set_xlabel("delay D (s)")
        if j == 0:
            top.set_ylabel("success rate (%), 95 % Wilson")
            bottom.set_ylabel("median settling time (s), 95 % CI")
            top.legend(fontsize=7, loc="center right")
    fig.suptitle(
        f"{card.suite['suite_id']}: {card.suite['n_initial']} random starts per point; hollow = median not settled by {horizon:g} s",
        fontsize=9,
    )
    if path is not None:
        save_figure(fig, path, dpi=120, pil_kwargs={"compress_level": 3})
    return fig

"""Settling-time heatmaps of a sweep: delay D x inertia scale, one panel per controller."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ._style import Figure, plt, save_figure

__all__ = ["plot_settling_heatmaps"]


def plot_settling_heatmaps(
    tables: Mapping[str, np.ndarray],
    delays: Sequence[float],
    scale_labels: Sequence[str],
    path: str | Path | None = None,
    title: str = "Settling time (s) to theta < 1 deg, |Omega| < 0.01 rad/s",
) -> Figure:
    """One panel per table (D rows x scale columns, NaN = not converged), one colour scale.

    Returns the Figure; with ``path`` it is also written there (PNG, 130 dpi) and closed.
    """
    names = list(tables)
    finite = np.concatenate([t[np.isfinite(t)] for t in tables.values()] + [np.array([])])
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if vmax - vmin < 1e-9:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    width = 1.2 + 0.75 * len(scale_labels) * len(names) + 1.0
    height = 0.5 * len(delays) + 1.8
    # a fixed layout: a layout engine would draw the figure twice (this runs at the end of
    # every sweep, so its cost is part of the sweep's wall time)
    fig, axes = plt.subplots(1, len(names), figsize=(width, height), squeeze=False)
    fig.subplots_adjust(left=0.9 / width, right=1 - 1.4 / width, bottom=0.8 / height, top=1 - 0.65 / height, wspace=0.35)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
    im = None
    for ax, name in zip(axes[0], names):
        table = tables[name]
        im = ax.imshow(np.ma.masked_invalid(table), cmap=cmap, vmin=vmin, vmax=vmax, aspect="auto", origin="lower")
        for (i, j), v in np.ndenumerate(table):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7, color="w" if v < 0.5 * (vmin + vmax) else "k")
            else:
                ax.text(j, i, "x", ha="center", va="center", fontsize=9, color="0.3")
        ax.set_xticks(range(len(scale_labels)), scale_labels, rotation=45 if max(map(len, scale_labels)) > 4 else 0, fontsize=8)
        ax.set_yticks(range(len(delays)), [f"{d:g}" for d in delays], fontsize=8)
        ax.set_xlabel("inertia scale (plant / model)")
        ax.set_ylabel("delay D (s)")
        ax.set_title(name)
    if im is not None:
        cax = fig.add_axes((1 - 1.2 / width, 0.8 / height, 0.15 / width, 1 - 1.45 / height))
        fig.colorbar(im, cax=cax, label="settling time (s); x = not converged")
    fig.suptitle(title, fontsize=9)
    if path is not None:
        save_figure(fig, path, dpi=130, pil_kwargs={"compress_level": 3})
    return fig

"""Time series of episodes: attitude error, body rates, applied torque; the paper's Figs. 1-3."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..sim.episode import Trajectory  # loaded already (by quadattitude); at run time so the API reference resolves the hints
from ..so3 import psi
from ._style import Figure, _colour, plt, save_figure

__all__ = ["plot_trajectories", "plot_paper_figures"]

#: File names and titles of the paper's figures drawn by :func:`plot_paper_figures`.
PAPER_FIGURES: tuple[tuple[str, str], ...] = (
    ("fig1_attitude.png", "Fig. 1: attitude"),
    ("fig2_angular_velocity.png", "Fig. 2: angular velocity stabilisation"),
    ("fig3_control_input.png", "Fig. 3: control input"),
)


def plot_trajectories(trajectories: Mapping[str, Trajectory], path: str | Path | None = None, title: str = "") -> Figure:
    """Attitude error, body rates and applied torque of several episodes on shared axes.

    Returns the Figure (three axes); with ``path`` it is also written there (PNG, 120 dpi)
    and closed.
    """
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True, constrained_layout=True)
    _attitude(axes[0], trajectories)
    _rates(axes[1], trajectories)
    _torques(axes[2], trajectories)
    axes[2].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    if path is not None:
        save_figure(fig, path)
    return fig


def _limits(ax: plt.Axes, trajectories: Mapping[str, Trajectory], series: Sequence[np.ndarray], unit: str = "") -> None:
    """Bound the axes by the bounded episodes (a diverging one would flatten them), and mark
    every curve that leaves them: a triangle where it first crosses the edge, and a note
    with the time and its peak, so no curve runs off the plot without a word."""
    bounded = [s for s, tr in zip(series, trajectories.values()) if not tr.diverged and s.size]
    if not (bounded and len(bounded) < len(series)):
        return
    lo = min(float(np.nanmin(s)) for s in bounded)
    hi = max(float(np.nanmax(s)) for s in bounded)
    pad = 0.25 * (hi - lo or 1.0)
    ylo, yhi = lo - pad, hi + pad
    ax.set_ylim(ylo, yhi)
    notes = []
    for i, ((name, tr), values) in enumerate(zip(trajectories.items(), series)):
        v = np.asarray(values).reshape(len(tr.t), -1)
        out = ~np.isfinite(v) | (v > yhi) | (v < ylo)
        rows = np.flatnonzero(out.any(axis=1))
        if rows.size == 0:
            continue
        k = int(rows[0])
        up = bool(np.any(v[k] > yhi) or not np.all(np.isfinite(v[k])))
        edge = yhi if up else ylo
        ax.plot([tr.t[k]], [edge], marker="^" if up else "v", color=_colour(name, i), ms=9, clip_on=False, zorder=5)
        peak = float(np.nanmax(np.abs(np.where(np.isfinite(v), v, np.nan)))) if np.isfinite(v).any() else float("inf")
        notes.append(f"{name}: off scale from t = {tr.t[k]:.2f} s (largest magnitude {peak:.3g}{unit})")
    if notes:
        ax.text(0.99, 0.03, "\n".join(notes), transform=ax.transAxes, fontsize=7, va="bottom", ha="right",
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})


def _label(name: str, tr: Trajectory) -> str:
    m = tr.metrics()
    if m.converged:
        return f"{name}: settles at {m.settling_time:.2f} s"
    return f"{name}: diverged at {m.end_time:.2f} s" if m.diverged else f"{name}: not converged"


def _attitude(ax: plt.Axes, trajectories: Mapping[str, Trajectory]) -> None:
    series = []
    for i, (name, tr) in enumerate(trajectories.items()):
        ax.plot(tr.t, tr.attitude_error_deg, color=_colour(name, i), label=_label(name, tr))
        series.append(tr.attitude_error_deg)
    ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
    ax.set_ylabel("attitude error theta (deg)")
    ax.set_ylim(0, 185)
    ax.legend(fontsize=8)


def _components(ax: plt.Axes, trajectories: Mapping[str, Trajectory], field: str, symbol: str, ylabel: str, unit: str = "") -> None:
    """The x, y, z components of a (n, 3) trajectory field, one colour per controller."""
    series = []
    for i, (name, tr) in enumerate(trajectories.items()):
        values = getattr(tr, field)
        for k, ls in enumerate(("-", "--", ":")):
            ax.plot(tr.t, values[:, k], color=_colour(name, i), ls=ls, lw=1.1, label=f"{name} {symbol.format('xyz'[k])}")
        series.append(values)
    _limits(ax, trajectories, series, unit)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, ncol=2)


def _rates(ax: plt.Axes, trajectories: Mapping[str, Trajectory]) -> None:
    _components(ax, trajectories, "omega", "Omega_{}", "body rate Omega (rad/s)", " rad/s")


def _torques(ax: plt.Axes, trajectories: Mapping[str, Trajectory]) -> None:
    _components(ax, trajectories, "torque_applied", "U_{}(t - D)", "applied torque (N m)", " N m")


def plot_paper_figures(
    trajectories: Mapping[str, Trajectory], out_dir: str | Path | None = None, delay: float | None = None
) -> list[Figure]:
    """The paper's Figs. 1-3 (attitude, angular velocity, control input) with all controllers.

    Returns the three Figures, in that order. With ``out_dir`` each is also written there
    (``fig1_attitude.png``, ``fig2_angular_velocity.png``, ``fig3_control_input.png``, PNG,
    120 dpi; see ``PAPER_FIGURES``) and closed. ``delay`` (s) goes into the titles;
    by default it is the trajectories' common ``delay`` (left out if they differ).
    """
    if delay is None:
        common = {float(tr.delay) for tr in trajectories.values()}
        delay = common.pop() if len(common) == 1 else None
    suffix = "" if delay is None else f", D = {delay:g} s"
    figs = []
    for (fname, title), draw in zip(PAPER_FIGURES, (None, _rates, _torques)):
        if draw is None:
            fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, constrained_layout=True)
            _attitude(axes[0], trajectories)
            for i, (name, tr) in enumerate(trajectories.items()):
                axes[1].plot(tr.t, psi(tr.R), color=_colour(name, i), label=name)
            axes[1].set_ylabel("Psi = tr(I - R) / 2")
            axes[1].set_ylim(0, 2.05)
            axes[1].legend(fontsize=8)
            axes[1].set_xlabel("t (s)")
        else:
            fig, ax = plt.subplots(figsize=(7, 3.8), constrained_layout=True)
            draw(ax, trajectories)
            ax.set_xlabel("t (s)")
        fig.suptitle(f"{title}{suffix}", fontsize=10)
        if out_dir is not None:
            save_figure(fig, Path(out_dir) / fname)
        figs.append(fig)
    return figs

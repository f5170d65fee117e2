"""Figures: computation returns data, these functions draw it (matplotlib, Agg)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .simulator import Trajectory  # noqa: E402
from .so3 import psi  # noqa: E402

__all__ = ["plot_settling_heatmaps", "plot_trajectories", "plot_paper_figures", "warm_up"]

_COLOURS = {"lee": "tab:red", "predictor": "tab:blue", "predictor-omega": "tab:green"}


def _colour(name: str, i: int) -> str:
    return _COLOURS.get(name, f"C{i + 3}")


def warm_up() -> None:
    """Draw a throwaway figure with text, so fonts and the Agg canvas are loaded."""
    import io

    fig, ax = plt.subplots(figsize=(1, 1))
    ax.text(0.5, 0.5, "0.0")
    fig.savefig(io.BytesIO(), format="png", dpi=20)
    plt.close(fig)


def plot_settling_heatmaps(
    tables: Mapping[str, np.ndarray],
    delays: Sequence[float],
    scale_labels: Sequence[str],
    path: str | Path,
    title: str = "Settling time (s) to theta < 1 deg, |Omega| < 0.01 rad/s",
) -> Path:
    """One panel per table (D rows x scale columns, NaN = not converged), one colour scale."""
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
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.85")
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
    path = Path(path)
    fig.savefig(path, dpi=130, pil_kwargs={"compress_level": 3})
    plt.close(fig)
    return path


def plot_trajectories(trajectories: Mapping[str, Trajectory], path: str | Path, title: str = "") -> Path:
    """Attitude error, body rates and applied torque of several episodes on shared axes."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True, constrained_layout=True)
    _attitude(axes[0], trajectories)
    _rates(axes[1], trajectories)
    _torques(axes[2], trajectories)
    axes[2].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _limits(ax: plt.Axes, trajectories: Mapping[str, Trajectory], series: Sequence[np.ndarray]) -> None:
    # a diverging episode would flatten the others: bound the axes by the bounded ones
    bounded = [s for s, tr in zip(series, trajectories.values()) if not tr.diverged and s.size]
    if bounded and len(bounded) < len(series):
        lo = min(float(np.nanmin(s)) for s in bounded)
        hi = max(float(np.nanmax(s)) for s in bounded)
        pad = 0.25 * (hi - lo or 1.0)
        ax.set_ylim(lo - pad, hi + pad)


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


def _components(ax: plt.Axes, trajectories: Mapping[str, Trajectory], field: str, symbol: str, ylabel: str) -> None:
    """The x, y, z components of a (n, 3) trajectory field, one colour per controller."""
    series = []
    for i, (name, tr) in enumerate(trajectories.items()):
        values = getattr(tr, field)
        for k, ls in enumerate(("-", "--", ":")):
            ax.plot(tr.t, values[:, k], color=_colour(name, i), ls=ls, lw=1.1, label=f"{name} {symbol.format('xyz'[k])}")
        series.append(values)
    _limits(ax, trajectories, series)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, ncol=2)


def _rates(ax: plt.Axes, trajectories: Mapping[str, Trajectory]) -> None:
    _components(ax, trajectories, "omega", "Omega_{}", "body rate Omega (rad/s)")


def _torques(ax: plt.Axes, trajectories: Mapping[str, Trajectory]) -> None:
    _components(ax, trajectories, "torque_applied", "U_{}(t - D)", "applied torque (N m)")


def plot_paper_figures(trajectories: Mapping[str, Trajectory], out_dir: str | Path, delay: float) -> list[Path]:
    """The paper's Figs. 1-3 (attitude, angular velocity, control input) with all controllers."""
    out_dir = Path(out_dir)
    paths = []
    specs = [
        ("fig1_attitude.png", "Fig. 1: attitude", None),
        ("fig2_angular_velocity.png", "Fig. 2: angular velocity stabilisation", _rates),
        ("fig3_control_input.png", "Fig. 3: control input", _torques),
    ]
    for fname, title, draw in specs:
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
        fig.suptitle(f"{title}, D = {delay:g} s", fontsize=10)
        path = out_dir / fname
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths

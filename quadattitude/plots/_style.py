"""Shared look of the figures: the Agg backend, controller colours, saving."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .._startup import gc_paused

with gc_paused():  # matplotlib's import builds ~1e5 long-lived objects (quadattitude._startup)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

__all__ = ["plt", "Figure", "save_figure", "warm_up"]

_COLOURS = {"lee": "tab:red", "predictor": "tab:blue", "predictor-omega": "tab:green", "pd": "tab:orange", "predictor-lag": "tab:purple"}


def _colour(name: str, i: int) -> str:
    return _COLOURS.get(name, f"C{i + 3}")


def save_figure(fig: Figure, path: str | Path, *, dpi: float = 120, **savefig_kw: Any) -> Path:
    """Write ``fig`` to ``path`` (a PNG unless its suffix says otherwise) and close it (free
    its pyplot slot); returns the path. The file appears whole or not at all.

    ``dpi`` and any other keyword go to :meth:`matplotlib.figure.Figure.savefig`. The closed
    Figure stays usable: it can be saved again, e.g. in another format.
    """
    from .._atomic import atomic_target

    path = Path(path)
    try:
        with atomic_target(path) as tmp:  # a figure is written whole or not at all
            fig.savefig(tmp, dpi=dpi, **{"format": path.suffix.lstrip(".") or "png", **savefig_kw})
    finally:
        plt.close(fig)
    return path


def warm_up() -> None:
    """Draw a throwaway figure with text, so fonts and the Agg canvas are loaded."""
    import io

    with gc_paused():  # the font cache and the Agg canvas: long-lived too
        fig, ax = plt.subplots(figsize=(1, 1))
        ax.text(0.5, 0.5, "0.0")
        fig.savefig(io.BytesIO(), format="png", dpi=20)
        plt.close(fig)

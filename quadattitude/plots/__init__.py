"""Figures: computation returns data, these functions draw it (matplotlib, Agg backend).

Every ``plot_*`` function takes a result object and returns the matplotlib
:class:`~matplotlib.figure.Figure` (:func:`plot_paper_figures`: a list of three). Saving is
separate: pass ``path`` (``out_dir`` for :func:`plot_paper_figures`) to write a PNG there,
which closes the figure, or call :func:`save_figure` yourself.

* ``trajectories``: :func:`plot_trajectories`, :func:`plot_paper_figures` (episodes);
* ``heatmaps``: :func:`plot_settling_heatmaps` (a sweep);
* ``scorecard``: :func:`plot_scorecard` (a bench score card);
* ``stability``: :func:`plot_growth_rates`, :func:`plot_stability_region`,
  :func:`plot_monte_carlo` (the results of :mod:`quadattitude.analysis`);
* ``video``: :func:`~quadattitude.plots.video.write_video` and the frames of the env's
  ``rgb_array`` mode (MuJoCo's renderer, no matplotlib);
* ``_style``: colours, :func:`save_figure`, :func:`warm_up`.

The names are loaded from their submodule on first use (PEP 562): importing
``quadattitude.plots.video`` does not load matplotlib.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ._style import save_figure, warm_up
    from .heatmaps import plot_settling_heatmaps
    from .scorecard import plot_scorecard
    from .stability import plot_growth_rates, plot_monte_carlo, plot_stability_region
    from .trajectories import plot_paper_figures, plot_trajectories

__all__ = [
    "plot_settling_heatmaps",
    "plot_scorecard",
    "plot_trajectories",
    "plot_paper_figures",
    "plot_growth_rates",
    "plot_stability_region",
    "plot_monte_carlo",
    "save_figure",
    "warm_up",
]

_WHERE: dict[str, str] = {
    **dict.fromkeys(("save_figure", "warm_up"), "._style"),
    "plot_settling_heatmaps": ".heatmaps",
    "plot_scorecard": ".scorecard",
    **dict.fromkeys(("plot_growth_rates", "plot_stability_region", "plot_monte_carlo"), ".stability"),
    **dict.fromkeys(("plot_paper_figures", "plot_trajectories"), ".trajectories"),
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name], __name__), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))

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
* ``_style``: colours, :func:`save_figure`, :func:`warm_up`.
"""

from __future__ import annotations

from ._style import _COLOURS, _colour, plt, save_figure, warm_up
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

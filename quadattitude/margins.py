"""Moved to :mod:`quadattitude.analysis.margins`; kept so old imports keep working."""

from .analysis.margins import crossover_frequency, lee_delay_margin

__all__ = ["lee_delay_margin", "crossover_frequency"]

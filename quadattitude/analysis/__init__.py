"""Stability analysis: Lee's delay margin simulated, predictor robustness maps, Monte Carlo.

Three questions behind the paper's qualitative claims ("Lee fails at 0.1 s", "robust to
inertia variations and delay mismatch", section 5 and 6), answered with numbers:

* :func:`critical_delay` (``critical``) / :func:`margin_table` (``lee_margins``): the delay at which
  Lee's small-angle response stops decaying on the MuJoCo plant, next to the analytic
  margin of the linearised loop (:func:`~quadattitude.lee_delay_margin`, ``margins``).
* :func:`inertia_scale_map` / :func:`delay_mismatch_map` (``robustness``): at each
  delay D, the range of inertia scale (plant / model) and of delay mismatch D_hat / D in
  which an episode from the paper's initial condition still converges.
* :func:`monte_carlo` (``montecarlo``): fraction converged (Wilson interval,
  ``stats``) and settling-time distribution (median with an order-statistic interval,
  quartiles) over random initial conditions.
* ``ceiling()`` (``ceiling``): the success rate of the perfect-knowledge reference in
  a scenario at a delay, what no causal controller can beat; the score card shows it beside the
  entries and every named scenario's band is passable by it.

Computation returns frozen dataclasses with ``markdown()`` and ``as_dict()``; the
``plot_*`` functions (``quadattitude.plots.stability``) draw them and return the Figure.
Everything runs many episodes per :func:`quadattitude.run_batch` call: the
searches (``_search``) evaluate a whole grid of candidate values per pass ("batched
bisection"), judged by :func:`envelope_growth_rate` (``envelope``) for the critical
delay.

The ``margin`` command is ``quadattitude.cli.margin``.

Importing this package is cheap: the names below are loaded from their submodule on first
use (PEP 562), so neither the simulator nor matplotlib is imported until needed, and
``quadattitude`` itself, which imports :func:`~quadattitude.lee_delay_margin`, loads only ``margins``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .margins import crossover_frequency, lee_delay_margin

if TYPE_CHECKING:
    from ._common import AXIS_NAMES, ProgressCallback
    from .critical import (
        CRITICAL_AMPLITUDE_DEG,
        CRITICAL_PERIODS,
        POINTS_PER_PASS,
        CriticalDelay,
        critical_delay,
        critical_delays,
    )
    from .lee_margins import MarginTable, margin_table
    from .envelope import PEAK_CAP, PEAK_FLOOR, SKIP_PERIODS, envelope_growth_rate
    from .montecarlo import MonteCarloCell, MonteCarloResult, monte_carlo
    from .robustness import (
        MISMATCH_RANGE,
        SCALE_RANGE,
        SCALE_REL_TOL,
        Bound,
        RobustnessCell,
        RobustnessMap,
        delay_mismatch_map,
        inertia_scale_map,
    )
    from ..stats import median_interval, wilson_interval
    from ..sim.ceiling import Ceiling, ceiling, ceilings

__all__ = [
    "Ceiling",
    "ceiling",
    "ceilings",
    "AXIS_NAMES",
    "CriticalDelay",
    "MarginTable",
    "Bound",
    "RobustnessCell",
    "RobustnessMap",
    "MonteCarloCell",
    "MonteCarloResult",
    "envelope_growth_rate",
    "critical_delay",
    "critical_delays",
    "margin_table",
    "inertia_scale_map",
    "delay_mismatch_map",
    "monte_carlo",
    "wilson_interval",
    "median_interval",
]

#: Where each lazily loaded name lives (module relative to this package). Besides
#: __all__, the constants, ProgressCallback and (imported above) lee_delay_margin and
#: crossover_frequency are importable from here.
_WHERE: dict[str, str] = {
    **dict.fromkeys(("AXIS_NAMES", "ProgressCallback"), "._common"),
    **dict.fromkeys(
        ("CRITICAL_AMPLITUDE_DEG", "CRITICAL_PERIODS", "POINTS_PER_PASS", "CriticalDelay", "critical_delay", "critical_delays"),
        ".critical",
    ),
    **dict.fromkeys(("MarginTable", "margin_table"), ".lee_margins"),
    **dict.fromkeys(("PEAK_CAP", "PEAK_FLOOR", "SKIP_PERIODS", "envelope_growth_rate"), ".envelope"),
    **dict.fromkeys(("MonteCarloCell", "MonteCarloResult", "monte_carlo"), ".montecarlo"),
    **dict.fromkeys(
        ("MISMATCH_RANGE", "SCALE_RANGE", "SCALE_REL_TOL", "Bound", "RobustnessCell", "RobustnessMap",
         "delay_mismatch_map", "inertia_scale_map"),
        ".robustness",
    ),
    **dict.fromkeys(("median_interval", "wilson_interval"), "..stats"),
    **dict.fromkeys(("Ceiling", "ceiling", "ceilings"), "..sim.ceiling"),
    # the figures need matplotlib
}
_SUBMODULES = ("_common", "_search", "checks", "critical", "lee_margins", "envelope", "margins", "montecarlo", "robustness")


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name], __name__), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE) | set(_SUBMODULES))

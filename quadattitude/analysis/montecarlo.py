"""Monte Carlo over random initial conditions: fraction converged and settling times."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .. import _validate
from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R, controller_spec
from ..sim.initial import initial_conditions
from ..model import CONTROL_DT, STANDARD_DELAYS
from ..runner import Executor
from . import checks
from ._common import ProgressCallback, _gain_pair, _plain
from ..plant.scenario import Scenario
from ..plant.scenario import scenario as as_scenario
from .robustness import _converged, _options
from ..stats import median_interval, wilson_interval

__all__ = ["MonteCarloCell", "MonteCarloResult", "monte_carlo"]


@dataclass(frozen=True)
class MonteCarloCell:
    """Outcome over N initial conditions of one controller at one delay D (s).

    Settling statistics are over the converged episodes only (None when none converged).
    """

    controller: str
    delay_s: float
    n: int
    n_converged: int
    n_diverged: int
    fraction_converged: float
    fraction_ci: tuple[float, float]
    settling_times_s: tuple[float, ...] = field(repr=False)
    settling_median_s: float | None
    settling_median_ci_s: tuple[float, float] | None
    settling_median_ci_coverage: float | None
    settling_quartiles_s: tuple[float, float] | None


@dataclass(frozen=True)
class MonteCarloResult:
    """Monte Carlo over random initial conditions (:func:`quadattitude.sim.initial.initial_conditions`)."""

    cells: tuple[MonteCarloCell, ...]
    n_initial: int
    seed: int
    horizon_s: float
    confidence: float
    k_R: float
    k_Omega: float
    inertia_scale: float

    def cell(self, controller: str, delay_s: float) -> MonteCarloCell:
        for c in self.cells:
            if c.controller == controller and abs(c.delay_s - delay_s) < 1e-12:
                return c
        raise KeyError(f"no cell for {controller!r} at D = {delay_s:g} s")

    def markdown(self) -> str:
        pct = f"{100 * self.confidence:g} %"
        lines = [
            f"| controller | D (s) | converged | fraction [{pct} Wilson] | median settling (s) [{pct} order-stat.] | quartiles (s) | diverged |",
            "|---|---|---|---|---|---|---|",
        ]
        for c in self.cells:
            frac = f"{c.fraction_converged:.2f} [{c.fraction_ci[0]:.2f}, {c.fraction_ci[1]:.2f}]"
            if c.settling_median_s is None:
                med, q = "-", "-"
            else:
                assert c.settling_median_ci_s is not None and c.settling_quartiles_s is not None
                med = f"{c.settling_median_s:.2f} [{c.settling_median_ci_s[0]:.2f}, {c.settling_median_ci_s[1]:.2f}]"
                if c.settling_median_ci_coverage is not None and c.settling_median_ci_coverage < self.confidence:
                    med += f" (coverage {100 * c.settling_median_ci_coverage:.0f} %)"
                q = f"{c.settling_quartiles_s[0]:.2f}, {c.settling_quartiles_s[1]:.2f}"
            lines.append(f"| {c.controller} | {c.delay_s:g} | {c.n_converged}/{c.n} | {frac} | {med} | {q} | {c.n_diverged} |")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return _plain(asdict(self))


def monte_carlo(
    controllers: Sequence[str] = ("predictor", "predictor-omega", "lee"),
    delays_s: Sequence[float] = STANDARD_DELAYS,
    n_initial: int = 50,
    seed: int = 0,
    *,
    horizon_s: float = 10.0,
    confidence: float = 0.95,
    k_R: float = DEFAULT_K_R,
    k_Omega: float = DEFAULT_K_OMEGA,
    inertia_scale: float = 1.0,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
    controller_options: Mapping[str, Mapping[str, Any]] | None = None,
    scenario: str | Scenario = "paper",
    executor: Executor | None = None,
) -> MonteCarloResult:
    """Fraction converged and settling-time distribution over random initial conditions.

    ``n_initial`` initial states from ``initial_conditions("random", n_initial, seed)``
    (attitude uniform on SO(3), ``|Omega(0)|`` uniform in the 1 rad/s ball), the same for
    every cell (controller x delay); D_hat = D, plant inertia ``inertia_scale`` x the
    paper's. Per cell: the Wilson interval of the fraction converged and, over the
    converged episodes, the median settling time with its order-statistic interval and the
    quartiles (settling as in :mod:`quadattitude.sim.metrics`). ``executor``
    (``quadattitude.runner.episode_executor``) runs the episodes on worker
    processes or Ray; the result does not depend on it.
    """
    names = checks.controller_names(controllers)
    delays = checks.delay_grid(delays_s, control_dt)
    _validate.positive_int(n_initial, "n_initial")
    _validate.integer(seed, "seed")
    k_R, k_Omega = _gain_pair((k_R, k_Omega), "(k_R, k_Omega)")
    conf = _validate.confidence(confidence)
    scale = _validate.gain(inertia_scale, "inertia_scale")
    horizon = checks.horizon(horizon_s, control_dt)
    options = _options(names, controller_options)
    scenario = as_scenario(scenario)
    ics = initial_conditions("random", int(n_initial), int(seed))
    R0 = np.array([r for _, r, _ in ics])
    w0 = np.array([w for _, _, w in ics])
    eps = []
    for name in names:
        model = controller_spec(name).compensates_delay
        for d in delays:
            n_d = _validate.delay_steps(d, control_dt)
            eps += [(name, n_d, scale, n_d if model else None)] * len(ics)
    reps = len(eps) // len(ics)
    if progress is not None:
        progress(0.0)
    metrics = _converged(
        eps, k_R, k_Omega, horizon, control_dt, np.tile(R0, (reps, 1, 1)), np.tile(w0, (reps, 1)), options, scenario, int(seed),
        seed_ids=[i % len(ics) for i in range(len(eps))], executor=executor,
        done=None if progress is None else (lambda n, total: progress(n / total)),
    )
    cells = []
    for c in range(reps):
        ms = metrics[c * len(ics) : (c + 1) * len(ics)]
        name, n_d = eps[c * len(ics)][0], eps[c * len(ics)][1]
        times = tuple(float(m.settling_time) for m in ms if m.converged)
        k_conv = len(times)
        lo, hi = wilson_interval(k_conv, len(ms), conf)
        med = ci = cov = quart = None
        if times:
            med = float(np.median(times))
            a, b, cov = median_interval(times, conf)
            ci = (a, b)
            q1, q3 = np.quantile(times, [0.25, 0.75])
            quart = (float(q1), float(q3))
        cells.append(MonteCarloCell(
            name, round(n_d * control_dt, 12), len(ms), k_conv, sum(m.diverged for m in ms), k_conv / len(ms),
            (lo, hi), times, med, ci, cov, quart,
        ))
    return MonteCarloResult(tuple(cells), int(n_initial), int(seed), horizon, conf, k_R, k_Omega, scale)

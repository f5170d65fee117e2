"""Robustness maps: the inertia scale and delay mismatch each controller tolerates per D."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _validate
from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R, controller_spec
from ..model import CONTROL_DT, PAPER_INERTIA, PAPER_OMEGA0, PAPER_R0, STANDARD_DELAYS
from ..plant import SCENARIOS, Scenario
from ..plant.scenario import scenario as as_scenario
from ..runner import Episode, Executor, run_episodes
from . import checks
from ._common import ProgressCallback, _check_points, _gain_pair, _plain
from ._search import _Side, _search

__all__ = ["Bound", "RobustnessCell", "RobustnessMap", "inertia_scale_map", "delay_mismatch_map"]

#: Default search ranges of the robustness maps.
SCALE_RANGE: tuple[float, float] = (0.1, 10.0)
MISMATCH_RANGE: tuple[float, float] = (0.0, 5.0)
#: Relative resolution of the inertia-scale bounds: the bracket s_fail / s_ok is < 1 + this.
SCALE_REL_TOL: float = 0.01


@dataclass(frozen=True)
class Bound:
    """One side of a tolerated interval, resolved by simulated episodes.

    ``tolerated`` is the last value that converged on the way out from the nominal, and
    ``failing`` the first that did not (None: none failed up to ``tolerated``, which is then
    the edge of the search range). Both are in the map's unit (scale or D_hat / D).
    """

    tolerated: float
    failing: float | None

    @property
    def at_range_edge(self) -> bool:
        return self.failing is None


@dataclass(frozen=True)
class RobustnessCell:
    """The tolerated interval of one controller at one delay D (s).

    ``lower`` / ``upper`` are None when the nominal episode (scale 1, D_hat = D) itself
    fails to converge.
    """

    controller: str
    delay_s: float
    nominal_converged: bool
    lower: Bound | None
    upper: Bound | None


@dataclass(frozen=True)
class RobustnessMap:
    """Stability region of controllers over delay D and inertia scale or delay mismatch.

    ``kind`` is ``"inertia_scale"`` (plant inertia = scale x the controller's model inertia,
    the paper's; uniform over the axes) or ``"delay_mismatch"`` (D_hat / D, D_hat on the
    1 ms grid). An episode starts at the paper's initial condition (section 5) and counts
    as converging when :mod:`quadattitude.sim.metrics` says ``converged`` at ``horizon_s``
    (theta < 1 deg and ``|Omega|`` < 0.01 rad/s from the settling time to the end).
    """

    kind: str
    cells: tuple[RobustnessCell, ...]
    search_range: tuple[float, float]
    resolution: str
    horizon_s: float
    k_R: float
    k_Omega: float
    control_dt: float

    @property
    def controllers(self) -> list[str]:
        out: list[str] = []
        for c in self.cells:
            if c.controller not in out:
                out.append(c.controller)
        return out

    def cell(self, controller: str, delay_s: float) -> RobustnessCell:
        for c in self.cells:
            if c.controller == controller and abs(c.delay_s - delay_s) < 1e-12:
                return c
        raise KeyError(f"no cell for {controller!r} at D = {delay_s:g} s")

    def episode(self, controller: str, delay_s: float, value: float) -> dict[str, Any]:
        """Keyword arguments of :func:`quadattitude.simulate` for the episode at ``value``."""
        kw: dict[str, Any] = {"controller": controller, "delay": delay_s, "horizon": self.horizon_s, "k_R": self.k_R, "k_Omega": self.k_Omega}
        if self.kind == "inertia_scale":
            kw["inertia"] = value * PAPER_INERTIA
        else:
            kw["delay_model"] = round(round(value * delay_s / self.control_dt) * self.control_dt, 12)
        return kw

    def markdown(self) -> str:
        what = "inertia scale (plant / model)" if self.kind == "inertia_scale" else "delay mismatch D_hat / D"
        lo, hi = self.search_range
        lines = [
            f"| controller | D (s) | tolerated {what} | lower bound fails at | upper bound fails at |",
            "|---|---|---|---|---|",
        ]
        for c in self.cells:
            if not c.nominal_converged or c.lower is None or c.upper is None:
                lines.append(f"| {c.controller} | {c.delay_s:g} | none: the nominal episode does not converge | - | - |")
                continue
            lo_f = f"{c.lower.failing:.4g}" if c.lower.failing is not None else f"none down to {lo:g}"
            hi_f = f"{c.upper.failing:.4g}" if c.upper.failing is not None else f"none up to {hi:g}"
            lines.append(f"| {c.controller} | {c.delay_s:g} | {c.lower.tolerated:.4g} - {c.upper.tolerated:.4g} | {lo_f} | {hi_f} |")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return _plain(asdict(self))


@dataclass
class _Cell:
    controller: str
    delay_steps: int
    results: dict[float, bool] = field(default_factory=dict)


def _converged(
    episodes: Sequence[tuple[str, int, float, int | None]],
    k_R: float,
    k_Omega: float,
    horizon_s: float,
    control_dt: float,
    R0: NDArray[np.float64] | None = None,
    omega0: NDArray[np.float64] | None = None,
    controller_options: Mapping[str, Mapping[str, Any]] | None = None,
    scenario: Scenario | None = None,
    seed: int = 0,
    seed_ids: Sequence[int] | None = None,
    executor: Executor | None = None,
    done: Callable[[int, int], None] | None = None,
) -> list[Any]:
    """Metrics of episodes (controller, D steps, inertia scale, D_hat steps or None).

    The runner's lockstep batches (one controller object per name with per-row D_hat), in
    this process or on ``executor`` (:func:`~quadattitude.runner.run_episodes`); R0 /
    omega0 per episode or the paper's.
    Random effects: ``episode_seed(seed, id)``, id = the initial condition's index (one
    stream per start, the same in every cell whatever else shares the run).
    """
    w = SCENARIOS["paper"] if scenario is None else scenario
    names = sorted({e[0] for e in episodes})
    options = {n: {k: v for k, v in (("k_R", k_R), ("k_Omega", k_Omega)) if controller_spec(n).has_option(k)} for n in names}
    for n, opts in (controller_options or {}).items():
        if n in options:
            options[n].update(opts)
    eps = [
        Episode(
            k, e[0], e[1] * control_dt, None if e[3] is None else e[3] * control_dt, (float(e[2]),) * 3,
            PAPER_R0 if R0 is None else R0[k], PAPER_OMEGA0 if omega0 is None else omega0[k], 0 if seed_ids is None else seed_ids[k],
            scenario=w.name,
        )
        for k, e in enumerate(episodes)
    ]
    out = run_episodes(eps, w, horizon_s, seed, options, control_dt=control_dt, executor=executor, done=done)
    return [out[k] for k in range(len(episodes))]


def _robustness(
    kind: str,
    controllers: Sequence[str],
    delays_s: Sequence[float],
    search_range: tuple[float, float],
    rel_tol: float,
    horizon_s: float,
    k_R: float,
    k_Omega: float,
    points_per_pass: int,
    control_dt: float,
    progress: ProgressCallback | None,
    controller_options: Mapping[str, Mapping[str, Any]] | None = None,
    scenario: Scenario | None = None,
    executor: Executor | None = None,
) -> RobustnessMap:
    dt = control_dt
    cells = [_Cell(c, _validate.delay_steps(d, dt)) for c in controllers for d in delays_s]
    compensates = {c: controller_spec(c).compensates_delay for c in controllers}

    def episode(cell: _Cell, x: float) -> tuple[str, int, float, int | None]:
        if kind == "inertia_scale":
            # the scale exactly as reported (4 significant digits), so a re-run reproduces it
            scale = float(f"{math.exp(x):.4g}")
            return (cell.controller, cell.delay_steps, scale, cell.delay_steps if compensates[cell.controller] else None)
        return (cell.controller, cell.delay_steps, 1.0, int(x))

    nominal = 0.0 if kind == "inertia_scale" else None
    noms = [nominal if nominal is not None else float(c.delay_steps) for c in cells]
    if progress is not None:
        progress(0.0)
    first = _converged([episode(c, x) for c, x in zip(cells, noms)], k_R, k_Omega, horizon_s, dt, controller_options=controller_options, scenario=scenario,
                       executor=executor)
    sides: list[_Side] = []
    for ci, (c, x, m) in enumerate(zip(cells, noms, first)):
        c.results[x] = m.converged
        if not m.converged:
            continue
        if kind == "inertia_scale":
            edges, tol, integer = (math.log(search_range[0]), math.log(search_range[1])), math.log1p(rel_tol), False
        else:
            edges = (float(round(search_range[0] * c.delay_steps)), float(math.floor(search_range[1] * c.delay_steps + 1e-9)))
            tol, integer = 1.0, True
        for e in edges:
            if e != x:
                sides.append(_Side(key=ci, good=x, edge=e, tol=tol, integer=integer))

    def judge(points: list[tuple[Any, float]]) -> list[bool]:
        ms = _converged([episode(cells[ci], x) for ci, x in points], k_R, k_Omega, horizon_s, dt, controller_options=controller_options, scenario=scenario,
                        executor=executor)
        for (ci, x), m in zip(points, ms):
            cells[ci].results[x] = m.converged
        return [m.converged for m in ms]

    sub = None if progress is None else (lambda f: progress(0.05 + 0.95 * f))
    _search(sides, judge, points_per_pass, sub)

    def value(c: _Cell, x: float) -> float:
        if kind == "inertia_scale":
            return float(f"{math.exp(x):.4g}")
        return round(x / c.delay_steps, 12)

    out_cells = []
    for ci, (c, x) in enumerate(zip(cells, noms)):
        bounds: list[Bound | None] = [None, None]
        if c.results[x]:
            mine = [s for s in sides if s.key == ci]
            for s in mine:
                b = Bound(value(c, s.good), None if s.bad is None else value(c, s.bad))
                bounds[0 if s.edge < x else 1] = b
            for k in (0, 1):
                if bounds[k] is None:  # the nominal is the range edge
                    bounds[k] = Bound(value(c, x), None)
        out_cells.append(RobustnessCell(c.controller, round(c.delay_steps * dt, 12), c.results[x], bounds[0], bounds[1]))
    if kind == "inertia_scale":
        res = f"bracket failing / tolerated < 1 + {rel_tol:g} (scales to 4 significant digits)"
    else:
        res = f"D_hat on the {dt * 1e3:g} ms grid: tolerated and failing D_hat differ by one period"
    return RobustnessMap(kind, tuple(out_cells), (float(search_range[0]), float(search_range[1])), res, horizon_s, k_R, k_Omega, dt)


def inertia_scale_map(
    controllers: Sequence[str] = ("predictor", "predictor-omega", "lee"),
    delays_s: Sequence[float] = STANDARD_DELAYS,
    *,
    scale_range: tuple[float, float] = SCALE_RANGE,
    rel_tol: float = SCALE_REL_TOL,
    horizon_s: float = 10.0,
    k_R: float = DEFAULT_K_R,
    k_Omega: float = DEFAULT_K_OMEGA,
    points_per_pass: int = 8,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
    controller_options: Mapping[str, Mapping[str, Any]] | None = None,
    scenario: str | Scenario = "paper",
    executor: Executor | None = None,
) -> RobustnessMap:
    """At each delay D, the interval of inertia scale around 1 that each controller tolerates.

    The plant's principal moments are ``scale * PAPER_INERTIA`` (uniform scale), the
    controllers' model inertia I_hat the paper's, D_hat = D. From the nominal scale 1 the
    search goes down to ``scale_range[0]`` and up to ``scale_range[1]`` (default 0.1 and
    10) in log scale, ``points_per_pass`` scales per side and pass, all cells in one
    run_batch per pass, keeping the first sub-interval where the paper's episode stops
    converging within ``horizon_s``; it stops when failing / tolerated < 1 + ``rel_tol``.
    If no scale in range fails, the bound is the range edge (``Bound.failing`` None).
    ``executor`` (``quadattitude.runner.episode_executor``) runs each pass's
    episodes on worker processes or Ray; the map does not depend on it.
    """
    names = checks.controller_names(controllers)
    delays = checks.delay_grid(delays_s, control_dt)
    k_R, k_Omega = _gain_pair((k_R, k_Omega), "(k_R, k_Omega)")
    lo, hi = checks.scale_range(scale_range)
    tol = _validate.gain(rel_tol, "rel_tol")
    _check_points(points_per_pass)
    return _robustness("inertia_scale", names, delays, (lo, hi), tol, checks.horizon(horizon_s, control_dt), k_R, k_Omega, int(points_per_pass), control_dt, progress, _options(names, controller_options), as_scenario(scenario), executor)


def delay_mismatch_map(
    controllers: Sequence[str] = ("predictor", "predictor-omega"),
    delays_s: Sequence[float] = STANDARD_DELAYS,
    *,
    mismatch_range: tuple[float, float] = MISMATCH_RANGE,
    horizon_s: float = 10.0,
    k_R: float = DEFAULT_K_R,
    k_Omega: float = DEFAULT_K_OMEGA,
    points_per_pass: int = 8,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
    controller_options: Mapping[str, Mapping[str, Any]] | None = None,
    scenario: str | Scenario = "paper",
    executor: Executor | None = None,
) -> RobustnessMap:
    """At each delay D, the interval of delay mismatch D_hat / D each predictor tolerates.

    D_hat is a whole number of control periods (the predictor integrates eq. 10 over
    D_hat / dt steps), so the search runs over D_hat = 0, 1 ms, 2 ms, ... from D_hat = D
    down to ``mismatch_range[0] * D`` and up to ``mismatch_range[1] * D`` (default 0 and
    5 D, rounded down to the grid), and the tolerated and failing values differ by one
    period (1 ms / D in ratio). The plant has the paper's inertia. Only controllers with a
    model delay (``delay_model``) qualify: Lee has none. ``executor`` as for
    :func:`inertia_scale_map`.
    """
    names = checks.controller_names(controllers)
    for n in names:
        if not controller_spec(n).compensates_delay:
            raise ValueError(f"controller {n!r} has no model delay D_hat, so no delay mismatch; use a predictor")
    delays = checks.delay_grid(delays_s, control_dt, positive=True)
    k_R, k_Omega = _gain_pair((k_R, k_Omega), "(k_R, k_Omega)")
    lo, hi = checks.mismatch_range(mismatch_range)
    _check_points(points_per_pass)
    return _robustness("delay_mismatch", names, delays, (lo, hi), 0.0, checks.horizon(horizon_s, control_dt), k_R, k_Omega, int(points_per_pass), control_dt, progress, _options(names, controller_options), as_scenario(scenario), executor)


def _options(names: Sequence[str], controller_options: Mapping[str, Mapping[str, Any]] | None) -> dict[str, dict[str, Any]]:
    """``controller_options`` checked against each controller's declared options (``--set``)."""
    out: dict[str, dict[str, Any]] = {}
    for name, opts in (controller_options or {}).items():
        if name not in names:
            raise ValueError(f"controller_options names {name!r}, which is not among the controllers ({', '.join(names)})")
        resolved = controller_spec(name).resolve(opts)
        if "delay_model" in resolved:
            raise ValueError(f"{name}.delay_model is set per episode by the analysis; it cannot be given")
        out[name] = resolved
    return out

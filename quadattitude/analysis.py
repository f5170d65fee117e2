"""Stability analysis: Lee's delay margin simulated, predictor robustness maps, Monte Carlo.

Three questions behind the paper's qualitative claims ("Lee fails at 0.1 s", "robust to
inertia variations and delay mismatch", section 5 and 6), answered with numbers:

* :func:`critical_delay` / :func:`margin_table`: the delay at which Lee's small-angle
  response stops decaying on the MuJoCo plant, next to the analytic margin of the
  linearised loop (:func:`quadattitude.margins.lee_delay_margin`).
* :func:`inertia_scale_map` / :func:`delay_mismatch_map`: at each delay D, the range of
  inertia scale (plant / model) and of delay mismatch D_hat / D in which an episode from the
  paper's initial condition still converges.
* :func:`monte_carlo`: fraction converged (Wilson interval) and settling-time distribution
  (median with an order-statistic interval, quartiles) over random initial conditions.

Computation returns frozen dataclasses with ``markdown()`` and ``as_dict()``; the
``plot_*`` functions draw them (matplotlib, Agg, via :mod:`quadattitude.plots`).
Everything runs many episodes per :func:`quadattitude.simulator.run_batch` call: the
searches evaluate a whole grid of candidate values per pass ("batched bisection").

The ``margin`` command is :func:`add_margin_parser` and :func:`cmd_margin`.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate
from .controllers import (
    DEFAULT_K_OMEGA,
    DEFAULT_K_R,
    Controller,
    Lee,
    available_controllers,
    make_controller,
    uses_delay_model,
)
from .grid import parse_gain_pair
from .margins import crossover_frequency, lee_delay_margin
from .model import CONTROL_DT, PAPER_INERTIA, PAPER_OMEGA0, PAPER_R0
from .simulator import horizon_steps, run_batch
from .so3 import exp_so3

__all__ = [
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
    "plot_growth_rates",
    "plot_stability_region",
    "plot_monte_carlo",
    "parse_gain_pair",
    "add_margin_parser",
    "cmd_margin",
]

AXIS_NAMES: tuple[str, str, str] = ("x", "y", "z")

#: Initial rotation (deg) about one body axis for the critical-delay experiment: small
#: enough that e_R = sin(theta) is linear to 0.13 %, large enough to stay far above noise.
CRITICAL_AMPLITUDE_DEG: float = 5.0
#: Record length of a critical-delay episode, in crossover periods 2 pi / w_c.
CRITICAL_PERIODS: float = 16.0
#: Envelope windows (periods) skipped at the start: the fast modes' transient.
SKIP_PERIODS: int = 2
#: Peaks of |e_R| above this (rad, about 14 deg) are no longer small-angle: the envelope
#: fit stops at the first sample beyond it.
PEAK_CAP: float = 0.25
#: Peaks below this (rad) are numerical noise, not response: left out of the fit.
PEAK_FLOOR: float = 1e-12
#: Candidate values evaluated per search and per pass (one run_batch call per pass).
POINTS_PER_PASS: int = 12
#: Default search ranges of the robustness maps.
SCALE_RANGE: tuple[float, float] = (0.1, 10.0)
MISMATCH_RANGE: tuple[float, float] = (0.0, 5.0)
#: Relative resolution of the inertia-scale bounds: the bracket s_fail / s_ok is < 1 + this.
SCALE_REL_TOL: float = 0.01
#: Episodes per run_batch call at most (memory: 3 doubles per episode and sample).
MAX_BATCH: int = 256
#: Default delays of the robustness maps and the Monte Carlo (the sweep's standard grid).
DEFAULT_DELAYS: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3)

ProgressCallback = Callable[[float], None]
"""Called with the estimated fraction of the work done, in [0, 1]."""


# --------------------------------------------------------------------------- validation


def _gain_pair(pair: Sequence[float], where: str = "gain pair") -> tuple[float, float]:
    try:
        k_R, k_O = pair
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be (k_R, k_Omega), got {pair!r}") from None
    return _validate.gain(k_R, f"k_R of {where}"), _validate.gain(k_O, f"k_Omega of {where}")


def _axis(axis: object) -> int:
    if isinstance(axis, str) and axis.lower() in AXIS_NAMES:
        return AXIS_NAMES.index(axis.lower())
    if isinstance(axis, (int, np.integer)) and not isinstance(axis, bool) and 0 <= int(axis) <= 2:
        return int(axis)
    raise ValueError(f"axis must be 0, 1, 2 or 'x', 'y', 'z', got {axis!r}")


def _amplitude(amplitude_deg: object) -> float:
    a = _validate.gain(amplitude_deg, "amplitude_deg")
    if a > 10.0:
        raise ValueError(f"amplitude_deg must be a small angle in (0, 10] deg for the linearised margin, got {a:g}")
    return a


def _delays(delays_s: Iterable[float], control_dt: float, name: str = "delays_s", positive: bool = False) -> tuple[float, ...]:
    values = list(delays_s)
    if not values:
        raise ValueError(f"{name} is empty")
    steps = [_validate.delay_steps(d, control_dt, f"{name} value") for d in values]
    if positive and min(steps) == 0:
        raise ValueError(f"{name} must be > 0 s for a delay mismatch D_hat / D, got 0")
    if len(set(steps)) != len(steps):
        raise ValueError(f"{name} has repeated values: {values}")
    return tuple(round(n * control_dt, 12) for n in sorted(steps))


def _controllers(names: Iterable[str]) -> tuple[str, ...]:
    out = tuple(str(n).strip() for n in names)
    if not out or not all(out):
        raise ValueError("controllers must be a non-empty list of registered names")
    if len(set(out)) != len(out):
        raise ValueError(f"controllers has repeated names: {', '.join(out)}")
    for n in out:
        if n not in available_controllers():
            raise ValueError(f"unknown controller {n!r}; registered: {', '.join(available_controllers())}")
    return out


def _horizon(horizon_s: object, control_dt: float) -> float:
    horizon_steps(horizon_s, control_dt)  # type: ignore[arg-type]
    return float(horizon_s)  # type: ignore[arg-type]


# ------------------------------------------------------------------ envelope growth rate


def _moving_average(x: NDArray[np.float64], w: int) -> NDArray[np.float64]:
    """Centred mean over w samples; sample i of the output is centred on x[i + w // 2]."""
    c = np.concatenate(([0.0], np.cumsum(x)))
    return (c[w:] - c[:-w]) / w


def _envelope(
    signal: ArrayLike, control_dt: float, period_s: float, skip_periods: int = SKIP_PERIODS
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """(window centre times s, peak |oscillation| per window, reached the cap)."""
    x = np.asarray(signal, dtype=float)
    over = np.flatnonzero(~np.isfinite(x) | (np.abs(x) > PEAK_CAP))
    capped = bool(over.size)
    if capped:
        x = x[: over[0]]
    w = max(2, round(period_s / control_dt))
    t0 = 0.0
    # Two centred moving averages over one period remove the non-oscillatory part (the slow
    # real root of an overdamped loop dominates a finite record and would bias the margin
    # high by ~2 ms) and leave the oscillation whose growth decides stability.
    for _ in range(2):
        if len(x) < w:
            return np.empty(0), np.empty(0), capped
        x = x[w // 2 : w // 2 + len(x) - w + 1] - _moving_average(x, w)
        t0 += (w // 2) * control_dt
    nw = len(x) // w
    peaks = np.abs(x[: nw * w]).reshape(nw, w).max(axis=1) if nw else np.empty(0)
    centres = t0 + (np.arange(nw) + 0.5) * w * control_dt
    keep = (np.arange(nw) >= skip_periods) & (peaks > PEAK_FLOOR)
    return centres[keep].astype(float), peaks[keep].astype(float), capped


def envelope_growth_rate(
    signal: ArrayLike,
    control_dt: float,
    period_s: float,
    *,
    skip_periods: int = SKIP_PERIODS,
    late_half: bool = False,
) -> float:
    """Exponential growth rate (1/s) of the envelope of an oscillating response.

    The signal (one sample per ``control_dt``; here e_R about one body axis, eq. 2) is
    stopped at the first sample above ``PEAK_CAP`` (0.25 rad: beyond small angles),
    detrended by two centred moving averages over ``period_s`` (the loop's crossover period
    2 pi / w_c), cut into consecutive windows of one period, and the peak of each window
    after the first ``skip_periods`` is taken. The rate is the least-squares slope of
    log(peak) against window centre time: < 0 decays, > 0 grows. ``late_half`` fits only
    the later half of the windows (used to bound the estimate's sensitivity).

    Returns ``+inf`` when fewer than two windows are usable because the response left
    small angles, ``-inf`` when it decayed into numerical noise (peaks < 1e-12 rad).
    """
    t, peaks, capped = _envelope(signal, control_dt, period_s, skip_periods)
    if late_half and len(t) >= 4:
        t, peaks = t[len(t) // 2 :], peaks[len(t) // 2 :]
    if len(t) < 2:
        return math.inf if capped else -math.inf
    slope = np.polyfit(t, np.log(peaks), 1)[0]
    return float(slope)


class _ErrorProbe:
    """Wraps a controller and records the e_R it sees at every control step (eq. 2)."""

    def __init__(self, inner: Controller, n_samples: int) -> None:
        self.inner = inner
        self.n_samples = n_samples
        self.e_R: NDArray[np.float64] | None = None
        self._k = 0

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        self.inner.reset(torque_history)
        self.e_R = None
        self._k = 0

    def __call__(self, R: NDArray[np.float64], omega_body: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.e_R is None:
            self.e_R = np.full((self.n_samples, len(R), 3), np.nan)
        # e_R = vee(R - R^T) / 2
        self.e_R[self._k, :, 0] = 0.5 * (R[:, 2, 1] - R[:, 1, 2])
        self.e_R[self._k, :, 1] = 0.5 * (R[:, 0, 2] - R[:, 2, 0])
        self.e_R[self._k, :, 2] = 0.5 * (R[:, 1, 0] - R[:, 0, 1])
        self._k += 1
        return self.inner(R, omega_body)


# ----------------------------------------------------------- batched section search


@dataclass
class _Side:
    """One monotone search from a good value towards a range edge.

    Coordinates are search coordinates (delay steps, D_hat steps, log scale). ``good`` is
    the last value judged good, ``bad`` the first judged bad beyond it (None: none yet).
    """

    key: Any
    good: float
    edge: float
    tol: float
    integer: bool
    bad: float | None = None
    done: bool = False

    def snap(self, x: float) -> float:
        if self.integer:
            return float(round(x))
        return math.log(float(f"{math.exp(x):.4g}"))

    def candidates(self, m: int) -> list[float]:
        if self.done:
            return []
        if self.bad is not None and abs(self.bad - self.good) <= self.tol + 1e-12:
            self.done = True
            return []
        if self.bad is None:
            raw = np.linspace(self.good, self.edge, m + 1)[1:]
        else:
            raw = np.linspace(self.good, self.bad, m + 2)[1:-1]
        seen = {self.good, self.bad}
        out = []
        for x in raw:
            s = self.snap(float(x))
            if s not in seen and (s - self.good) * (self.edge - self.good) > 0:
                seen.add(s)
                out.append(s)
        if not out:
            self.done = True
        return out

    def update(self, results: dict[float, bool]) -> None:
        """Narrow the bracket with the judged points (value -> good)."""
        direction = 1.0 if self.edge >= self.good else -1.0
        for x in sorted(results, key=lambda v: direction * (v - self.good)):
            if self.bad is not None and direction * (x - self.bad) >= 0:
                break
            if results[x]:
                self.good = x
            else:
                self.bad = x
                break
        if self.bad is None and self.good == self.edge:
            self.done = True

    def passes_left(self, m: int) -> int:
        width = abs((self.edge if self.bad is None else self.bad) - self.good)
        if self.done or width <= self.tol:
            return 0
        return max(1, math.ceil(math.log(max(width / self.tol, 1.0 + 1e-9)) / math.log(m + 1)))


def _search(
    sides: list[_Side],
    judge: Callable[[list[tuple[Any, float]]], list[bool]],
    m: int,
    progress: ProgressCallback | None = None,
    passes_done: int = 0,
) -> None:
    """Run section search on all sides at once: one ``judge`` call per pass."""
    done_passes = passes_done
    while True:
        todo = [(s, x) for s in sides for x in s.candidates(m)]
        if not todo:
            break
        if progress is not None:
            left = max(s.passes_left(m) for s in sides)
            progress(done_passes / (done_passes + left + 1))
        verdict = judge([(s.key, x) for s, x in todo])
        by_side: dict[int, dict[float, bool]] = {}
        for (s, x), ok in zip(todo, verdict):
            by_side.setdefault(id(s), {})[x] = ok
        for s in sides:
            if id(s) in by_side:
                s.update(by_side[id(s)])
        done_passes += 1
    if progress is not None:
        progress(1.0)


# ------------------------------------------------------------- Lee's critical delay


@dataclass(frozen=True)
class CriticalDelay:
    """Lee's simulated critical delay about one body axis, beside the analytic margin.

    ``critical_delay_s`` is where the envelope growth rate of the small-angle response
    (:func:`envelope_growth_rate`) crosses zero, interpolated linearly between the two
    adjacent 1 ms grid delays of ``bracket_s`` (stable, unstable), which bound it for
    certain. ``tolerance_s`` is the estimate's uncertainty: the larger of the change from
    linear to cubic interpolation (four nearest grid delays) and the change when the rate
    is fitted over the later half of the record only. None when no sign change was found
    in ``search_range_s`` (``note`` says why).

    The simulated loop holds each command for one 1 ms period (zero-order hold), which adds
    about half a period of effective delay: expect ``critical_delay_s`` about
    ``control_dt / 2`` below ``analytic_delay_s``.
    """

    k_R: float
    k_Omega: float
    inertia: tuple[float, float, float]
    axis: int
    analytic_delay_s: float
    crossover_frequency_rad_s: float
    critical_delay_s: float | None
    bracket_s: tuple[float, float] | None
    tolerance_s: float | None
    search_range_s: tuple[float, float]
    #: every evaluated delay (s), ascending, and its envelope growth rate (1/s)
    delays_s: tuple[float, ...] = field(repr=False)
    growth_rate_per_s: tuple[float, ...] = field(repr=False)
    amplitude_deg: float = CRITICAL_AMPLITUDE_DEG
    horizon_s: float = 0.0
    control_dt: float = CONTROL_DT
    note: str = ""

    @property
    def axis_name(self) -> str:
        return AXIS_NAMES[self.axis]

    @property
    def relative_difference(self) -> float | None:
        """(simulated - analytic) / analytic."""
        if self.critical_delay_s is None:
            return None
        return (self.critical_delay_s - self.analytic_delay_s) / self.analytic_delay_s

    def as_dict(self) -> dict[str, Any]:
        d = _plain(asdict(self))
        d["axis_name"] = self.axis_name
        d["relative_difference"] = self.relative_difference
        return d


@dataclass
class _AxisSpec:
    k_R: float
    k_Omega: float
    inertia: NDArray[np.float64]
    axis: int
    analytic_s: float
    w_c: float
    period_s: float
    horizon_s: float
    lo: int
    hi: int
    rates: dict[int, float] = field(default_factory=dict)
    late_rates: dict[int, float] = field(default_factory=dict)


def _lee_rates(specs: list[_AxisSpec], points: list[tuple[int, int]], amplitude_deg: float, control_dt: float) -> None:
    """Simulate (spec index, delay steps) pairs, store their growth rates in the specs."""
    todo = sorted({p for p in points if p[1] not in specs[p[0]].rates})
    by_horizon: dict[float, list[tuple[int, int]]] = {}
    for p in todo:
        by_horizon.setdefault(specs[p[0]].horizon_s, []).append(p)
    for horizon, pts in sorted(by_horizon.items()):
        for start in range(0, len(pts), MAX_BATCH):
            chunk = pts[start : start + MAX_BATCH]
            n = horizon_steps(horizon, control_dt)
            groups: list[tuple[Controller, range]] = []
            probes = []
            i = 0
            while i < len(chunk):
                j = i
                while j < len(chunk) and chunk[j][0] == chunk[i][0]:
                    j += 1
                sp = specs[chunk[i][0]]
                probe = _ErrorProbe(Lee(k_R=sp.k_R, k_Omega=sp.k_Omega, inertia_model=sp.inertia), n + 1)
                groups.append((probe, range(i, j)))
                probes.append((probe, i, j))
                i = j
            B = len(chunk)
            R0 = np.empty((B, 3, 3))
            inertia = np.empty((B, 3))
            for b, (si, _) in enumerate(chunk):
                phi = np.zeros(3)
                phi[specs[si].axis] = math.radians(amplitude_deg)
                R0[b] = exp_so3(phi)
                inertia[b] = specs[si].inertia
            delays = np.array([steps * control_dt for _, steps in chunk])
            res = run_batch(groups, delays, horizon, R0, np.zeros((B, 3)), inertia, control_dt=control_dt)
            for probe, i, j in probes:
                assert probe.e_R is not None
                for b in range(i, j):
                    si, steps = chunk[b]
                    sp = specs[si]
                    e = probe.e_R[: int(res.end[b]) + 1, b - i, sp.axis]
                    if res.diverged[b]:
                        e = np.append(e, np.inf)  # a diverged episode left small angles
                    sp.rates[steps] = envelope_growth_rate(e, control_dt, sp.period_s)
                    sp.late_rates[steps] = envelope_growth_rate(e, control_dt, sp.period_s, late_half=True)


def _root(d0: float, d1: float, r0: float, r1: float) -> float | None:
    if not (math.isfinite(r0) and math.isfinite(r1)) or not (r0 < 0 <= r1):
        return None
    return d0 + (d1 - d0) * (-r0) / (r1 - r0)


def _finish(spec: _AxisSpec, amplitude_deg: float, control_dt: float) -> CriticalDelay:
    steps = sorted(spec.rates)
    rates = [spec.rates[s] for s in steps]
    crit = bracket = tol = None
    note = ""
    if spec.rates[spec.lo] >= 0:
        note = f"unstable already at the lower end of the search range, {spec.lo * control_dt:g} s"
    else:
        first_bad = next((s for s in steps if spec.rates[s] >= 0), None)
        if first_bad is None:
            note = f"no loss of stability up to the upper end of the search range, {spec.hi * control_dt:g} s"
        else:
            last_good = max((s for s in steps if s < first_bad), default=None)
            if last_good is None or first_bad - last_good != 1:
                note = "search did not reach 1 ms resolution"
            else:
                d0, d1 = last_good * control_dt, first_bad * control_dt
                bracket = (round(d0, 12), round(d1, 12))
                r0, r1 = spec.rates[last_good], spec.rates[first_bad]
                lin = _root(d0, d1, r0, r1)
                if lin is None:
                    crit, tol = 0.5 * (d0 + d1), 0.5 * control_dt
                    note = "growth rate not finite at the bracket: midpoint reported"
                else:
                    crit = lin
                    deviations = []
                    nb = [s for s in (last_good - 1, last_good, first_bad, first_bad + 1) if s in spec.rates]
                    vals = np.array([spec.rates[s] for s in nb])
                    if len(nb) == 4 and np.all(np.isfinite(vals)):
                        x = (np.array(nb) - last_good) * control_dt
                        roots = np.roots(np.polyfit(x, vals, 3))
                        real = [r.real + d0 for r in roots if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= control_dt + 1e-12]
                        if real:
                            deviations.append(min(abs(r - lin) for r in real))
                    late = _root(d0, d1, spec.late_rates[last_good], spec.late_rates[first_bad])
                    deviations.append(abs(late - lin) if late is not None else 0.5 * control_dt)
                    tol = max(deviations)
    return CriticalDelay(
        k_R=spec.k_R,
        k_Omega=spec.k_Omega,
        inertia=tuple(float(v) for v in spec.inertia),  # type: ignore[arg-type]
        axis=spec.axis,
        analytic_delay_s=spec.analytic_s,
        crossover_frequency_rad_s=spec.w_c,
        critical_delay_s=crit,
        bracket_s=bracket,
        tolerance_s=tol,
        search_range_s=(round(spec.lo * control_dt, 12), round(spec.hi * control_dt, 12)),
        delays_s=tuple(round(s * control_dt, 12) for s in steps),
        growth_rate_per_s=tuple(rates),
        amplitude_deg=amplitude_deg,
        horizon_s=spec.horizon_s,
        control_dt=control_dt,
        note=note,
    )


def _critical(
    requests: Sequence[tuple[float, float, NDArray[np.float64], int]],
    amplitude_deg: float,
    search_range_s: tuple[float, float] | None,
    periods: float,
    points_per_pass: int,
    control_dt: float,
    progress: ProgressCallback | None,
) -> list[CriticalDelay]:
    specs = []
    for k_R, k_O, inertia, axis in requests:
        D = float(lee_delay_margin(k_R, k_O, inertia)[axis])
        w_c = float(crossover_frequency(k_R, k_O, inertia)[axis])
        period = 2 * math.pi / w_c
        if search_range_s is None:
            lo, hi = 1, max(3, math.ceil(2 * D / control_dt))
        else:
            lo = _validate.delay_steps(search_range_s[0], control_dt, "search_range_s[0]")
            hi = _validate.delay_steps(search_range_s[1], control_dt, "search_range_s[1]")
        horizon = round(periods * period, 3)
        specs.append(_AxisSpec(k_R, k_O, inertia, axis, D, w_c, period, horizon, lo, hi))
    sides = [_Side(key=i, good=float(sp.lo), edge=float(sp.hi), tol=1.0, integer=True) for i, sp in enumerate(specs)]

    def judge(points: list[tuple[Any, float]]) -> list[bool]:
        pts = [(int(i), int(x)) for i, x in points]
        # the lower end is assumed stable by the search; evaluate it along with the first pass
        pts += [(i, specs[i].lo) for i in {p[0] for p in pts} if specs[i].lo not in specs[i].rates]
        _lee_rates(specs, pts, amplitude_deg, control_dt)
        return [specs[i].rates[s] < 0 for i, s in pts[: len(points)]]

    _search(sides, judge, points_per_pass, progress)
    # neighbours of the final brackets for the cubic tolerance estimate
    extra = []
    for i, (s, sp) in enumerate(zip(sides, specs)):
        if s.bad is not None and s.bad - s.good == 1 and sp.rates.get(sp.lo, -1.0) < 0:
            extra += [(i, int(s.good) - 1), (i, int(s.bad) + 1)]
    extra = [(i, st) for i, st in extra if st >= 0]
    if extra:
        _lee_rates(specs, extra, amplitude_deg, control_dt)
    return [_finish(sp, amplitude_deg, control_dt) for sp in specs]


def critical_delays(
    k_R: float = DEFAULT_K_R,
    k_Omega: float = DEFAULT_K_OMEGA,
    inertia: ArrayLike | None = None,
    axes: Sequence[int | str] = (0, 1, 2),
    *,
    amplitude_deg: float = CRITICAL_AMPLITUDE_DEG,
    search_range_s: tuple[float, float] | None = None,
    periods: float = CRITICAL_PERIODS,
    points_per_pass: int = POINTS_PER_PASS,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
) -> tuple[CriticalDelay, ...]:
    """Lee's simulated critical delay about several body axes, in one batched search.

    See :func:`critical_delay`; the axes are searched together (one run_batch per pass).
    """
    k_R, k_Omega = _gain_pair((k_R, k_Omega), "(k_R, k_Omega)")
    I = _validate.inertia(PAPER_INERTIA if inertia is None else inertia)
    ax = [_axis(a) for a in axes]
    if not ax or len(set(ax)) != len(ax):
        raise ValueError(f"axes must be distinct body axes, got {list(axes)!r}")
    _check_search_options(amplitude_deg, search_range_s, periods, points_per_pass, control_dt)
    return tuple(
        _critical([(k_R, k_Omega, I, a) for a in ax], float(amplitude_deg), search_range_s, float(periods), int(points_per_pass), float(control_dt), progress)
    )


def _check_search_options(amplitude_deg: object, search_range_s: Any, periods: object, points_per_pass: object, control_dt: float) -> None:
    _amplitude(amplitude_deg)
    _validate.control_period(control_dt)
    if search_range_s is not None:
        try:
            lo, hi = search_range_s
        except (TypeError, ValueError):
            raise ValueError(f"search_range_s must be (lowest, highest) delay in s, got {search_range_s!r}") from None
        n_lo = _validate.delay_steps(lo, control_dt, "search_range_s[0]")
        n_hi = _validate.delay_steps(hi, control_dt, "search_range_s[1]")
        if n_lo < 1 or n_hi < n_lo + 2:
            raise ValueError(f"search_range_s must satisfy control_dt <= lowest < highest - control_dt, got {search_range_s!r}")
    p = _validate.gain(periods, "periods")
    if p < SKIP_PERIODS + 6:
        raise ValueError(f"periods must be >= {SKIP_PERIODS + 6} crossover periods for an envelope fit, got {p:g}")
    if isinstance(points_per_pass, bool) or not isinstance(points_per_pass, (int, np.integer)) or points_per_pass < 1:
        raise ValueError(f"points_per_pass must be a positive integer, got {points_per_pass!r}")


def critical_delay(
    k_R: float = DEFAULT_K_R,
    k_Omega: float = DEFAULT_K_OMEGA,
    inertia: ArrayLike | None = None,
    axis: int | str = 0,
    *,
    amplitude_deg: float = CRITICAL_AMPLITUDE_DEG,
    search_range_s: tuple[float, float] | None = None,
    periods: float = CRITICAL_PERIODS,
    points_per_pass: int = POINTS_PER_PASS,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
) -> CriticalDelay:
    """Simulated critical delay of Lee's controller about one body axis.

    The episode starts at a rotation of ``amplitude_deg`` (default 5 deg) about body axis
    ``axis`` with zero rate and zero torque pre-history, on the MuJoCo plant (eq. 1) with
    principal moments ``inertia`` (default the paper's; Lee's model inertia is the same).
    The motion stays about that axis, so it is the per-axis linearised loop
    ``I_i theta'' = -k_R theta(t - D) - k_Omega theta'(t - D)`` of
    :mod:`quadattitude.margins`, plus the 1 ms zero-order hold and sin(theta).

    Stability is judged by the envelope of e_R about the axis (eq. 2), not by the 1 deg
    settling box (which misjudges slowly decaying responses near the margin): the growth
    rate of the peaks per crossover period, :func:`envelope_growth_rate`, over
    ``periods`` crossover periods 2 pi / w_c. Stable iff the rate is < 0.

    Delays are whole 1 ms periods, so the search is on the 1 ms grid: each pass evaluates up
    to ``points_per_pass`` delays of the current bracket in one ``run_batch`` call and
    keeps the first sub-interval where the rate changes sign, starting from
    ``search_range_s`` (default 1 ms to twice the analytic margin), until the bracket is
    two adjacent grid delays; the root of the rate is then interpolated linearly between
    them (sub-millisecond resolution; see :class:`CriticalDelay` for ``tolerance_s``).
    The same inputs give identical output.

    Parameters
    ----------
    k_R, k_Omega
        Positive gains of Lee's law (N m, N m s/rad).
    inertia
        Principal moments (kg m^2); default the paper's diag(0.082, 0.0845, 0.1377).
    axis
        Body axis 0, 1, 2 (or "x", "y", "z").

    Returns
    -------
    CriticalDelay
    """
    return critical_delays(
        k_R, k_Omega, inertia, (axis,), amplitude_deg=amplitude_deg, search_range_s=search_range_s,
        periods=periods, points_per_pass=points_per_pass, control_dt=control_dt, progress=progress,
    )[0]


@dataclass(frozen=True)
class MarginTable:
    """Analytic vs simulated delay margin of Lee's loop per gain pair and body axis."""

    rows: tuple[CriticalDelay, ...]
    inertia: tuple[float, float, float]
    amplitude_deg: float
    control_dt: float

    @property
    def gain_pairs(self) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for r in self.rows:
            if (r.k_R, r.k_Omega) not in out:
                out.append((r.k_R, r.k_Omega))
        return out

    def row(self, k_R: float, k_Omega: float, axis: int | str) -> CriticalDelay:
        a = _axis(axis)
        for r in self.rows:
            if r.k_R == k_R and r.k_Omega == k_Omega and r.axis == a:
                return r
        raise KeyError(f"no row for k_R = {k_R:g}, k_Omega = {k_Omega:g}, axis {AXIS_NAMES[a]}")

    def markdown(self) -> str:
        lines = [
            "| k_R | k_Omega | axis | analytic D* (ms) | simulated D_c (ms) | tolerance (ms) | 1 ms bracket (ms) | (D_c - D*) / D* |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            if r.critical_delay_s is None:
                sim, tol, br, rel = "-", "-", "-", r.note
            else:
                assert r.bracket_s is not None and r.tolerance_s is not None and r.relative_difference is not None
                sim = f"{1e3 * r.critical_delay_s:.2f}"
                tol = f"{1e3 * r.tolerance_s:.3f}"
                br = f"{1e3 * r.bracket_s[0]:.0f}-{1e3 * r.bracket_s[1]:.0f}"
                rel = f"{100 * r.relative_difference:+.2f} %"
            lines.append(f"| {r.k_R:g} | {r.k_Omega:g} | {r.axis_name} | {1e3 * r.analytic_delay_s:.2f} | {sim} | {tol} | {br} | {rel} |")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return {
            "inertia": list(self.inertia),
            "amplitude_deg": self.amplitude_deg,
            "control_dt": self.control_dt,
            "rows": [r.as_dict() for r in self.rows],
        }


def margin_table(
    gain_pairs: Sequence[tuple[float, float]] = ((DEFAULT_K_R, DEFAULT_K_OMEGA),),
    inertia: ArrayLike | None = None,
    *,
    axes: Sequence[int | str] = (0, 1, 2),
    amplitude_deg: float = CRITICAL_AMPLITUDE_DEG,
    periods: float = CRITICAL_PERIODS,
    points_per_pass: int = POINTS_PER_PASS,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
) -> MarginTable:
    """Lee's analytic delay margin (:func:`~quadattitude.margins.lee_delay_margin`) next to
    the simulated critical delay (:func:`critical_delay`), per gain pair and body axis.

    All gain pairs and axes are searched together: one run_batch call per pass and
    distinct record length. ``inertia`` is the plant's principal moments (kg m^2).
    """
    pairs = [_gain_pair(p, f"gain pair {i}") for i, p in enumerate(gain_pairs)]
    if not pairs:
        raise ValueError("gain_pairs is empty")
    if len(set(pairs)) != len(pairs):
        raise ValueError(f"gain_pairs has repeated pairs: {pairs}")
    I = _validate.inertia(PAPER_INERTIA if inertia is None else inertia)
    ax = [_axis(a) for a in axes]
    if not ax or len(set(ax)) != len(ax):
        raise ValueError(f"axes must be distinct body axes, got {list(axes)!r}")
    _check_search_options(amplitude_deg, None, periods, points_per_pass, control_dt)
    rows = _critical(
        [(k_R, k_O, I, a) for k_R, k_O in pairs for a in ax], float(amplitude_deg), None, float(periods),
        int(points_per_pass), float(control_dt), progress,
    )
    return MarginTable(tuple(rows), tuple(float(v) for v in I), float(amplitude_deg), float(control_dt))  # type: ignore[arg-type]


# ------------------------------------------------------------------- robustness maps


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
    as converging when :mod:`quadattitude.metrics` says ``converged`` at ``horizon_s``
    (theta < 1 deg and |Omega| < 0.01 rad/s from the settling time to the end).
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
) -> list[Any]:
    """Metrics of episodes (controller, D steps, inertia scale, D_hat steps or None).

    Rows are batched by controller (one controller object with per-row D_hat each) into
    run_batch calls of at most MAX_BATCH episodes; R0 / omega0 per episode or the paper's.
    """
    out: list[Any] = [None] * len(episodes)
    order = sorted(range(len(episodes)), key=lambda i: (episodes[i][0], episodes[i][3] or 0, i))
    for start in range(0, len(order), MAX_BATCH):
        idx = order[start : start + MAX_BATCH]
        groups: list[tuple[Controller, range]] = []
        i = 0
        while i < len(idx):
            j = i
            while j < len(idx) and episodes[idx[j]][0] == episodes[idx[i]][0]:
                j += 1
            name = episodes[idx[i]][0]
            opts: dict[str, Any] = {"k_R": k_R, "k_Omega": k_Omega}
            if episodes[idx[i]][3] is not None:
                opts["delay_model"] = np.array([episodes[idx[b]][3] for b in range(i, j)], dtype=float) * control_dt
            ctrl = make_controller(name, delay=np.array([episodes[idx[b]][1] * control_dt for b in range(i, j)]), control_dt=control_dt, **opts)
            groups.append((ctrl, range(i, j)))
            i = j
        B = len(idx)
        delays = np.array([episodes[k][1] * control_dt for k in idx])
        inertia = np.array([episodes[k][2] * PAPER_INERTIA for k in idx])
        r0 = np.repeat(PAPER_R0[None], B, 0) if R0 is None else R0[idx]
        w0 = np.tile(PAPER_OMEGA0, (B, 1)) if omega0 is None else omega0[idx]
        res = run_batch(groups, delays, horizon_s, r0, w0, inertia, control_dt=control_dt)
        for b, k in enumerate(idx):
            out[k] = res.metrics(b)
    return out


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
) -> RobustnessMap:
    dt = control_dt
    cells = [_Cell(c, _validate.delay_steps(d, dt)) for c in controllers for d in delays_s]
    uses_model = {c: uses_delay_model(c, dt) for c in controllers}

    def episode(cell: _Cell, x: float) -> tuple[str, int, float, int | None]:
        if kind == "inertia_scale":
            # the scale exactly as reported (4 significant digits), so a re-run reproduces it
            scale = float(f"{math.exp(x):.4g}")
            return (cell.controller, cell.delay_steps, scale, cell.delay_steps if uses_model[cell.controller] else None)
        return (cell.controller, cell.delay_steps, 1.0, int(x))

    nominal = 0.0 if kind == "inertia_scale" else None
    noms = [nominal if nominal is not None else float(c.delay_steps) for c in cells]
    if progress is not None:
        progress(0.0)
    first = _converged([episode(c, x) for c, x in zip(cells, noms)], k_R, k_Omega, horizon_s, dt)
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
        ms = _converged([episode(cells[ci], x) for ci, x in points], k_R, k_Omega, horizon_s, dt)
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
    delays_s: Sequence[float] = DEFAULT_DELAYS,
    *,
    scale_range: tuple[float, float] = SCALE_RANGE,
    rel_tol: float = SCALE_REL_TOL,
    horizon_s: float = 10.0,
    k_R: float = DEFAULT_K_R,
    k_Omega: float = DEFAULT_K_OMEGA,
    points_per_pass: int = 8,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
) -> RobustnessMap:
    """At each delay D, the interval of inertia scale around 1 that each controller tolerates.

    The plant's principal moments are ``scale * PAPER_INERTIA`` (uniform scale), the
    controllers' model inertia I_hat the paper's, D_hat = D. From the nominal scale 1 the
    search goes down to ``scale_range[0]`` and up to ``scale_range[1]`` (default 0.1 and
    10) in log scale, ``points_per_pass`` scales per side and pass, all cells in one
    run_batch per pass, keeping the first sub-interval where the paper's episode stops
    converging within ``horizon_s``; it stops when failing / tolerated < 1 + ``rel_tol``.
    If no scale in range fails, the bound is the range edge (``Bound.failing`` None).
    """
    names = _controllers(controllers)
    delays = _delays(delays_s, control_dt)
    k_R, k_Omega = _gain_pair((k_R, k_Omega), "(k_R, k_Omega)")
    lo, hi = _scale_range(scale_range)
    tol = _validate.gain(rel_tol, "rel_tol")
    _check_points(points_per_pass)
    return _robustness("inertia_scale", names, delays, (lo, hi), tol, _horizon(horizon_s, control_dt), k_R, k_Omega, int(points_per_pass), control_dt, progress)


def delay_mismatch_map(
    controllers: Sequence[str] = ("predictor", "predictor-omega"),
    delays_s: Sequence[float] = DEFAULT_DELAYS,
    *,
    mismatch_range: tuple[float, float] = MISMATCH_RANGE,
    horizon_s: float = 10.0,
    k_R: float = DEFAULT_K_R,
    k_Omega: float = DEFAULT_K_OMEGA,
    points_per_pass: int = 8,
    control_dt: float = CONTROL_DT,
    progress: ProgressCallback | None = None,
) -> RobustnessMap:
    """At each delay D, the interval of delay mismatch D_hat / D each predictor tolerates.

    D_hat is a whole number of control periods (the predictor integrates eq. 10 over
    D_hat / dt steps), so the search runs over D_hat = 0, 1 ms, 2 ms, ... from D_hat = D
    down to ``mismatch_range[0] * D`` and up to ``mismatch_range[1] * D`` (default 0 and
    5 D, rounded down to the grid), and the tolerated and failing values differ by one
    period (1 ms / D in ratio). The plant has the paper's inertia. Only controllers with a
    model delay (``delay_model``) qualify: Lee has none.
    """
    names = _controllers(controllers)
    for n in names:
        if not uses_delay_model(n, control_dt):
            raise ValueError(f"controller {n!r} has no model delay D_hat, so no delay mismatch; use a predictor")
    delays = _delays(delays_s, control_dt, positive=True)
    k_R, k_Omega = _gain_pair((k_R, k_Omega), "(k_R, k_Omega)")
    lo, hi = _mismatch_range(mismatch_range)
    _check_points(points_per_pass)
    return _robustness("delay_mismatch", names, delays, (lo, hi), 0.0, _horizon(horizon_s, control_dt), k_R, k_Omega, int(points_per_pass), control_dt, progress)


def _scale_range(pair: Any, name: str = "scale_range") -> tuple[float, float]:
    lo, hi = _range_pair(pair, name)
    if not (0 < lo < 1 < hi) or not math.isfinite(hi):
        raise ValueError(f"{name} must satisfy 0 < low < 1 < high < inf, got {pair!r}")
    for s in (lo, hi):
        _validate.inertia(s * PAPER_INERTIA, f"{name} {s:g} gives plant inertia")
    return lo, hi


def _mismatch_range(pair: Any, name: str = "mismatch_range") -> tuple[float, float]:
    lo, hi = _range_pair(pair, name)
    if not (0 <= lo < 1 < hi) or not math.isfinite(hi):
        raise ValueError(f"{name} must satisfy 0 <= low < 1 < high < inf, got {pair!r}")
    return lo, hi


def _range_pair(pair: Any, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in pair)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (low, high), got {pair!r}") from None
    return lo, hi


def _check_points(points_per_pass: object) -> None:
    if isinstance(points_per_pass, bool) or not isinstance(points_per_pass, (int, np.integer)) or points_per_pass < 1:
        raise ValueError(f"points_per_pass must be a positive integer, got {points_per_pass!r}")


# ------------------------------------------------------------------------ Monte Carlo


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion ``successes / n``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if isinstance(successes, bool) or not isinstance(successes, (int, np.integer)) or not 0 <= successes <= n:
        raise ValueError(f"successes must be an integer in [0, n = {n}], got {successes!r}")
    conf = _confidence(confidence)
    z = statistics.NormalDist().inv_cdf(0.5 + conf / 2)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at p = 0 or 1 the interval touches the boundary exactly; round-off must not cross it
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def median_interval(values: ArrayLike, confidence: float = 0.95) -> tuple[float, float, float]:
    """Distribution-free interval for the median from order statistics.

    Returns ``(low, high, coverage)``: ``[x_(j), x_(n - j + 1)]`` with the largest j whose
    coverage ``P(j <= Binomial(n, 1/2) <= n - j)`` is at least ``confidence``; with too few
    values for that (n < 6 at 95 %) it is the full range and ``coverage`` says what it has.
    """
    x = np.sort(np.asarray(values, dtype=float).ravel())
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError("median_interval needs one or more finite values")
    conf = _confidence(confidence)
    n = x.size
    cdf = np.cumsum([math.comb(n, k) for k in range(n + 1)]) / 2.0**n  # P(B <= k)
    j_best, cov_best = 1, 1.0 - 2 * (cdf[0] if n >= 1 else 0.0)
    for j in range(1, n // 2 + 1):
        cov = 1.0 - 2 * cdf[j - 1]  # P(j <= B <= n - j)
        if cov >= conf:
            j_best, cov_best = j, cov
        else:
            break
    return float(x[j_best - 1]), float(x[n - j_best]), float(cov_best)


def _confidence(confidence: object) -> float:
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float, np.floating)) or not 0 < float(confidence) < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return float(confidence)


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
    """Monte Carlo over random initial conditions (:func:`quadattitude.sweep.initial_conditions`)."""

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
    delays_s: Sequence[float] = DEFAULT_DELAYS,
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
) -> MonteCarloResult:
    """Fraction converged and settling-time distribution over random initial conditions.

    ``n_initial`` initial states from ``initial_conditions("random", n_initial, seed)``
    (attitude uniform on SO(3), |Omega(0)| uniform in the 1 rad/s ball), the same for
    every cell (controller x delay); D_hat = D, plant inertia ``inertia_scale`` x the
    paper's. Per cell: the Wilson interval of the fraction converged and, over the
    converged episodes, the median settling time with its order-statistic interval and the
    quartiles (settling as in :mod:`quadattitude.metrics`).
    """
    from .sweep import initial_conditions

    names = _controllers(controllers)
    delays = _delays(delays_s, control_dt)
    if isinstance(n_initial, bool) or not isinstance(n_initial, (int, np.integer)) or n_initial < 1:
        raise ValueError(f"n_initial must be a positive integer, got {n_initial!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    k_R, k_Omega = _gain_pair((k_R, k_Omega), "(k_R, k_Omega)")
    conf = _confidence(confidence)
    scale = _validate.gain(inertia_scale, "inertia_scale")
    horizon = _horizon(horizon_s, control_dt)
    ics = initial_conditions("random", int(n_initial), int(seed))
    R0 = np.array([r for _, r, _ in ics])
    w0 = np.array([w for _, _, w in ics])
    eps = []
    for name in names:
        model = uses_delay_model(name, control_dt)
        for d in delays:
            n_d = _validate.delay_steps(d, control_dt)
            eps += [(name, n_d, scale, n_d if model else None)] * len(ics)
    reps = len(eps) // len(ics)
    metrics = []
    chunk = max(len(ics), MAX_BATCH // len(ics) * len(ics))
    for start in range(0, len(eps), chunk):
        if progress is not None:
            progress(start / len(eps))
        part = eps[start : start + chunk]
        k = len(part) // len(ics)
        metrics += _converged(part, k_R, k_Omega, horizon, control_dt, np.tile(R0, (k, 1, 1)), np.tile(w0, (k, 1)))
    if progress is not None:
        progress(1.0)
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


# ---------------------------------------------------------------------------- plots


def plot_growth_rates(table: MarginTable, path: str | Path) -> Path:
    """Envelope growth rate vs delay near each margin, one panel per gain pair.

    Lines: the simulated growth rate per body axis; dashed verticals: the analytic
    margins D*; dots: the interpolated critical delays.
    """
    from . import plots

    plt = plots.plt
    pairs = table.gain_pairs
    fig, axes = plt.subplots(1, len(pairs), figsize=(3.6 * len(pairs) + 0.6, 3.4), squeeze=False, constrained_layout=True)
    for ax, (k_R, k_O) in zip(axes[0], pairs):
        for i, r in enumerate(row for row in table.rows if (row.k_R, row.k_Omega) == (k_R, k_O)):
            colour = f"C{r.axis}"
            d = np.array(r.delays_s)
            g = np.array(r.growth_rate_per_s)
            # the neighbourhood of the margin: where the rate is known and the grid is fine
            near = np.isfinite(g) & (np.abs(d - r.analytic_delay_s) <= max(0.25 * r.analytic_delay_s, 0.004))
            ax.plot(1e3 * d[near], g[near], "o-", ms=3, color=colour, label=f"{r.axis_name}")
            ax.axvline(1e3 * r.analytic_delay_s, color=colour, ls="--", lw=0.8)
            if r.critical_delay_s is not None:
                ax.plot([1e3 * r.critical_delay_s], [0.0], "k.", ms=8)
        ax.axhline(0.0, color="0.4", lw=0.8)
        ax.set_xlabel("delay D (ms)")
        ax.set_ylabel("envelope growth rate (1/s)")
        ax.set_title(f"k_R = {k_R:g}, k_Omega = {k_O:g}", fontsize=9)
        ax.legend(fontsize=7, title="axis", title_fontsize=7)
    fig.suptitle("Lee: growth rate of the 5 deg response; dashed = analytic margin D*, dot = simulated D_c", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_stability_region(maps: RobustnessMap | Sequence[RobustnessMap], path: str | Path) -> Path:
    """Stability regions: D on x, the tolerated scale / mismatch interval on y.

    One panel per map, one band and curve pair per controller. Triangles mark bounds
    that reached the search range edge (no failure found); crosses mark delays at which
    the nominal episode itself fails.
    """
    from . import plots

    plt = plots.plt
    maps = [maps] if isinstance(maps, RobustnessMap) else list(maps)
    if not maps:
        raise ValueError("plot_stability_region needs at least one RobustnessMap")
    fig, axes = plt.subplots(1, len(maps), figsize=(5.2 * len(maps), 4.0), squeeze=False, constrained_layout=True)
    for ax, m in zip(axes[0], maps):
        for i, name in enumerate(m.controllers):
            colour = plots._colour(name, i)
            cells = [c for c in m.cells if c.controller == name]
            ok = [c for c in cells if c.lower is not None and c.upper is not None]
            d = np.array([c.delay_s for c in ok])
            lo = np.array([c.lower.tolerated for c in ok])  # type: ignore[union-attr]
            hi = np.array([c.upper.tolerated for c in ok])  # type: ignore[union-attr]
            if ok:
                ax.fill_between(d, lo, hi, color=colour, alpha=0.15, lw=0)
                ax.plot(d, lo, "-", color=colour, marker="o", ms=3, label=name)
                ax.plot(d, hi, "-", color=colour, marker="o", ms=3)
                for c in ok:
                    assert c.lower is not None and c.upper is not None
                    ax.plot([c.delay_s, c.delay_s], [c.lower.tolerated, c.upper.tolerated], color=colour, lw=0.8, alpha=0.6)
                    if c.lower.at_range_edge:
                        ax.plot(c.delay_s, c.lower.tolerated, "v", color=colour, ms=7)
                    if c.upper.at_range_edge:
                        ax.plot(c.delay_s, c.upper.tolerated, "^", color=colour, ms=7)
            fails = [c.delay_s for c in cells if not c.nominal_converged]
            if fails:
                ax.plot(fails, np.ones(len(fails)), "x", color=colour, ms=8, mew=2, label=f"{name}: nominal episode fails")
        ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
        if m.kind == "inertia_scale":
            ax.set_yscale("log")
            ax.set_ylabel("inertia scale (plant / model)")
            ax.set_title("Tolerated inertia scale", fontsize=10)
        else:
            ax.set_ylabel("delay mismatch D_hat / D")
            ax.set_title("Tolerated delay mismatch", fontsize=10)
        ax.set_ylim(m.search_range[0] if m.kind == "delay_mismatch" else m.search_range[0] / 1.15, m.search_range[1] * 1.15)
        ax.set_xlabel("delay D (s)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"Converged within {maps[0].horizon_s:g} s from the paper's initial condition (k_R = {maps[0].k_R:g}, k_Omega = {maps[0].k_Omega:g}); "
                 "triangles: no failure up to the range edge", fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_monte_carlo(result: MonteCarloResult, path: str | Path) -> Path:
    """Fraction converged with its Wilson interval vs D, and settling-time box plots.

    Box plots are notched at the median's order-statistic interval; the whiskers span the
    converged episodes' range.
    """
    from . import plots

    plt = plots.plt
    names: list[str] = []
    for c in result.cells:
        if c.controller not in names:
            names.append(c.controller)
    delays = sorted({c.delay_s for c in result.cells})
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.0), constrained_layout=True)
    span = (max(delays) - min(delays)) or 0.1
    width = 0.8 / max(len(names), 1)  # box plots on categorical positions 0, 1, ... per delay
    for i, name in enumerate(names):
        colour = plots._colour(name, i)
        cells = [c for c in result.cells if c.controller == name]
        d = np.array([c.delay_s for c in cells])
        f = np.array([c.fraction_converged for c in cells])
        err = np.array([[c.fraction_converged - c.fraction_ci[0] for c in cells], [c.fraction_ci[1] - c.fraction_converged for c in cells]])
        offset = (i - (len(names) - 1) / 2) * 0.01 * span  # side by side, not hiding each other
        a1.errorbar(d + offset, f, yerr=err, fmt="o-", color=colour, capsize=3, ms=4, label=name)
        have = [c for c in cells if c.settling_times_s]
        if have:
            pos = [delays.index(c.delay_s) + (i - (len(names) - 1) / 2) * width for c in have]
            bp = a2.boxplot(
                [list(c.settling_times_s) for c in have], positions=pos, widths=0.85 * width, notch=True,
                conf_intervals=[c.settling_median_ci_s for c in have], usermedians=[c.settling_median_s for c in have],
                whis=(0, 100), patch_artist=True, manage_ticks=False,
            )
            for box in bp["boxes"]:
                box.set(facecolor=colour, alpha=0.35, edgecolor=colour)
            for key in ("whiskers", "caps", "medians"):
                for line in bp[key]:
                    line.set(color=colour)
            a2.plot([], [], color=colour, lw=6, alpha=0.35, label=name)
    pct = f"{100 * result.confidence:g} %"
    a1.set_ylim(-0.03, 1.03)
    a1.set_xlabel("delay D (s)")
    a1.set_ylabel(f"fraction converged ({pct} Wilson interval)")
    a1.legend(fontsize=8)
    a2.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
    a2.set_xlim(-0.6, len(delays) - 0.4)
    a2.set_xlabel("delay D (s)")
    a2.set_ylabel("settling time (s)")
    if not any(c.settling_times_s for c in result.cells):
        a2.text(0.5, 0.5, "no episode converged", ha="center", va="center", transform=a2.transAxes, color="0.4")
    a2.set_title(f"converged episodes: box = quartiles, notch = {pct} CI of the median, whiskers = range", fontsize=8)
    if a2.get_legend_handles_labels()[0]:
        a2.legend(fontsize=8)
    fig.suptitle(f"{result.n_initial} random initial conditions per cell (seed {result.seed}), horizon {result.horizon_s:g} s", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------ CLI


def _plain(obj: Any) -> Any:
    """JSON-ready copy: tuples to lists, numpy scalars to floats, non-finite floats to None."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def add_margin_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``margin`` subcommand to ``subparsers`` (from ``add_subparsers``)."""
    m = subparsers.add_parser(
        "margin",
        help="Lee's delay margin (analytic vs simulated), robustness maps, Monte Carlo",
        description=(
            "Lee's analytic delay margin per body axis next to the simulated critical delay (5 deg step, "
            "envelope growth rate, 1 ms grid + interpolation) for the default and the given gain pairs. "
            "Optional: --robustness (tolerated inertia scale and delay mismatch per D) and "
            "--initial random:N (Monte Carlo over initial conditions)."
        ),
    )
    m.add_argument("--gains", action="append", nargs="+", default=None, metavar="K_R,K_OMEGA",
                   help="gain pairs beside the default 2,1.5; repeatable and several per flag, e.g. --gains 1,1 4,2")
    m.add_argument("--inertia", default=None, metavar="IXX,IYY,IZZ", help="plant principal moments in kg m^2 for the margin table (default: the paper's 0.082,0.0845,0.1377)")
    m.add_argument("--amplitude-deg", type=float, default=CRITICAL_AMPLITUDE_DEG, help="initial rotation about each axis for the critical delay (default 5)")
    m.add_argument("--robustness", nargs="?", const="both", default=None, choices=("both", "scale", "mismatch"),
                   help="also map the tolerated inertia scale and/or delay mismatch per delay (default when given: both)")
    m.add_argument("--controllers", default="predictor,predictor-omega,lee",
                   help="controllers of the robustness maps and Monte Carlo (default: predictor,predictor-omega,lee; lee has no mismatch map)")
    m.add_argument("--delays", default="0.05:0.3:0.05", help="delays D in s of the robustness maps and Monte Carlo (default 0.05:0.3:0.05)")
    m.add_argument("--scale-range", default="0.1,10", help="inertia-scale search range low,high (default 0.1,10)")
    m.add_argument("--mismatch-range", default="0,5", help="D_hat / D search range low,high (default 0,5)")
    m.add_argument("--initial", default="paper", help="'random:N' runs a Monte Carlo over N random initial conditions per cell (default: paper, no Monte Carlo)")
    m.add_argument("--seed", type=int, default=0, help="seed of the random initial conditions (default 0)")
    m.add_argument("--horizon", type=float, default=10.0, help="episode length in s of the robustness maps and Monte Carlo (default 10)")
    m.add_argument("--out", default=None, help="output directory for margin.md, margin.json and figures (default results/margin-<timestamp>)")
    m.add_argument("--json", action="store_true", help="print the results as JSON instead of tables")
    m.add_argument("--quiet", action="store_true", help="no progress bar or tables")
    return m


def _moments(text: str) -> list[float]:
    """``"Ixx,Iyy,Izz"`` -> three numbers (equal moments allowed, unlike a grid axis)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise ValueError(f"--inertia takes three principal moments Ixx,Iyy,Izz in kg m^2, got {text!r}")
    try:
        return [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"--inertia {text!r}: the moments must be numbers") from None


def _pair_of_numbers(text: str, name: str) -> tuple[float, float]:
    from .grid import parse_numbers

    values = parse_numbers(text, name)
    if len(values) != 2 or ":" in text:
        raise ValueError(f"{name} must be low,high, got {text!r}")
    return values[0], values[1]


def _bar(label: str, quiet: bool) -> tuple[Any, ProgressCallback]:
    from .cli import Progress as Bar

    bar = Bar(label, quiet)
    return bar, lambda f: bar(round(1000 * min(max(f, 0.0), 1.0)), 1000)


def cmd_margin(args: argparse.Namespace) -> int:
    """Run the ``margin`` command: tables on stdout (or JSON), files in ``--out``."""
    from .grid import parse_initial, parse_numbers

    pairs: list[tuple[float, float]] = [(DEFAULT_K_R, DEFAULT_K_OMEGA)]
    for group in args.gains or []:
        for text in group:
            for item in str(text).split():
                p = parse_gain_pair(item)
                if p not in pairs:
                    pairs.append(p)
    inertia = PAPER_INERTIA
    if args.inertia is not None:
        inertia = _validate.inertia(_moments(args.inertia), "--inertia")
    amplitude = _amplitude(args.amplitude_deg)
    kind, n_initial = parse_initial(args.initial)
    names = _controllers(c for c in str(args.controllers).split(",") if c.strip()) if (args.robustness or kind == "random") else ()
    delays: tuple[float, ...] = ()
    if args.robustness or kind == "random":
        delays = _delays(parse_numbers(args.delays, "--delays"), CONTROL_DT, "--delays")
    horizon = _horizon(args.horizon, CONTROL_DT)
    scale_range = _scale_range(_pair_of_numbers(args.scale_range, "--scale-range"), "--scale-range")
    mismatch_range = _mismatch_range(_pair_of_numbers(args.mismatch_range, "--mismatch-range"), "--mismatch-range")
    mismatch_names = tuple(n for n in names if uses_delay_model(n, CONTROL_DT))
    if args.robustness in ("both", "mismatch") and not mismatch_names:
        raise ValueError("--robustness mismatch needs a controller with a model delay (predictor, predictor-omega) in --controllers")
    if args.robustness in ("both", "mismatch") and min(delays) <= 0:
        raise ValueError("--delays must be > 0 s for the delay-mismatch map (D_hat / D)")
    out = Path(args.out) if args.out else Path("results") / f"margin-{time.strftime('%Y%m%d-%H%M%S')}"
    _validate.writable_dir(out, "--out")

    quiet = args.quiet or False
    t0 = time.perf_counter()
    bar, tick = _bar("margin", quiet)
    try:
        table = margin_table(pairs, inertia, amplitude_deg=amplitude, progress=tick)
    finally:
        bar.close()
    maps: list[RobustnessMap] = []
    if args.robustness in ("both", "scale"):
        bar, tick = _bar("inertia-scale map", quiet)
        try:
            maps.append(inertia_scale_map(names, delays, scale_range=scale_range, horizon_s=horizon, progress=tick))
        finally:
            bar.close()
    if args.robustness in ("both", "mismatch"):
        bar, tick = _bar("delay-mismatch map", quiet)
        try:
            maps.append(delay_mismatch_map(mismatch_names, delays, mismatch_range=mismatch_range, horizon_s=horizon, progress=tick))
        finally:
            bar.close()
    mc = None
    if kind == "random":
        bar, tick = _bar("monte carlo", quiet)
        try:
            mc = monte_carlo(names, delays, n_initial, args.seed, horizon_s=horizon, progress=tick)
        finally:
            bar.close()
    wall = time.perf_counter() - t0

    files = ["margin.md", "margin.json", plot_growth_rates(table, out / "growth_rate.png").name]
    if maps:
        files.append(plot_stability_region(maps, out / "stability_region.png").name)
    if mc is not None:
        files.append(plot_monte_carlo(mc, out / "monte_carlo.png").name)
    text = _report(table, maps, mc, mismatch_skipped=[n for n in names if n not in mismatch_names] if args.robustness in ("both", "mismatch") else [])
    (out / "margin.md").write_text(text + "\n")
    record = {
        "margin_table": table.as_dict(),
        "robustness": {m.kind: m.as_dict() for m in maps},
        "monte_carlo": None if mc is None else mc.as_dict(),
        "wall_s": wall,
    }
    (out / "margin.json").write_text(json.dumps(record, indent=1) + "\n")
    if args.json:
        print(json.dumps(record))
    elif not quiet:
        print(text)
        print(f"\n{wall:.1f} s; wrote {out}/" + ", ".join(files))
    return 0


def _report(table: MarginTable, maps: Sequence[RobustnessMap], mc: MonteCarloResult | None, mismatch_skipped: Sequence[str] = ()) -> str:
    I = "/".join(f"{v:g}" for v in table.inertia)
    parts = [
        "## Lee's delay margin: analytic vs simulated",
        "",
        (
            f"Inertia {I} kg m^2. Analytic D*: linearised loop (quadattitude.margins). Simulated D_c: "
            f"{table.amplitude_deg:g} deg initial rotation about the axis, zero rate; zero of the envelope growth "
            "rate of e_R (peaks per crossover period, slow trend removed), between the two adjacent 1 ms grid delays "
            "of the bracket (stable, unstable), interpolated linearly. The 1 ms zero-order hold adds about 0.5 ms of "
            "effective delay, so D_c sits about 0.5 ms below D*."
        ),
        "",
        table.markdown(),
    ]
    for m in maps:
        title = "Tolerated inertia scale (plant / model)" if m.kind == "inertia_scale" else "Tolerated delay mismatch D_hat / D"
        parts += [
            "",
            f"## {title}",
            "",
            (
                f"Paper's initial condition, converged within {m.horizon_s:g} s (theta < 1 deg, |Omega| < 0.01 rad/s); "
                f"searched in [{m.search_range[0]:g}, {m.search_range[1]:g}]; resolution: {m.resolution}. "
                "A bound is where settling within the horizon stops, which can be before the loop turns unstable: "
                "just outside, an episode may still decay slowly (a longer --horizon widens the region)."
                + (f" Not mapped (no D_hat): {', '.join(mismatch_skipped)}." if m.kind == "delay_mismatch" and mismatch_skipped else "")
            ),
            "",
            m.markdown(),
        ]
    if mc is not None:
        parts += [
            "",
            "## Monte Carlo over initial conditions",
            "",
            (
                f"{mc.n_initial} random initial conditions per cell (seed {mc.seed}; attitude uniform on SO(3), "
                f"|Omega(0)| <= 1 rad/s), D_hat = D, horizon {mc.horizon_s:g} s. Settling statistics over converged episodes."
            ),
            "",
            mc.markdown(),
        ]
    return "\n".join(parts)

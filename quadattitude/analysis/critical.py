"""Lee's simulated critical delay per body axis, next to the analytic margin."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R, Controller, Lee
from ..model import CONTROL_DT, PAPER_INERTIA
from ..sim.loop import run_batch
from ..so3 import exp_so3
from ..runner import MAX_BATCH as _RUNNER_BATCH
from . import checks
from ._common import AXIS_NAMES, ProgressCallback, _axis, _check_points, _gain_pair, _plain
from ._search import _Side, _search
from .envelope import SKIP_PERIODS, envelope_growth_rate
from .margins import crossover_frequency, lee_delay_margin

__all__ = ["CriticalDelay", "critical_delay", "critical_delays"]

#: Episodes per :func:`~quadattitude.run_batch` call at most: this study records whole
#: trajectories (3 doubles per episode and sample), so its bound is memory's, not the runner's
#: (whose batches return metrics only).
TRAJECTORY_BATCH: int = 4 * _RUNNER_BATCH

#: Initial rotation (deg) about one body axis for the critical-delay experiment: small
#: enough that e_R = sin(theta) is linear to 0.13 %, large enough to stay far above noise.
CRITICAL_AMPLITUDE_DEG: float = 5.0
#: Record length of a critical-delay episode, in crossover periods 2 pi / w_c.
CRITICAL_PERIODS: float = 16.0
#: Candidate values evaluated per search and per pass (one run_batch call per pass).
POINTS_PER_PASS: int = 12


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
        for start in range(0, len(pts), TRAJECTORY_BATCH):
            chunk = pts[start : start + TRAJECTORY_BATCH]
            n = _validate.horizon_steps(horizon, control_dt)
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
    checks.small_angle_deg(amplitude_deg)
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
    _check_points(points_per_pass)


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
    ``quadattitude.analysis.margins``, plus the 1 ms zero-order hold and sin(theta).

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

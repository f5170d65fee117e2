"""Lee's delay margin per gain pair and body axis: the table of ``quadattitude margin``, the
simulated critical delay (:mod:`quadattitude.analysis.critical`) beside the analytic margin of
the linearised loop (:func:`~quadattitude.lee_delay_margin`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from numpy.typing import ArrayLike

from .. import _validate
from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R
from ..model import CONTROL_DT, PAPER_INERTIA
from ._common import AXIS_NAMES, ProgressCallback, _axis, _gain_pair
from .critical import CRITICAL_AMPLITUDE_DEG, CRITICAL_PERIODS, POINTS_PER_PASS, CriticalDelay, _check_search_options, _critical

__all__ = ["MarginTable", "margin_table"]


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
    """Lee's analytic delay margin (:func:`~quadattitude.lee_delay_margin`) next to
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

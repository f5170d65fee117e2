"""Tables from sweep results: settling time over delay x inertia scale, per controller."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .sweep import SweepConfig

__all__ = ["SettlingTable", "settling_tables", "tables_markdown", "scale_label"]


def scale_label(scale: Sequence[float]) -> str:
    """'0.8' for a uniform scale, 'sx/sy/sz' per axis."""
    if scale[0] == scale[1] == scale[2]:
        return f"{scale[0]:g}"
    return "/".join(f"{s:g}" for s in scale)


@dataclass
class SettlingTable:
    """Median settling time (s) over initial conditions, NaN where none converged."""

    title: str
    delays: list[float]
    scales: list[str]
    median: NDArray[np.float64]
    converged: NDArray[np.int64]
    total: NDArray[np.int64]

    def cell(self, i: int, j: int) -> str:
        if self.total[i, j] == 0:
            return ""
        if self.converged[i, j] == 0:
            return "-"
        text = f"{self.median[i, j]:.2f}"
        if self.total[i, j] > 1:
            text += f" ({self.converged[i, j]}/{self.total[i, j]})"
        return text

    def markdown(self) -> str:
        head = "| D (s) \\ scale | " + " | ".join(self.scales) + " |"
        rule = "|---|" + "---|" * len(self.scales)
        body = [
            f"| {d:g} | " + " | ".join(self.cell(i, j) for j in range(len(self.scales))) + " |"
            for i, d in enumerate(self.delays)
        ]
        return "\n".join([f"**{self.title}**", "", head, rule, *body])


def settling_tables(rows: Iterable[Mapping[str, str]], config: SweepConfig) -> list[SettlingTable]:
    """One table per controller (and per delay mismatch when there are several, and per
    scenario when there are several), ordered by scenario, controller, then D_hat / D.

    ``rows`` may be any iterable (e.g. :func:`~quadattitude.harness.store.iter_results`
    streaming a results.csv in completion order): only the settling times are kept, so
    memory grows with the converged episodes' floats, not with the rows.
    """
    delays = np.array([float(d) for d in config.delays])
    labels = [scale_label(s) for s in config.inertia_scales]
    index = {label: j for j, label in enumerate(labels)}
    shape = (len(delays), len(labels))
    scenarios = list(config.scenarios_by_name())
    cells: dict[tuple[int, int, float, str], tuple[np.ndarray, np.ndarray, dict[tuple[int, int], list[float]]]] = {}
    many_mismatch = len(config.delay_mismatch) > 1
    for r in rows:
        ratio = -1.0
        if r["delay_model"] and many_mismatch:
            ratio = round(float(r["delay_model"]) / float(r["delay"]), 3) if float(r["delay"]) else 1.0
        key = (scenarios.index(r["scenario"]) if r["scenario"] in scenarios else len(scenarios), config.controllers.index(r["controller"]), ratio, r["scenario"])
        if key not in cells:
            cells[key] = (np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64), {})
        conv, total, times = cells[key]
        i = int(np.argmin(np.abs(delays - float(r["delay"]))))
        j = index[scale_label((float(r["inertia_scale_x"]), float(r["inertia_scale_y"]), float(r["inertia_scale_z"])))]
        total[i, j] += 1
        if r["converged"] == "true":
            conv[i, j] += 1
            times.setdefault((i, j), []).append(float(r["settling_time"]))
    tables = []
    for key in sorted(cells):
        _, c_i, ratio, scenario = key
        conv, total, times = cells[key]
        med = np.full(shape, np.nan)
        for (i, j), ts in times.items():
            med[i, j] = float(np.median(ts))
        title = config.controllers[c_i]
        if len(config.scenarios) > 1:
            title += f" in {scenario}"
        if ratio >= 0:
            title += f", D_hat/D = {ratio:.3g}"
        tables.append(SettlingTable(title, list(delays), labels, med, conv, total))
    return tables


def tables_markdown(tables: list[SettlingTable], config: SweepConfig) -> str:
    ic = "the paper's initial condition" if config.initial == "paper" else f"{config.n_initial} random initial conditions (seed {config.seed}; cells: median (converged/total))"
    # --set options, after the --gains shorthand they override
    options = "".join(f" {name}: " + ", ".join(f"{k} = {v}" for k, v in opts) + ";" for name, opts in config.controller_options)
    scenarios = config.scenarios_by_name()
    if list(scenarios) == ["paper"]:
        band = "theta < 1 deg and |Omega| < 0.01 rad/s until the end"
    else:
        band = "each scenario's success band and rule: " + "; ".join(f"{w.name} {w.band_text}" for w in scenarios.values())
    lines = [
        "# Sweep summary",
        "",
        f"Settling time in s ({band}; horizon {config.horizon:g} s); "
        f"'-' = did not converge. Gains k_R = {config.k_R:g}, k_Omega = {config.k_Omega:g};"
        f"{options} {ic}. Inertia scale = plant inertia / controller model inertia.",
        "",
    ]
    for t in tables:
        lines += [t.markdown(), ""]
    return "\n".join(lines)


def scenario_summary(rows: Iterable[Mapping[str, str]], config: SweepConfig) -> str:
    """Per scenario x controller x delay: converged / total, diverged, median settling time (s).

    Settling is judged against each scenario's own success band (recorded in the rows).
    ``rows`` may be any iterable; only counts and settling times are kept.
    """
    counts: dict[tuple[str, str, float], list[int]] = {}
    times: dict[tuple[str, str, float], list[float]] = {}
    for r in rows:
        key = (r["scenario"], r["controller"], round(float(r["delay"]), 9))
        c = counts.setdefault(key, [0, 0])
        c[0] += 1
        c[1] += r["diverged"] == "true"
        if r["converged"] == "true":
            times.setdefault(key, []).append(float(r["settling_time"]))
    delays = sorted({k[2] for k in counts})
    head = "| scenario | band (deg, rad/s, dwell s) | controller | " + " | ".join(f"D = {d:g} s: converged, median settling (s)" for d in delays) + " |"
    lines = [head, "|---|---|---|" + "---|" * len(delays)]
    scenarios = config.scenarios_by_name()
    for scenario in scenarios.values():
        for name in config.controllers:
            out = []
            for d in delays:
                n, div = counts.get((scenario.name, name, d), [0, 0])
                conv = times.get((scenario.name, name, d), [])
                med = f"{float(np.median(conv)):.2f}" if conv else "-"
                out.append(f"{len(conv)}/{n}{f' ({div} diverged)' if div else ''}, {med}")
            dwell = "to the end" if scenario.success_dwell_s is None else f"{scenario.success_dwell_s:g}"
            lines.append(f"| {scenario.name} | {scenario.success_angle_deg:g}, {scenario.success_rate_rad_s:g}, {dwell} | {name} | " + " | ".join(out) + " |")
    return "\n".join(lines)

"""Tables from sweep results: settling time over delay x inertia scale, per controller."""

from __future__ import annotations

from collections.abc import Sequence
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


def settling_tables(rows: list[dict[str, str]], config: SweepConfig) -> list[SettlingTable]:
    """One table per controller (and per delay mismatch when there are several)."""
    delays = [float(d) for d in config.delays]
    labels = [scale_label(s) for s in config.inertia_scales]
    keys: dict[tuple[str, str], list[dict[str, str]]] = {}
    for r in rows:
        mism = ""
        if r["delay_model"] and len(config.delay_mismatch) > 1:
            ratio = float(r["delay_model"]) / float(r["delay"]) if float(r["delay"]) else 1.0
            mism = f", D_hat/D = {ratio:.3g}"
        if len(config.scenarios) > 1:
            mism = f" in {r['scenario']}" + mism
        keys.setdefault((r["controller"], mism), []).append(r)
    # rows come sorted by episode id: scenario, then controller, then D_hat order
    tables = []
    for (name, mism), rs in keys.items():
        shape = (len(delays), len(labels))
        times: dict[tuple[int, int], list[float]] = {}
        conv = np.zeros(shape, dtype=np.int64)
        total = np.zeros(shape, dtype=np.int64)
        for r in rs:
            i = int(np.argmin(np.abs(np.array(delays) - float(r["delay"]))))
            s = (float(r["inertia_scale_x"]), float(r["inertia_scale_y"]), float(r["inertia_scale_z"]))
            j = labels.index(scale_label(s))
            total[i, j] += 1
            if r["converged"] == "true":
                conv[i, j] += 1
                times.setdefault((i, j), []).append(float(r["settling_time"]))
        med = np.full(shape, np.nan)
        for (i, j), ts in times.items():
            med[i, j] = float(np.median(ts))
        tables.append(SettlingTable(f"{name}{mism}", delays, labels, med, conv, total))
    return tables


def tables_markdown(tables: list[SettlingTable], config: SweepConfig) -> str:
    ic = "the paper's initial condition" if config.initial == "paper" else f"{config.n_initial} random initial conditions (seed {config.seed}; cells: median (converged/total))"
    # --set options, after the --gains shorthand they override
    options = "".join(f" {name}: " + ", ".join(f"{k} = {v}" for k, v in opts) + ";" for name, opts in config.controller_options)
    worlds = config.worlds()
    if list(worlds) == ["paper"]:
        band = "theta < 1 deg and |Omega| < 0.01 rad/s"
    else:
        band = "each scenario's success band: " + "; ".join(
            f"{w.name} theta < {w.success_angle_deg:g} deg, |Omega| < {w.success_rate_rad_s:g} rad/s" for w in worlds.values()
        )
    lines = [
        "# Sweep summary",
        "",
        f"Settling time in s ({band} until t = {config.horizon:g} s); "
        f"'-' = did not converge. Gains k_R = {config.k_R:g}, k_Omega = {config.k_Omega:g};"
        f"{options} {ic}. Inertia scale = plant inertia / controller model inertia.",
        "",
    ]
    for t in tables:
        lines += [t.markdown(), ""]
    return "\n".join(lines)


def scenario_summary(rows: list[dict[str, str]], config: SweepConfig) -> str:
    """Per scenario x controller x delay: converged / total, diverged, median settling time (s).

    Settling is judged against each scenario's own success band (recorded in the rows).
    """
    cells: dict[tuple[str, str, float], list[dict[str, str]]] = {}
    for r in rows:
        cells.setdefault((r["scenario"], r["controller"], float(r["delay"])), []).append(r)
    delays = sorted({k[2] for k in cells})
    head = "| scenario | band (deg, rad/s) | controller | " + " | ".join(f"D = {d:g} s: converged, median settling (s)" for d in delays) + " |"
    lines = [head, "|---|---|---|" + "---|" * len(delays)]
    worlds = config.worlds()
    for world in worlds.values():
        for name in config.controllers:
            out = []
            for d in delays:
                rs = cells.get((world.name, name, d), [])
                conv = [float(r["settling_time"]) for r in rs if r["converged"] == "true"]
                div = sum(r["diverged"] == "true" for r in rs)
                med = f"{float(np.median(conv)):.2f}" if conv else "-"
                out.append(f"{len(conv)}/{len(rs)}{f' ({div} diverged)' if div else ''}, {med}")
            lines.append(f"| {world.name} | {world.success_angle_deg:g}, {world.success_rate_rad_s:g} | {name} | " + " | ".join(out) + " |")
    return "\n".join(lines)

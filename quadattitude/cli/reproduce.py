"""``quadattitude reproduce``: the paper's Figs. 1-3 at D = 0.1 s and its claims table."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .. import _validate
from . import _common as c

__all__ = ["add_parser", "run", "CLAIM_DELAYS"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    r = sub.add_parser("reproduce", help="the paper's Figs. 1-3 at D = 0.1 s and its claims table")
    c.add_gains(r)
    c.add_set(r)
    c.add_out(r, "reproduce")
    c.add_force(r, "the figures and claims.md in --out")
    c.add_quiet(r)
    return r


CLAIM_DELAYS = (0.05, 0.1, 0.2, 0.3)
#: The figures ``plot_paper_figures`` writes into --out.
FIGURES = ("fig1_attitude.png", "fig2_angular_velocity.png", "fig3_control_input.png")


def run(a: argparse.Namespace) -> int:
    from ..sim import simulate
    from ..plots import plot_paper_figures

    controllers = ("lee", "predictor")
    per_controller = c.controller_options(a, controllers, "the controllers reproduce runs")
    out = Path(a.out) if a.out else c.timestamped("reproduce")
    c.refuse_existing([out / name for name in (*FIGURES, "claims.md")], a.force)
    _validate.writable_dir(out, "--out")
    bar = c.Progress("reproduce", a.quiet, unit=" episodes")
    results: dict[tuple[str, float], Any] = {}
    total = len(CLAIM_DELAYS) * len(controllers)
    try:
        for i, (d, name) in enumerate((d, name) for d in CLAIM_DELAYS for name in controllers):
            results[(name, d)] = simulate(name, d, 10.0, **per_controller.get(name, {}))
            bar(i + 1, total)
    finally:
        bar.close()
    plot_paper_figures({name: results[(name, 0.1)] for name in controllers}, out, 0.1)
    lines = [
        "# Paper claims (section 5), measured",
        "",
        "Paper: the predictor converges to (I, 0) within 5 s for D = 0.05, 0.1, 0.2, 0.3 s; Lee fails at D = 0.1 s.",
        "",
        "| D (s) | " + " | ".join(f"{name} converged | {name} settling (s)" for name in controllers) + " |",
        "|---|" + "---|---|" * len(controllers),
    ]
    for d in CLAIM_DELAYS:
        cells = []
        for name in controllers:
            m = results[(name, d)].metrics()
            cells += ["yes" if m.converged else ("no (diverged)" if m.diverged else "no"), f"{m.settling_time:.3f}" if m.converged else "-"]
        lines.append(f"| {d:g} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    from .._atomic import write_text_atomic

    write_text_atomic(out / "claims.md", text + "\n")
    if not a.quiet:
        print(text)
        print(f"wrote {out}/fig1_attitude.png, fig2_angular_velocity.png, fig3_control_input.png, claims.md")
    return 0



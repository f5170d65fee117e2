"""``quadattitude margin``: Lee's delay margin (analytic vs simulated), robustness maps, Monte Carlo.

The computations are :mod:`quadattitude.analysis`; this module parses, runs them and writes
``margin.md``, ``margin.json`` and the figures.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .. import _validate
from ..analysis import ProgressCallback, checks
from ..analysis.critical import CRITICAL_AMPLITUDE_DEG
from ..analysis.lee_margins import MarginTable, margin_table
from ..analysis.montecarlo import MonteCarloResult, monte_carlo
from ..analysis.robustness import RobustnessMap, delay_mismatch_map, inertia_scale_map
from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R, controller_spec
from ..harness.grid import parse_gain_pair
from ..model import CONTROL_DT, PAPER_INERTIA
from . import _common as c

__all__ = ["add_parser", "run", "add_margin_parser", "cmd_margin"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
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
    # not the other commands' --gains (one pair for every controller): here the pairs are the
    # subject of the margin table; --gains stays as an alias
    m.add_argument("--gain-pairs", "--gains", dest="gain_pairs", action="append", nargs="+", default=None, metavar="K_R,K_OMEGA",
                   help="Lee gain pairs of the margin table beside the default 2,1.5; repeatable and several per flag, e.g. --gain-pairs 1,1 4,2")
    m.add_argument("--inertia", default=None, metavar="IXX,IYY,IZZ", help="plant principal moments in kg m^2 for the margin table (default: the paper's 0.082,0.0845,0.1377)")
    m.add_argument("--amplitude-deg", type=float, default=CRITICAL_AMPLITUDE_DEG, help="initial rotation about each axis for the critical delay (default 5)")
    m.add_argument("--robustness", nargs="?", const="both", default=None, choices=("both", "scale", "mismatch"),
                   help="also map the tolerated inertia scale and/or delay mismatch per delay (default when given: both)")
    c.add_controllers(m, "predictor,predictor-omega,lee", " of the robustness maps and Monte Carlo (lee has no mismatch map)")
    m.add_argument("--scenario", default="paper", help="the scenario of the robustness maps and Monte Carlo: a named scenario or a TOML file (default: paper)")
    c.add_set(m)
    c.add_plugins(m)
    c.add_delays(m)
    m.add_argument("--scale-range", default="0.1,10", help="inertia-scale search range low,high (default 0.1,10)")
    m.add_argument("--mismatch-range", default="0,5", help="D_hat / D search range low,high (default 0,5)")
    c.add_initial(m, "'random:N' runs a Monte Carlo over N random initial conditions per cell (default: paper, no Monte Carlo)")
    c.add_horizon(m)
    c.add_executor(m)
    c.add_out(m, "margin")
    c.add_force(m, "margin.md, margin.json and the figures in --out")
    m.add_argument("--json", action="store_true", help="print the results as JSON instead of tables")
    c.add_quiet(m)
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
    from ..harness.grid import parse_numbers

    values = parse_numbers(text, name)
    if len(values) != 2 or ":" in text:
        raise ValueError(f"{name} must be low,high, got {text!r}")
    return values[0], values[1]


def _bar(label: str, quiet: bool) -> tuple[Any, ProgressCallback]:
    bar = c.Progress(label, quiet, unit="")  # thousandths of the work: a bare percentage
    return bar, lambda f: bar(round(1000 * min(max(f, 0.0), 1.0)), 1000)


def run(args: argparse.Namespace) -> int:
    """Run the ``margin`` command: tables on stdout (or JSON), files in ``--out``."""
    from ..harness.grid import parse_initial, parse_numbers

    pairs: list[tuple[float, float]] = [(DEFAULT_K_R, DEFAULT_K_OMEGA)]
    for group in args.gain_pairs or []:
        for text in group:
            for item in str(text).split():
                p = parse_gain_pair(item, "--gain-pairs")
                if p not in pairs:
                    pairs.append(p)
    inertia = PAPER_INERTIA
    if args.inertia is not None:
        inertia = _validate.inertia(_moments(args.inertia), "--inertia")
    amplitude = checks.small_angle_deg(args.amplitude_deg)
    kind, n_initial = parse_initial(args.initial)
    plugins = c.load_plugins(args)
    names = checks.controller_names(c.split_names(args.controllers)) if (args.robustness or kind == "random") else ()
    delays: tuple[float, ...] = ()
    if args.robustness or kind == "random":
        delays = checks.delay_grid(parse_numbers(args.delays, "--delays"), CONTROL_DT, "--delays")
    horizon = checks.horizon(args.horizon, CONTROL_DT, "--horizon")
    scale_range = checks.scale_range(_pair_of_numbers(args.scale_range, "--scale-range"), "--scale-range")
    mismatch_range = checks.mismatch_range(_pair_of_numbers(args.mismatch_range, "--mismatch-range"), "--mismatch-range")
    mismatch_names = tuple(n for n in names if controller_spec(n).compensates_delay)
    from ..harness.grid import parse_set

    if args.set_options and not names:
        raise ValueError("--set sets options of the --controllers of --robustness or --initial random:N; neither was given")
    options = parse_set(args.set_options, names)
    from ..plant.scenario import scenario as as_scenario

    scenario = as_scenario(args.scenario)
    if args.robustness in ("both", "mismatch") and not mismatch_names:
        raise ValueError("--robustness mismatch needs a controller with a model delay (predictor, predictor-omega) in --controllers")
    if args.robustness in ("both", "mismatch") and min(delays) <= 0:
        raise ValueError("--delays must be > 0 s for the delay-mismatch map (D_hat / D)")
    out = Path(args.out) if args.out else c.timestamped("margin")
    c.refuse_existing([out / n for n in ("margin.md", "margin.json", "growth_rate.png", "stability_region.png", "monte_carlo.png")], args.force)
    kind_exec, address, jobs = c.executor_choice(args)
    _validate.writable_dir(out, "--out")

    quiet = args.quiet or False
    t0 = time.perf_counter()
    bar, tick = _bar("margin", quiet)
    try:
        table = margin_table(pairs, inertia, amplitude_deg=amplitude, progress=tick)
    finally:
        bar.close()
    from ..runner import episode_executor

    maps: list[RobustnessMap] = []
    mc = None
    # the batched modes (maps, Monte Carlo) run on the executor; the margin table is bisections
    with contextlib.ExitStack() as stack:
        executor = None
        if names:
            executor = stack.enter_context(episode_executor(names, plugins, jobs=jobs, kind=kind_exec, ray_address=address))
        if args.robustness in ("both", "scale"):
            bar, tick = _bar("inertia-scale map", quiet)
            try:
                maps.append(inertia_scale_map(names, delays, scale_range=scale_range, horizon_s=horizon, progress=tick, controller_options=options,
                                              scenario=scenario, executor=executor))
            finally:
                bar.close()
        if args.robustness in ("both", "mismatch"):
            bar, tick = _bar("delay-mismatch map", quiet)
            try:
                maps.append(delay_mismatch_map(mismatch_names, delays, mismatch_range=mismatch_range, horizon_s=horizon, progress=tick,
                                               controller_options={n: o for n, o in options.items() if n in mismatch_names}, scenario=scenario,
                                               executor=executor))
            finally:
                bar.close()
        if kind == "random":
            bar, tick = _bar("monte carlo", quiet)
            try:
                mc = monte_carlo(names, delays, n_initial, args.seed, horizon_s=horizon, progress=tick, controller_options=options, scenario=scenario,
                                 executor=executor)
            finally:
                bar.close()
    wall = time.perf_counter() - t0

    from ..plots.stability import plot_growth_rates, plot_monte_carlo, plot_stability_region  # matplotlib: only now

    files = ["margin.md", "margin.json", "growth_rate.png"]
    plot_growth_rates(table, out / "growth_rate.png")
    if maps:
        plot_stability_region(maps, out / "stability_region.png")
        files.append("stability_region.png")
    if mc is not None:
        plot_monte_carlo(mc, out / "monte_carlo.png")
        files.append("monte_carlo.png")
    text = _report(table, maps, mc, mismatch_skipped=[n for n in names if n not in mismatch_names] if args.robustness in ("both", "mismatch") else [],
                   band=(scenario.success_angle_deg, scenario.success_rate_rad_s))
    if scenario.name != "paper":
        text = f"Robustness maps and Monte Carlo in the scenario {scenario.name} ({scenario.description}); success band {scenario.band_text}.\n\n" + text
    from .._atomic import write_text_atomic

    write_text_atomic(out / "margin.md", text + "\n")
    record = {
        "margin_table": table.as_dict(),
        "robustness": {m.kind: m.as_dict() for m in maps},
        "monte_carlo": None if mc is None else mc.as_dict(),
        "scenario": scenario.as_dict(),
        "wall_s": wall,
    }
    write_text_atomic(out / "margin.json", json.dumps(record, indent=1) + "\n")
    if args.json:
        print(json.dumps(record))
    elif not quiet:
        print(text)
        print(f"\n{wall:.1f} s; wrote {out}/" + ", ".join(files))
    return 0


def _report(
    table: MarginTable, maps: Sequence[RobustnessMap], mc: MonteCarloResult | None, mismatch_skipped: Sequence[str] = (),
    band: tuple[float, float] = (1.0, 0.01),
) -> str:
    I = "/".join(f"{v:g}" for v in table.inertia)
    parts = [
        "## Lee's delay margin: analytic vs simulated",
        "",
        (
            f"Inertia {I} kg m^2. Analytic D*: linearised loop (quadattitude.analysis.margins). Simulated D_c: "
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
                f"Paper's initial condition, converged within {m.horizon_s:g} s (theta < {band[0]:g} deg, |Omega| < {band[1]:g} rad/s); "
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


#: The names of the ``margin`` command before the CLI became a package.
add_margin_parser = add_parser
cmd_margin = run

"""``quadattitude sweep``: the grid of episodes, its CSV, summary and heatmap."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from . import _common as c

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    s = sub.add_parser("sweep", help="run a grid of episodes (default: the standard 84-episode grid)")
    c.add_controllers(s, "lee,predictor")
    s.add_argument("--scenarios", default="paper", help="comma list of scenarios: names (quadattitude scenarios) or TOML files (default: paper)")
    c.add_set(s)
    c.add_plugins(s)
    c.add_delays(s)
    s.add_argument("--inertia-scales", default="0.7:1.3:0.1", help="plant/model inertia scale: numbers, ranges, or per-axis sx/sy/sz (default: 0.7:1.3:0.1)")
    s.add_argument("--delay-mismatch", default="1", help="D_hat / D for the controllers that compensate a delay (default: 1)")
    c.add_initial(s)
    c.add_gains(s)
    s.add_argument("--tuned", action="append", default=[], metavar="FILE",
                   help="tuned.json of quadattitude tune: that controller runs with its tuned options at each delay (repeatable, one per controller)")
    c.add_horizon(s)
    c.add_executor(s)
    s.add_argument("--start-method", default="fork", choices=("fork", "spawn", "forkserver"),
                   help="how worker processes start (default fork; spawn re-imports the package and the plugins)")
    c.add_out(s, "sweep")
    s.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out (damaged CSV lines are set aside in results.damaged.txt and rerun)")
    c.add_force(s, "a sweep or its files (config.json, results.csv, summary.md, heatmap_settling.png) already in --out")
    c.add_quiet(s)
    return s


def _load_plotting() -> None:
    """Import matplotlib, the heatmap's module and the fonts: done while sweep workers compute
    (the figures load lazily, so the heatmap is imported here by name)."""
    from ..plots import plot_settling_heatmaps, warm_up  # noqa: F401  (loaded now, drawn after the sweep)

    warm_up()


def _tuned(paths: list[str], scenarios: tuple[str, ...]) -> tuple[Any, ...]:
    from ..harness.tuned import check_tuned_scenario, load_tuned
    from ..plant.scenario import scenario as as_scenario

    out = []
    for path in paths:
        data = load_tuned(path)
        if len(scenarios) != 1:
            raise ValueError(f"--tuned {path}: tuned options belong to one scenario; run the sweep in that --scenarios alone")
        check_tuned_scenario(data, path, as_scenario(scenarios[0]))
        out.append((data["controller"], tuple((e["delay_s"], e["options"]) for e in data["delays"])))
    if len({name for name, _ in out}) != len(out):
        raise ValueError("--tuned: two files tune the same controller")
    return tuple(out)


def run(a: argparse.Namespace) -> int:
    from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R
    from ..harness.grid import parse_inertia_scales, parse_initial, parse_numbers, parse_set
    from ..harness.lock import OutputLock
    from ..harness.sweep import SweepConfig, check_output

    if a.resume and a.out is None:
        raise ValueError("--resume needs --out DIR, the directory of the sweep to finish")
    plugins = c.load_plugins(a)
    controllers = c.split_names(a.controllers)
    k_R, k_O = c.gains(a.gains) or (DEFAULT_K_R, DEFAULT_K_OMEGA)
    kind, n_ic = parse_initial(a.initial)
    config = SweepConfig(
        controllers=controllers,
        delays=tuple(parse_numbers(a.delays, "--delays")),
        inertia_scales=tuple(parse_inertia_scales(a.inertia_scales)),
        delay_mismatch=tuple(parse_numbers(a.delay_mismatch, "--delay-mismatch")),
        initial=kind,
        n_initial=n_ic,
        seed=a.seed,
        horizon=a.horizon,
        k_R=k_R,
        k_Omega=k_O,
        controller_options=parse_set(a.set_options, controllers),
        plugins=plugins,
        scenarios=c.split_names(a.scenarios, "--scenarios"),
        tuned=_tuned(a.tuned, c.split_names(a.scenarios, "--scenarios")),
    )
    config.prepare()
    out = Path(a.out) if a.out else c.timestamped("sweep")
    executor, address, jobs = c.executor_choice(a)
    check_output(out, a.resume, a.force)
    bar = c.Progress("sweep", a.quiet)
    t0 = time.perf_counter()
    with OutputLock(out):  # held until the reports are written, not only while episodes run
        return _sweep_and_report(a, config, out, (executor, address, jobs), bar, t0)


def _sweep_and_report(a: argparse.Namespace, config: Any, out: Path, where: tuple[str, str | None, int | None], bar: c.Progress, t0: float) -> int:
    from ..harness.report import scenario_summary, settling_tables, tables_markdown
    from ..harness.store import iter_results
    from ..harness.sweep import sweep_in_held

    try:
        executor, address, jobs = where
        csv_path = sweep_in_held(config, out, jobs=jobs, resume=a.resume, progress=bar, while_waiting=_load_plotting,
                              start_method=a.start_method, force=a.force, notify=c.notice, executor=executor, ray_address=address)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    # the tables stream the CSV: memory does not grow with the number of episodes
    tables = settling_tables(iter_results(csv_path), config)
    n_rows = int(sum(t.total.sum() for t in tables))
    text = tables_markdown(tables, config)
    if len(config.scenarios) > 1:
        text += "\n\n## Per scenario\n\n" + scenario_summary(iter_results(csv_path), config)
    from .._atomic import write_text_atomic

    write_text_atomic(out / "summary.md", text + "\n")
    from ..plots import plot_settling_heatmaps  # matplotlib: loaded while workers ran

    heat = {t.title: t.median for t in tables}
    plot_settling_heatmaps(heat, list(config.delays), tables[0].scales, out / "heatmap_settling.png")
    if not a.quiet:
        print(text)
        how = f"{jobs} job(s)" if executor == "local" else ("Ray" if jobs is None else f"{jobs} Ray task(s) at once")
        print(f"{n_rows} episodes in {wall:.2f} s with {how}; wrote {out}/results.csv, config.json, summary.md, heatmap_settling.png")
    return 0

"""``quadattitude bench``: the benchmark suite in one command, and its score card."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from . import _common as c

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    b = sub.add_parser(
        "bench",
        help="run the benchmark suite (quadattitude-bench/2) and write its score card",
        description="Run the versioned benchmark suite: every controller x scenario x delay from the same random "
        "initial conditions and noise streams, then score it (success rate with 95 % Wilson interval, median settling time with its "
        "interval, RMS error mean and CVaR0.5, steady time in band and RMS error, effort, saturation), rank the entries by "
        "paired sign tests (ties marked) and show each scenario's perfect-knowledge ceiling, into scorecard.md, scorecard.json "
        "and scorecard.png. "
        "Default suite quadattitude-bench/2: controllers lee,lee-i,pd,pd-i,px4,predictor,predictor-omega,predictor-lag,predictor-dob, "
        "each with its options tuned per ranked scenario and delay (shipped with the package); scenarios paper (the reproduction, not "
        "ranked), rotors, realistic (ranked: they have actuator limits); D = 0.05..0.30 s; 64 starts.",
    )
    b.add_argument("--suite", default="quadattitude-bench/2",
                   help="the suite by id: quadattitude-bench/2 (default) or quadattitude-bench/1, the first suite (short: 2, 1)")
    b.add_argument("--quick", action="store_true", help="the suite's reduced variant, <id>-quick (suite 2: D = 0.1, 0.3 s; 8 starts per cell; 432 episodes)")
    b.add_argument("--untuned", action="store_true", help="run every entry without a --tuned file with its defaults, not with the suite's tuned options")
    b.add_argument("--controllers", default=None, help="comma list of registered controllers instead of the suite's (id becomes +custom); see --plugin")
    b.add_argument("--scenarios", default=None, help="comma list of scenarios or TOML files instead of the suite's (id becomes +custom)")
    b.add_argument("--delays", default=None, help="delays D in s instead of the suite's: comma list and start:stop:step ranges (id becomes +custom)")
    b.add_argument("--initial", default=None, help="'random:N' starts per cell instead of the suite's (suite 2: 64, 8 with --quick) (id becomes +custom)")
    b.add_argument("--seed", type=c.nonnegative_int, default=None, help="seed of the starts and the scenarios' noise (default 0; another seed makes the id +custom)")
    b.add_argument("--tuned", action="append", default=[], metavar="FILE",
                   help="tuned.json of quadattitude tune: its controller runs with the tuned options, per delay, in the scenario it was tuned for (repeatable)")
    c.add_plugins(b)
    c.add_executor(b)
    c.add_out(b, "bench")
    b.add_argument("--resume", action="store_true", help="finish an interrupted bench run in --out")
    c.add_force(b, "a bench run already in --out")
    c.add_quiet(b, "no progress bar or table (the files are still written)")
    return b


def suite_from_args(a: argparse.Namespace) -> Any:
    """The suite the options ask for: --quick or the standard one, with any axes replaced."""
    from ..harness.grid import parse_initial, parse_numbers
    from ..harness.suites import suite_by_id

    suite = suite_by_id(a.suite, quick=a.quick)
    n = None
    if a.initial is not None:
        kind, n = parse_initial(a.initial)
        if kind != "random":
            raise ValueError(f"--initial {a.initial}: the benchmark runs from random:N initial conditions")
    return suite.with_changes(
        controllers=c.split_names(a.controllers) if a.controllers is not None else None,
        scenarios=c.split_names(a.scenarios, "--scenarios") if a.scenarios is not None else None,
        delays_s=tuple(parse_numbers(a.delays, "--delays")) if a.delays is not None else None,
        n_initial=n,
        seed=a.seed,
    )


def run(a: argparse.Namespace) -> int:
    from ..harness.lock import OutputLock
    from ..harness.sweep import check_output

    if a.resume and a.out is None:
        raise ValueError("--resume needs --out DIR, the directory of the bench run to finish")
    plugins = c.load_plugins(a)
    suite = suite_from_args(a)
    out = Path(a.out) if a.out else c.timestamped("bench")
    check_output(out, a.resume, a.force, "bench run")
    executor, address, jobs = c.executor_choice(a)
    bars: dict[str, c.Progress] = {}

    def progress(scenario: str, done: int, total: int) -> None:
        if scenario not in bars:
            for bar in bars.values():
                bar.close()
            bars[scenario] = c.Progress(f"bench {scenario}", a.quiet)
        bars[scenario](done, total)

    t0 = time.perf_counter()
    with OutputLock(out):  # held until the card's files are written
        return _bench_and_report(a, suite, out, plugins, (executor, address, jobs), bars, progress, t0)


def _bench_and_report(a: argparse.Namespace, suite: Any, out: Path, plugins: Any, where: tuple[str, str | None, int | None],
                      bars: dict, progress: Any, t0: float) -> int:
    from ..harness.bench import bench_in_held

    executor, address, jobs = where
    try:
        card = bench_in_held(suite, out, tuned_paths=a.tuned, plugins=plugins, jobs=jobs, resume=a.resume, progress=progress,
                         force=a.force, notify=c.notice, executor=executor, ray_address=address, use_packaged=not a.untuned)
    finally:
        for bar in bars.values():
            bar.close()
    wall = time.perf_counter() - t0
    text = card.markdown()
    from .._atomic import write_text_atomic

    write_text_atomic(out / "scorecard.md", text + "\n")
    write_text_atomic(out / "scorecard.json", json.dumps(card.as_dict(), indent=1) + "\n")
    from ..plots import plot_scorecard

    plot_scorecard(card, out / "scorecard.png")
    if not a.quiet:
        print(text)
        how = f"{jobs} job(s)" if executor == "local" else ("Ray" if jobs is None else f"{jobs} Ray task(s) at once")
        print(f"{suite.n_episodes} episodes in {wall:.1f} s with {how}; wrote {out}/scorecard.md, scorecard.json, scorecard.png")
    return 0

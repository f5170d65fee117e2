"""``quadattitude tune-suite``: every entry of a bench suite tuned for each ranked scenario, with one budget rule."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from . import _common as c

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    t = sub.add_parser(
        "tune-suite",
        help="tune every entry of a bench suite for each of its ranked scenarios and delays, alike (needs quadattitude[tune])",
        description="One quadattitude tune run per ranked scenario and entry of the suite, all with the same budget per searched option (or the same flat budget), starts, seed and "
        "robust objective, into OUT/runs/<entry>-<scenario>/; the tuned files are copied to OUT/<entry>-<scenario>.json (what "
        "quadattitude/tuned/bench-2 ships) and OUT/tune-suite.json records the plan and each run's time. --resume goes on "
        "after a kill (finished runs are kept, a killed one replays its evaluations.jsonl) and, under the same cma version, ends at the same files.",
    )
    t.add_argument("--suite", default="quadattitude-bench/2", help="the suite by id (default quadattitude-bench/2; short: 2)")
    t.add_argument("--controllers", default=None, help="comma list: tune only these entries of the suite")
    budget = t.add_mutually_exclusive_group()
    budget.add_argument("--budget-per-option", type=c.positive_int, default=None, metavar="N",
                        help="candidate evaluations per scenario, entry and delay per searched option of the entry "
                        "(default 15, the shipped files': 30 for two options, 60 for four)")
    budget.add_argument("--budget", type=c.positive_int, default=None,
                        help="instead: a flat number of candidate evaluations per scenario, entry and delay, whatever the entry's options")
    t.add_argument("--no-keep-start", dest="keep_start", action="store_false",
                   help="start each delay's search from its CMA-ES draws alone, without the delay's start in its first generation")
    c.add_initial(t, "'random:N': the tuning starts every candidate runs from (default random:16, the suite's)")
    t.set_defaults(initial="random:16")
    c.add_executor(t)
    c.add_out(t, "tune-suite")
    t.add_argument("--resume", action="store_true", help="finish the tune-suite run in --out")
    c.add_quiet(t, "no progress bar")
    return t


def run(a: argparse.Namespace) -> int:
    from ..harness.grid import parse_initial
    from ..runner import episode_executor
    from ..harness.lock import OutputLock
    from ..harness.suites import suite_by_id
    from ..harness.tune import require_cma
    from ..harness.tune_suite import suite_runs, tune_suite

    suite = suite_by_id(a.suite)
    kind, n = parse_initial(a.initial)
    if kind != "random":
        raise ValueError(f"--initial {a.initial}: tuning runs from random:N initial conditions")
    only = c.split_names(a.controllers) if a.controllers is not None else None
    if only:
        unknown = [x for x in only if x not in suite.controllers]
        if unknown:
            raise ValueError(f"--controllers: {', '.join(unknown)} not in suite {suite.suite_id} ({', '.join(suite.controllers)})")
    require_cma()
    runs = suite_runs(suite, only)
    if a.resume and a.out is None:
        raise ValueError("--resume needs --out DIR, the directory of the tune-suite run to finish")
    out = Path(a.out) if a.out else c.timestamped("tune-suite")
    if a.resume and not (out / "tune-suite.json").is_file():
        raise ValueError(f"--resume: {out / 'tune-suite.json'} does not exist; nothing to resume")
    executor_kind, address, jobs = c.executor_choice(a)
    bars: dict[str, c.Progress] = {}

    def progress(key: str, done: int, total: int) -> None:
        if key not in bars:
            for bar in bars.values():
                bar.close()
            bars[key] = c.Progress(f"tune {key}", a.quiet, unit=" evaluations")
        bars[key](done, total)

    t0 = time.perf_counter()
    with OutputLock(out):
        try:
            with episode_executor(list(suite.controllers), (), jobs=jobs, kind=executor_kind, ray_address=address) as executor:
                record = tune_suite(suite, out, budget=a.budget, budget_per_option=a.budget_per_option, keep_start=a.keep_start,
                                    n_initial=n, seed=a.seed, resume=a.resume,
                                    executor=executor, only=only, progress=progress, notify=None if a.quiet else c.notice)
        finally:
            for bar in bars.values():
                bar.close()
    if not a.quiet:
        print(f"{len(runs)} runs ({suite.suite_id}) in {time.perf_counter() - t0:.0f} s this time, "
              f"{record['total_wall_s']:.0f} s of tuning in all; wrote {out}/<entry>-<scenario>.json and tune-suite.json")
    return 0

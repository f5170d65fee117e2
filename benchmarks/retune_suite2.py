"""Retune suite 2 under the next protocol: 15 evaluations per searched option and delay, and
each delay's start kept in its first generation (``tune(keep_start=True)``).

    python benchmarks/retune_suite2.py --out benchmarks/tune-suite2-next [--resume]

It is ``quadattitude tune-suite --budget-per-option 15`` with ``keep_start``, which the command
does not expose while the shipped files (``quadattitude/tuned/bench-2``) are the ones tuned
with a flat 30 evaluations; once this run is complete and its score card measured, the
command's defaults become this protocol and the files are replaced. Resumable: a killed run
replays its evaluation logs and ends at the same files.
"""

from __future__ import annotations

import argparse
import time

from quadattitude.harness.suites import suite_by_id
from quadattitude.harness.tune_suite import tune_suite
from quadattitude.runner import episode_executor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="the run's directory")
    ap.add_argument("--resume", action="store_true", help="finish the run in --out")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    args = ap.parse_args()
    suite = suite_by_id("2")
    with episode_executor(list(suite.controllers), (), jobs=args.jobs) as executor:
        record = tune_suite(suite, args.out, budget=None, budget_per_option=15, keep_start=True, n_initial=16, seed=0,
                            resume=args.resume, executor=executor, notify=lambda m: print(time.strftime("%H:%M:%S"), m, flush=True))
    print(f"{len(record['runs'])} runs, {record['total_wall_s']:.0f} s of tuning in all")


if __name__ == "__main__":
    main()

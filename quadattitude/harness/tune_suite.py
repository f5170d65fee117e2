"""``quadattitude tune-suite``: every entry of a bench suite tuned for every ranked scenario, alike.

One :func:`~quadattitude.harness.tune.tune` run per (ranked scenario, entry), all with the same
budget rule, starts, seed, horizon and robust spread, each into ``OUT/runs/<entry>-<scenario>/``
(``tuned.json``, ``tuned.md``, ``evaluations.jsonl``), its result copied to
``OUT/<entry>-<scenario>.json``: the files a suite ships (``quadattitude/tuned/<dir>``). Every
file records the suite id and the fingerprint of its scenario. ``OUT/tune-suite.json`` records
what was run and how long each run took.

Resumable: a run whose ``tuned.json`` exists is kept; a run killed mid-way goes on from its
evaluation log (CMA-ES, seeded, asks for the same candidates again), so a resumed suite ends
at the same files as an uninterrupted one. One executor (worker pool or Ray) serves all runs.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .. import _validate
from .._atomic import write_text_atomic
from ..plant.scenario import scenario as as_scenario
from .suites import BenchSuite
from .tune import ROBUST_DELAY, ROBUST_INERTIA, EvaluationLog, tune

__all__ = ["tune_suite", "SUITE_BUDGET_PER_OPTION", "SUITE_STARTS", "suite_runs", "suite_budget"]

#: The budget rule of a suite's tuned files: candidate evaluations per searched option and
#: delay, the convention of black-box optimiser benchmarks (COCO: budgets in evaluations per
#: dimension, Hansen et al., "COCO: a platform for comparing continuous optimizers in a
#: black-box setting", Optim. Methods Softw. 36, 2021). 15 per option gives lee's and pd's two
#: gains 30 evaluations (5 CMA-ES generations of 6), predictor-lag's three 45 (6 of 7) and the
#: four of lee-i, pd-i, px4 and predictor-dob 60 (7 of 8): the same search depth, so that no
#: entry wins by having fewer knobs to find, nor by being tuned harder. Each delay's start is
#: kept in its search's first generation (``tune(keep_start=True)``).
SUITE_BUDGET_PER_OPTION: int = 15
#: The tuning starts each evaluation runs.
SUITE_STARTS: int = 16


def suite_budget(controller: str, per_option: int = SUITE_BUDGET_PER_OPTION) -> int:
    """The evaluations per delay ``controller`` gets in a suite: ``per_option`` x its searched options."""
    from ..controllers import controller_spec
    from .tune import searched_options

    return per_option * len(searched_options(controller_spec(controller), None)[1])


def suite_runs(suite: BenchSuite, only: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """``(entry, scenario)`` of every run, scenario by scenario in suite order (``only``: these entries)."""
    entries = [c for c in suite.controllers if only is None or c in only]
    return [(c, as_scenario(w).name) for w in suite.ranked_scenarios() for c in entries]


def tune_suite(
    suite: BenchSuite,
    out_dir: str | Path,
    *,
    budget: int | None = None,
    budget_per_option: int | None = None,
    keep_start: bool = True,
    n_initial: int = SUITE_STARTS,
    seed: int = 0,
    resume: bool = False,
    executor: Any = None,
    only: Sequence[str] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    notify: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Tune every (ranked scenario, entry) of ``suite`` into ``out_dir``; the run record.

    The budget is ``budget_per_option`` (default :data:`SUITE_BUDGET_PER_OPTION`) evaluations
    per searched option and delay, or a flat ``budget`` per delay whatever the entry's
    options; ``keep_start`` (default) puts each delay's start into its first generation.
    ``progress(run, done, total)`` counts one run's evaluations; ``notify`` gets one line per
    finished or kept run. Refuses (``ValueError``) a directory holding another suite's runs.
    """
    out = Path(out_dir)
    if budget is not None and budget_per_option is not None:
        raise ValueError("tune-suite: give one of --budget and --budget-per-option")
    if budget is None and budget_per_option is None:
        budget_per_option = SUITE_BUDGET_PER_OPTION
    if budget is not None:
        budget = _validate.integer(budget, "--budget", low=1, high=100_000)
    per_option = None if budget_per_option is None else _validate.integer(budget_per_option, "--budget-per-option", low=1, high=10_000)
    runs = suite_runs(suite, only)
    if not runs:
        raise ValueError(f"suite {suite.suite_id} has no ranked scenario or no entry to tune" + (f" among {', '.join(only)}" if only else ""))
    delays = [round(float(d), 9) for d in suite.delays_s]
    plan = {"suite": suite.suite_id, "delays_s": delays, **({"budget": budget} if per_option is None else {"budget_per_option": per_option}),
            **({"keep_start": True} if keep_start else {}), "n_initial": n_initial, "seed": seed, "horizon_s": suite.horizon_s, "robust_delay": ROBUST_DELAY, "robust_inertia": ROBUST_INERTIA}
    record_path = out / "tune-suite.json"
    record: dict[str, Any] = {"plan": plan, "runs": {}}
    if record_path.is_file():
        try:
            old = json.loads(record_path.read_text())
        except (OSError, ValueError, RecursionError) as exc:
            raise ValueError(f"--out {out}: cannot read {record_path}: {exc}") from None
        if old.get("plan") != plan:
            differ = sorted(k for k in set(plan) | set(old.get("plan", {})) if plan.get(k) != old.get("plan", {}).get(k))
            raise ValueError(f"--out {out} holds another tune-suite run (it differs in {', '.join(differ)}); use another --out")
        if not resume:
            raise ValueError(f"--out {out} already holds a tune-suite run; use --resume to finish it or another --out")
        record = old
    _validate.writable_dir(out, "--out")
    write_text_atomic(record_path, json.dumps(record, indent=1) + "\n")
    t_all = time.perf_counter()
    for controller, scenario_name in runs:
        key = f"{controller}-{scenario_name}"
        run_dir = out / "runs" / key
        target = run_dir / "tuned.json"
        if target.is_file() and key in record["runs"]:
            if notify:
                notify(f"{key}: kept (tuned in {record['runs'][key]['wall_s']:.0f} s)")
            continue
        scenario = as_scenario(scenario_name)
        run_budget = budget if per_option is None else suite_budget(controller, per_option)
        header = {"controller": controller, "scenario": scenario.as_dict(), "delays_s": delays, "n_initial": n_initial, "seed": seed,
                  "budget": run_budget, **({"keep_start": True} if keep_start else {}), "horizon_s": suite.horizon_s, "fixed_options": {}, "robust_delay": ROBUST_DELAY,
                  "robust_inertia": ROBUST_INERTIA, "stream": "tune"}
        run_dir.mkdir(parents=True, exist_ok=True)
        log_path = run_dir / "evaluations.jsonl"
        log = EvaluationLog.open(log_path, header, resume=log_path.is_file())
        t0 = time.perf_counter()
        tick = None if progress is None else (lambda d, t, _k=key: progress(_k, d, t))
        result = tune(controller, suite.delays_s, scenario=scenario, n_initial=n_initial, seed=seed, budget=run_budget,
                      horizon_s=suite.horizon_s, progress=tick, executor=executor, log=log, keep_start=keep_start)
        result = dataclasses.replace(result, suite_id=suite.suite_id)
        text = json.dumps(result.as_dict(), indent=1) + "\n"
        write_text_atomic(run_dir / "tuned.md", f"# {controller} tuned for {scenario_name} ({suite.suite_id})\n\n{result.as_dict()['objective']}\n\n{result.markdown()}\n")
        write_text_atomic(target, text)
        write_text_atomic(out / f"{key}.json", text)
        wall = time.perf_counter() - t0
        record["runs"][key] = {"wall_s": round(wall, 1), "evaluations": sum(e["evaluations"] for e in result.per_delay.values())}
        write_text_atomic(record_path, json.dumps(record, indent=1) + "\n")
        if notify:
            notify(f"{key}: tuned in {wall:.0f} s")
    record["last_session_wall_s"] = round(time.perf_counter() - t_all, 1)
    record["total_wall_s"] = round(sum(r["wall_s"] for r in record["runs"].values()), 1)
    write_text_atomic(record_path, json.dumps(record, indent=1) + "\n")
    return record

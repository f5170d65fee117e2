"""``quadattitude tune``: tune a controller's declared tunable options per delay (CMA-ES)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .. import _validate
from . import _common as c

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    t = sub.add_parser("tune", help="tune a controller's tunable options for a scenario, per delay (needs quadattitude[tune])")
    t.add_argument("--controller", required=True, help="registered controller; its tunable options are searched in their declared ranges")
    t.add_argument("--scenario", default="paper", help="a named scenario or a TOML file (default: paper)")
    c.add_delays(t)
    c.add_initial(t, "'random:N': the fixed initial conditions every candidate runs from (default random:16)")
    t.set_defaults(initial="random:16")
    t.add_argument("--budget", type=c.positive_int, default=200, help="candidate evaluations per delay (default 200; each is N episodes)")
    t.add_argument("--robust-delay", type=float, default=0.1, metavar="F",
                   help="robust objective: half the starts run with the true delay (1 + F) D, the controller told D (default 0.1; 0: nominal only)")
    t.add_argument("--robust-inertia", type=float, default=0.1, metavar="F",
                   help="robust objective: the plant inertia (1 - F) or (1 + F) times the model's, alternating over the starts (default 0.1; 0: nominal only)")
    c.add_horizon(t)
    c.add_set(t)
    c.add_plugins(t)
    c.add_executor(t)
    c.add_out(t, "tune")
    t.add_argument("--resume", action="store_true",
                   help="go on with the killed tune run in --out from its evaluations.jsonl (the same options): it ends at the same tuned.json")
    c.add_force(t, "tuned.json, tuned.md and evaluations.jsonl in --out")
    c.add_quiet(t, "no progress bar or table")
    return t


def run(a: argparse.Namespace) -> int:
    from ..controllers import controller_spec
    from ..harness.grid import parse_initial, parse_numbers, parse_set
    from ..runner import episode_executor
    from ..harness.lock import OutputLock
    from ..harness.tune import tune

    plugins = c.load_plugins(a)
    spec = controller_spec(a.controller)
    kind, n = parse_initial(a.initial)
    if kind != "random":
        raise ValueError(f"--initial {a.initial}: tuning runs from random:N initial conditions")
    fixed = parse_set(a.set_options, (a.controller,)).get(a.controller, {})
    delays = parse_numbers(a.delays, "--delays")
    from ..harness.tune import robust_conditions, searched_options

    robust_conditions(a.robust_delay, a.robust_inertia)  # refused before anything is written
    from ..plant.scenario import scenario as as_scenario

    scenario = as_scenario(a.scenario)
    _validate.integer(a.budget, "--budget", low=1, high=100_000)
    fixed, _ = searched_options(spec, fixed)
    if a.resume and a.force:
        raise ValueError("--resume and --force contradict each other: finish the tune run in --out, or replace it")
    if a.resume and a.out is None:
        raise ValueError("--resume needs --out DIR, the directory of the tune run to finish")
    out = Path(a.out) if a.out else c.timestamped("tune")
    target, log_path = out / "tuned.json", out / "evaluations.jsonl"
    if a.resume and not log_path.is_file():
        raise ValueError(f"--resume: {log_path} does not exist; nothing to resume")
    if not a.resume:
        c.refuse_existing([target, out / "tuned.md", log_path], a.force)
    header = {"controller": spec.name, "scenario": scenario.as_dict(), "delays_s": [round(float(d), 9) for d in delays], "n_initial": n,
              "seed": a.seed, "budget": a.budget, "horizon_s": a.horizon, "fixed_options": fixed, "robust_delay": a.robust_delay,
              "robust_inertia": a.robust_inertia, "stream": "tune", "keep_start": True}
    kind, address, jobs = c.executor_choice(a)
    bar = c.Progress("tune", a.quiet, unit=" evaluations")
    with OutputLock(out):  # one tune writes into --out at a time; a refused run leaves no new directory
        if not a.resume:
            c.refuse_existing([target, out / "tuned.md", log_path], a.force)
        _validate.writable_dir(out, "--out")
        from ..harness.tune import EvaluationLog

        log = EvaluationLog.open(log_path, header, resume=a.resume)
        try:
            with episode_executor([spec.name], plugins, jobs=jobs, kind=kind, ray_address=address) as executor:
                result = tune(spec.name, delays, scenario=scenario, n_initial=n, seed=a.seed, budget=a.budget,
                              horizon_s=a.horizon, fixed_options=fixed, progress=bar, executor=executor,
                              robust_delay=a.robust_delay, robust_inertia=a.robust_inertia, log=log)
        finally:
            bar.close()
        from .._atomic import write_text_atomic

        write_text_atomic(target, json.dumps(result.as_dict(), indent=1) + "\n")
        table = result.markdown()
        write_text_atomic(out / "tuned.md", f"# {spec.name} tuned for {result.scenario.name}\n\n{result.as_dict()['objective']}\n\n{table}\n")
    if not a.quiet:
        print(table)
        print(f"wrote {target} and tuned.md")
    return 0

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
    t.add_argument("--scenario", default="paper", help="the world: a named scenario or a TOML file (default: paper)")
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
    c.add_force(t, "tuned.json and tuned.md in --out")
    c.add_quiet(t, "no progress bar or table")
    return t


def run(a: argparse.Namespace) -> int:
    from ..controllers import controller_spec
    from ..harness.grid import parse_initial, parse_numbers, parse_set
    from ..harness.jobs import episode_executor
    from ..harness.store import OutputLock
    from ..harness.tune import tune

    plugins = c.load_plugins(a)
    spec = controller_spec(a.controller)
    kind, n = parse_initial(a.initial)
    if kind != "random":
        raise ValueError(f"--initial {a.initial}: tuning runs from random:N initial conditions")
    fixed = parse_set(a.set_options, (a.controller,)).get(a.controller, {})
    delays = parse_numbers(a.delays, "--delays")
    from ..harness.tune import robust_conditions

    robust_conditions(a.robust_delay, a.robust_inertia)  # refused before anything is written
    out = Path(a.out) if a.out else c.timestamped("tune")
    target = out / "tuned.json"
    c.refuse_existing([target, out / "tuned.md"], a.force)
    kind, address, jobs = c.executor_choice(a)
    bar = c.Progress("tune", a.quiet, unit=" evaluations")
    with OutputLock(out):  # one tune writes into --out at a time; a refused run leaves no new directory
        c.refuse_existing([target, out / "tuned.md"], a.force)
        _validate.writable_dir(out, "--out")
        try:
            with episode_executor([spec.name], plugins, jobs=jobs, kind=kind, ray_address=address) as executor:
                result = tune(spec.name, delays, scenario=a.scenario, n_initial=n, seed=a.seed, budget=a.budget,
                              horizon_s=a.horizon, fixed_options=fixed, progress=bar, executor=executor,
                              robust_delay=a.robust_delay, robust_inertia=a.robust_inertia)
        finally:
            bar.close()
        target.write_text(json.dumps(result.as_dict(), indent=1) + "\n")
        table = result.markdown()
        (out / "tuned.md").write_text(f"# {spec.name} tuned for {result.scenario.name}\n\n{result.as_dict()['objective']}\n\n{table}\n")
    if not a.quiet:
        print(table)
        print(f"wrote {target} and tuned.md")
    return 0

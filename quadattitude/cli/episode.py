"""``quadattitude episode``: one episode, its metrics and its figure."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate
from . import _common as c

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    e = sub.add_parser("episode", help="one episode: metrics and figure")
    e.add_argument("--controller", required=True, help="registered controller name (see --plugin)")
    c.add_set(e)
    c.add_plugins(e)
    e.add_argument("--delay", type=c.finite, required=True, help="true input delay D in s")
    e.add_argument("--delay-model", type=c.finite, default=None, help="D_hat in s for controllers that compensate a delay (default: D)")
    e.add_argument("--scenario", default="paper", help="the world: a named scenario (quadattitude scenarios) or a TOML file (default: paper); --seed seeds its noise")
    e.add_argument("--inertia-scale", default="1", help="plant/model inertia scale, s or sx/sy/sz (default 1)")
    c.add_gains(e)
    e.add_argument("--tuned", default=None, metavar="FILE", help="tuned.json of quadattitude tune: the controller's options at --delay (then --set overrides)")
    c.add_horizon(e)
    c.add_initial(e, "'paper' or 'random:1' with --seed")
    e.add_argument("--json", action="store_true", help="print the metrics as JSON")
    e.add_argument("--plot", default=None, help="figure path (default results/episode-<controller>-<D>-<timestamp>.png); an existing file needs --force")
    c.add_force(e, "an existing --plot file")
    e.add_argument("--no-plot", action="store_true", help="write no figure")
    c.add_quiet(e, "print nothing")
    return e


def _episode_scale(text: str) -> tuple[float, float, float]:
    from ..harness.grid import parse_inertia_scales

    scales = parse_inertia_scales(text, "--inertia-scale")
    if len(scales) != 1:
        raise ValueError(f"--inertia-scale takes one value, got {text!r}")
    return scales[0]


def run(a: argparse.Namespace) -> int:
    from .. import simulate
    from ..controllers import controller_spec
    from ..harness.grid import parse_initial
    from ..initial import initial_conditions
    from ..model import PAPER_INERTIA
    from ..plant.scenario import scenario as as_scenario

    c.load_plugins(a)
    spec = controller_spec(a.controller)
    scale = _episode_scale(a.inertia_scale)
    kind, n = parse_initial(a.initial)
    if n != 1:
        raise ValueError("episode runs one initial condition: use --initial paper or random:1 with --seed")
    _, R0, w0 = initial_conditions(kind, 1, a.seed)[0]
    options: dict[str, Any] = {}
    if a.tuned is not None:
        from ..harness.tune import load_tuned, tuned_options

        data = load_tuned(a.tuned)
        if data["controller"] != spec.name:
            raise ValueError(f"--tuned {a.tuned} tunes {data['controller']!r}, not --controller {spec.name!r}")
        options.update(spec.resolve(tuned_options(data, a.delay)))
    options.update(c.controller_options(a, (a.controller,)).get(a.controller, {}))
    if a.delay_model is not None:
        if not spec.compensates_delay:
            raise ValueError(f"--delay-model {a.delay_model:g}: controller {a.controller!r} does not compensate a delay")
        options["delay_model"] = a.delay_model
    plot = None if a.no_plot else Path(a.plot) if a.plot else Path(f"{c.timestamped(f'episode-{a.controller}-{a.delay:g}')}.png")
    if plot is not None:
        c.refuse_existing([plot], a.force, "--plot")
        if plot.suffix.lower() != ".png":
            raise ValueError(f"--plot {_validate.show(str(plot))}: the figure is a PNG; give a path ending in .png")
        _validate.writable_dir(plot.parent, "--plot: directory")
    world = as_scenario(a.scenario)
    plant = world.plant_params(inertia=np.asarray(scale) * PAPER_INERTIA)
    traj = simulate(a.controller, a.delay, a.horizon, R0=R0, omega0=w0, plant=plant, scenario=world, seed=a.seed, **options)
    m = traj.metrics()
    if plot is not None:
        from ..plots import plot_trajectories

        plot_trajectories({a.controller: traj}, plot, title=f"{a.controller} in {world.name}, D = {a.delay:g} s, scale {'/'.join(f'{s:g}' for s in scale)}")
    if a.json:
        print(json.dumps(m.as_dict()))
    elif not a.quiet:
        for k, v in m.as_dict().items():
            print(f"{k:>16}: {v}")
        if plot is not None:
            print(f"{'figure':>16}: {plot}")
    return 0

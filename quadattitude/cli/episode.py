"""``quadattitude episode``: one episode, its metrics and its figure."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate
from .._json import jsonable
from . import _common as c

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    e = sub.add_parser("episode", help="one episode: metrics and figure")
    e.add_argument("--controller", default=None, help="registered controller name (see --plugin); or --compare")
    e.add_argument("--compare", default=None, metavar="A,B",
                   help="two controllers from the same start, side by side in --video/--gif and on one figure (instead of --controller)")
    c.add_set(e)
    c.add_plugins(e)
    e.add_argument("--delay", type=c.finite, required=True, help="true input delay D in s")
    e.add_argument("--delay-model", type=c.finite, default=None, help="D_hat in s for controllers that compensate a delay (default: D)")
    e.add_argument("--scenario", default="paper", help="a named scenario (quadattitude scenarios) or a TOML file (default: paper); --seed seeds its noise")
    e.add_argument("--inertia-scale", default="1", help="plant/model inertia scale, s or sx/sy/sz (default 1)")
    c.add_gains(e)
    e.add_argument("--tuned", default=None, metavar="FILE", help="tuned.json of quadattitude tune: the controller's options at --delay (then --set overrides)")
    c.add_horizon(e)
    c.add_initial(e, "'paper' or 'random:1' with --seed")
    e.add_argument("--json", action="store_true", help="print the metrics as JSON")
    e.add_argument("--plot", default=None, help="figure path (default results/episode-<controller>-<D>-<timestamp>.png); an existing file needs --force")
    c.add_force(e, "an existing --plot, --video or --gif file")
    e.add_argument("--no-plot", action="store_true", help="write no figure")
    e.add_argument("--video", default=None, metavar="PATH", help="write a video of the episode (.mp4, or .gif) at --fps, real time; needs quadattitude[video]")
    e.add_argument("--gif", default=None, metavar="PATH", help="write it as an animated GIF (also with --video)")
    e.add_argument("--fps", type=c.positive_int, default=30, help="video frames per second (default 30: one frame every 33 ms of the episode)")
    e.add_argument("--size", default="480x360", metavar="WxH", help="video frame size per controller in pixels (default 480x360)")
    e.add_argument("--msaa", action="store_true", help="render with 4x multisample anti-aliasing (slower)")
    e.add_argument("--shadows", action="store_true", help="render shadows and the floor's reflection (slower)")
    c.add_quiet(e, "print nothing")
    return e


def _episode_scale(text: str) -> tuple[float, float, float]:
    from ..harness.grid import parse_inertia_scales

    scales = parse_inertia_scales(text, "--inertia-scale")
    if len(scales) != 1:
        raise ValueError(f"--inertia-scale takes one value, got {text!r}")
    return scales[0]


def _size(text: str) -> tuple[int, int]:
    parts = str(text).lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise ValueError(f"--size takes WIDTHxHEIGHT in pixels, e.g. 480x360, got {_validate.show(str(text))}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise ValueError(f"--size {w}x{h}: each side must be 16 to 4096 pixels")
    return w, h


def _video_targets(a: argparse.Namespace) -> list[Path]:
    out = []
    if a.video is not None:
        out.append(Path(a.video))
        if out[-1].suffix.lower() not in (".mp4", ".gif"):
            raise ValueError(f"--video {_validate.show(a.video)}: a video ends in .mp4 (or .gif)")
    if a.gif is not None:
        out.append(Path(a.gif))
        if out[-1].suffix.lower() != ".gif":
            raise ValueError(f"--gif {_validate.show(a.gif)}: give a path ending in .gif")
    if out:
        from ..plots.video import MAX_FPS, require_imageio

        require_imageio()
        if a.fps > MAX_FPS:
            raise ValueError(f"--fps {a.fps}: at most {MAX_FPS} (one frame per 1 ms sample)")
        c.refuse_existing(out, a.force, "--video/--gif")
        for p in out:
            _validate.writable_dir(p.parent, "--video/--gif: directory")
    return out


def run(a: argparse.Namespace) -> int:
    from ..sim import simulate
    from ..controllers import controller_spec
    from ..harness.grid import parse_initial
    from ..sim.initial import initial_conditions
    from ..model import PAPER_INERTIA
    from ..plant.scenario import scenario as as_scenario

    c.load_plugins(a)
    if (a.controller is None) == (a.compare is None):
        raise ValueError("give --controller NAME or --compare A,B (two controllers side by side)")
    names = (a.controller,) if a.compare is None else c.split_names(a.compare, "--compare")
    if len(names) != 2 and a.compare is not None:
        raise ValueError(f"--compare takes two controllers A,B, got {_validate.show(a.compare)}")
    specs = [controller_spec(n) for n in names]
    scale = _episode_scale(a.inertia_scale)
    kind, n = parse_initial(a.initial)
    if n != 1:
        raise ValueError("episode runs one initial condition: use --initial paper or random:1 with --seed")
    _, R0, w0 = initial_conditions(kind, 1, a.seed)[0]
    if a.tuned is not None and a.compare is not None:
        raise ValueError("--tuned applies to --controller; with --compare set options with --set A.OPTION=VALUE")
    per: dict[str, dict[str, Any]] = {}
    for spec in specs:
        options: dict[str, Any] = {}
        if a.tuned is not None:
            from ..harness.tuned import check_tuned_scenario, load_tuned, tuned_options

            data = load_tuned(a.tuned)
            if data["controller"] != spec.name:
                raise ValueError(f"--tuned {a.tuned} tunes {data['controller']!r}, not --controller {spec.name!r}")
            check_tuned_scenario(data, a.tuned, as_scenario(a.scenario))
            options.update(spec.resolve(tuned_options(data, a.delay)))
        options.update(c.controller_options(a, names).get(spec.name, {}))
        if a.delay_model is not None:
            if not spec.compensates_delay:
                if a.compare is None:
                    raise ValueError(f"--delay-model {a.delay_model:g}: controller {spec.name!r} does not compensate a delay")
            else:
                options["delay_model"] = a.delay_model
        per[spec.name] = options
    videos = _video_targets(a)
    width, height = _size(a.size)
    label = re.sub(r"[^A-Za-z0-9_.-]+", "_", "-vs-".join(names)).strip("_.")  # sb3:/a/b names a path, not a file name
    plot = None if a.no_plot else Path(a.plot) if a.plot else Path(f"{c.timestamped(f'episode-{label}-{a.delay:g}')}.png")
    if plot is not None:
        c.refuse_existing([plot], a.force, "--plot")
        if plot.suffix.lower() != ".png":
            raise ValueError(f"--plot {_validate.show(str(plot))}: the figure is a PNG; give a path ending in .png")
        _validate.writable_dir(plot.parent, "--plot: directory")
    scenario = as_scenario(a.scenario)
    plant = scenario.plant_params(inertia=np.asarray(scale) * PAPER_INERTIA)
    trajs = {name: simulate(name, a.delay, a.horizon, R0=R0, omega0=w0, plant=plant, scenario=scenario, seed=a.seed, **per[name]) for name in names}
    if plot is not None:
        from ..plots import plot_trajectories

        plot_trajectories(trajs, plot, title=f"{' vs '.join(names)} in {scenario.name}, D = {a.delay:g} s, scale {'/'.join(f'{s:g}' for s in scale)}")
    wrote: dict[str, str] = {}
    if videos:
        import time

        from ..plots.video import FrameRenderer, iter_frames, write_video

        t0 = time.perf_counter()
        with FrameRenderer(width, height, msaa=a.msaa, shadows=a.shadows) as renderer:
            n = write_video(videos, iter_frames(list(trajs.values()), renderer, fps=a.fps), fps=a.fps)
        for path in videos:
            wrote[str(path)] = f"{n} frames at {a.fps} fps ({n / a.fps:.2f} s), written in {time.perf_counter() - t0:.1f} s"
    metrics = {name: tr.metrics().as_dict() for name, tr in trajs.items()}
    if a.json:
        # strict JSON: a metric that does not exist for this episode (NaN, an infinite time) is null
        print(json.dumps(jsonable(metrics[names[0]] if a.compare is None else metrics), allow_nan=False))
    elif not a.quiet:
        for name in names:
            if a.compare is not None:
                print(f"## {name}")
            for k, v in metrics[name].items():
                print(f"{k:>16}: {v}")
        if plot is not None:
            print(f"{'figure':>16}: {plot}")
        for path, what in wrote.items():
            print(f"{'video':>16}: {path}: {what}")
    return 0


"""Speed of the harness against the physics engine's own speed, measured in one run.

    python benchmarks/perf_sweep.py [--repeat 5] [--only standard,large,realistic]
    python benchmarks/perf_sweep.py --against DIR [--repeat 5]   # before/after, end to end

For each workload, ``--repeat`` times, alternating so that both see the same load:

* the sweep end to end: ``quadattitude sweep ...`` as a subprocess (interpreter start,
  imports, kernels loaded from numba's cache, the workers, CSV, summary and heatmap);
* the **engine floor**: ``mujoco.rollout`` stepping the workload's own MuJoCo model (the
  scenario's actuators: torque limits, motor lag) with RK4 at 1 ms, zero control, on all
  cores, for exactly the physics steps the sweep took (diverged episodes stop early; the
  steps are counted from the sweep's CSV);

and prints the ratio sweep / floor of each run as median [min, max] against the target:

=========  ======================================================  ========  ======
workload   command                                                 episodes  target
=========  ======================================================  ========  ======
standard   ``quadattitude sweep``                                  84        1.5
large      ``quadattitude sweep --initial random:25 --horizon 2``  2,100     1.25
realistic  ``quadattitude sweep --scenarios realistic``            84        1.5
=========  ======================================================  ========  ======

Then, also median [min, max] over ``--repeat`` runs: ``run_sweep`` of the standard grid in a
warm process (the computing part alone) and, in one job, where its time goes (physics,
controllers, delay line, plant bookkeeping, the rest); the fixed cost (end to end minus the
warm run) and its parts, each timed in a fresh interpreter (start, imports, a worker's numba
set-up, matplotlib, the heatmap); the predictor's cost per horizon step for one vehicle and
per vehicle in a batch of 8 (targets 30 ns and 8 ns); one 10 s predictor episode.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

import quadattitude as qa
from quadattitude.plant import scenario
from quadattitude.plant.mujoco_plant import actuator_model


@dataclass(frozen=True)
class Workload:
    name: str
    args: tuple[str, ...]
    episodes: int
    scenario: str
    target: float


WORKLOADS = (
    Workload("standard", (), 84, "paper", 1.5),
    Workload("large", ("--initial", "random:25", "--horizon", "2"), 2100, "paper", 1.25),
    Workload("realistic", ("--scenarios", "realistic"), 84, "realistic", 1.5),
)


def spread(xs: list[float], fmt: str = ".2f") -> str:
    return f"{statistics.median(xs):{fmt}} [{min(xs):{fmt}}, {max(xs):{fmt}}]"


def sweep_end_to_end(w: Workload, out: Path) -> tuple[float, int]:
    """Wall time of the workload's ``quadattitude sweep`` and the physics steps it took."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "quadattitude.cli", "sweep", *w.args, "--out", str(out), "--quiet"], check=True)
    wall = time.perf_counter() - t0
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == w.episodes, (w.name, len(rows))
    steps = sum(round(float(r["end_time"]) / qa.CONTROL_DT) for r in rows)
    return wall, steps


def sweep_in_process(out: Path) -> float:
    """Wall time of run_sweep (defaults, all cores) in a warm process: no start-up, no plots."""
    from quadattitude.harness import SweepConfig, run_sweep

    t0 = time.perf_counter()
    run_sweep(SweepConfig(), out, jobs=len(os.sched_getaffinity(0)))
    return time.perf_counter() - t0


def floor_model(w: Workload) -> mujoco.MjModel:
    """The MuJoCo model the workload's episodes step (its scenario's actuators)."""
    return actuator_model(*scenario(w.scenario).plant_params().actuator_key)


def engine_floor(model: mujoco.MjModel, total_steps: int, nthread: int, nbatch: int = 84) -> float:
    """Wall time of mujoco.rollout for total_steps physics steps, zero control, nthread threads."""
    nstep = max(1, round(total_steps / nbatch))
    data = [mujoco.MjData(model) for _ in range(nthread)]
    d = mujoco.MjData(model)
    d.qpos[:4] = qa.so3.matrix_to_quat_wxyz(qa.PAPER_R0)
    d.qvel[:3] = qa.PAPER_OMEGA0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, d, state0, spec)
    initial = np.tile(state0, (nbatch, 1))
    control = np.zeros((nbatch, nstep, model.nu))
    with rollout.Rollout(nthread=nthread) as r:
        t0 = time.perf_counter()
        r.rollout(model, data, initial, control)
        return time.perf_counter() - t0


def predictor_ns_per_step(batch: int, n_calls: int = 2000) -> float:
    """ns per horizon step and vehicle: a Predictor call at D_hat = 0.3 s minus one at 0."""
    R = np.repeat(qa.PAPER_R0[None], batch, axis=0)
    w = np.tile(qa.PAPER_OMEGA0, (batch, 1))

    def per_call(delay_model: float) -> float:
        p = qa.Predictor(delay_model=delay_model)
        p(R, w)
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(n_calls):
                p(R, w)
            best = min(best, (time.perf_counter() - t0) / n_calls)
        return best

    return (per_call(0.3) - per_call(0.0)) / (300 * batch) * 1e9


def breakdown() -> dict[str, float]:
    """Where the standard grid's time goes, in one warm process (``run_sweep``, one job):
    seconds inside ``BatchPlant.step`` (MuJoCo's physics and its batch call), the
    controllers' calls, ``DelayLine.push``, ``BatchPlant.sense``/``actuate``, and the rest
    (the step loop, recording, setup). Timers wrap the methods; they add ~0.1 us per call."""
    from quadattitude.controllers.lee import Lee
    from quadattitude.controllers.predictor import Predictor
    from quadattitude.sim.delay import DelayLine
    from quadattitude.plant.mujoco_plant import BatchPlant
    from quadattitude.harness import SweepConfig, run_sweep

    acc: dict[str, float] = {}
    saved = []

    def wrap(cls: type, name: str, key: str) -> None:
        f = cls.__dict__[name]
        saved.append((cls, name, f))

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0

        setattr(cls, name, timed)

    wrap(BatchPlant, "step", "physics (BatchPlant.step)")
    wrap(Predictor, "__call__", "predictor")
    wrap(Lee, "__call__", "lee")
    wrap(DelayLine, "push", "delay line")
    wrap(BatchPlant, "sense", "sense + actuate")
    wrap(BatchPlant, "actuate", "actuate")
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_sweep(SweepConfig(), Path(tmp) / "b", jobs=1)
            total = time.perf_counter() - t0
    finally:
        for cls, name, f in saved:
            setattr(cls, name, f)
    acc["sense + actuate"] += acc.pop("actuate")
    acc["rest"] = total - sum(acc.values())
    acc["total"] = total
    return acc


STARTUP_PHASES = {
    # what a fresh interpreter spends on each fixed cost of `quadattitude sweep`, timed inside it
    "interpreter start and exit (the command's exit: quadattitude._startup.freeze_for_exit)": "import time; t0 = time.perf_counter()",
    "imports before the workers fork (quadattitude.cli.sweep)": "import quadattitude.cli.sweep",
    "a worker's set-up before its first episode (numba's target context, the cached kernels)":
        "import importlib.util as u, importlib as i; "
        "i.import_module('quadattitude.runner' if u.find_spec('quadattitude.runner') else 'quadattitude.harness.jobs').prepare_worker((), ())",
    "matplotlib and its fonts (imported while the workers run)": "from quadattitude.plots import warm_up; warm_up()",
    "the heatmap, drawn and written after the last episode":
        "from quadattitude.plots import plot_settling_heatmaps; import numpy as np; "
        "plot_settling_heatmaps({'lee': np.full((6, 7), 0.5), 'predictor': np.full((6, 7), 1.5)}, "
        "[0.05, 0.1, 0.15, 0.2, 0.25, 0.3], ['0.7', '0.8', '0.9', '1', '1.1', '1.2', '1.3'], OUT)",
}


def startup_phases(out: Path) -> dict[str, float]:
    """Seconds of each :data:`STARTUP_PHASES` entry, run in that order in one fresh
    interpreter (each timed after the ones before it), which then exits as the command
    does; its start and exit are the process's wall time minus everything timed inside it."""
    first, *names = STARTUP_PHASES
    lines = [STARTUP_PHASES[first], f"OUT = {str(out)!r}", "ts = [time.perf_counter()]"]
    for name in names:
        lines += [STARTUP_PHASES[name], "ts.append(time.perf_counter())"]
    lines.append("print(' '.join(str(b - a) for a, b in zip(ts, ts[1:])), ts[-1] - t0)")
    lines.append("from quadattitude._startup import freeze_for_exit; freeze_for_exit()")
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", "\n".join(lines)], check=True, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    *parts, inside = (float(x) for x in done.stdout.split())
    return {first: wall - inside, **dict(zip(names, parts))}


def episode_wall() -> float:
    t0 = time.perf_counter()
    qa.simulate("predictor", delay=0.3, horizon=10.0)
    return time.perf_counter() - t0


def against(other: str, repeat: int, only: Sequence[str] = ("standard", "large")) -> None:
    """The sweeps of ``only`` (default: the standard one and the 2,100-episode one) end to
    end, this checkout against ``other`` (``PYTHONPATH``, each run from its own directory, as
    ``perf_env.py --against``), alternating, ``repeat`` pairs after one unmeasured run of each
    (kernels compiled), the side that runs first alternating from pair to pair; then the
    predictor's ns likewise."""
    here = str(Path(__file__).resolve().parents[1])
    sides = {"this checkout": here, other: str(Path(other).resolve())}
    envs = {}
    for name, path in sides.items():  # each side imports its own checkout: checked once
        envs[name] = dict(os.environ, PYTHONPATH=os.pathsep.join([path, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
        probe = subprocess.run([sys.executable, "-c", "import quadattitude; print(quadattitude.__file__)"],
                               env=envs[name], cwd=path, capture_output=True, text=True, check=True)
        assert probe.stdout.startswith(path), (probe.stdout, path)
    workloads = [w for w in WORKLOADS if w.name in only]
    walls: dict[tuple[str, str], list[float]] = {(w.name, name): [] for w in workloads for name in sides}
    with tempfile.TemporaryDirectory() as tmp:
        for w in workloads:
            for i in range(repeat + 1):
                # which side runs first alternates: with one fixed order, this checkout against
                # itself gave 0.79-0.88 in one pair, so the order may favour a side
                for j, (name, path) in enumerate(list(sides.items())[:: 1 if i % 2 else -1]):
                    t0 = time.perf_counter()
                    subprocess.run([sys.executable, "-m", "quadattitude.cli", "sweep", *w.args, "--quiet",
                                    "--out", str(Path(tmp) / f"{w.name}-run{i}-side{j}")], env=envs[name], cwd=path, check=True)
                    if i:
                        walls[(w.name, name)].append(time.perf_counter() - t0)
    # the predictor's ns per horizon step, in a fresh interpreter of each checkout, alternating
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).resolve().parent)!r}); import perf_sweep; "
            "print(perf_sweep.predictor_ns_per_step(1), perf_sweep.predictor_ns_per_step(8))")
    ns: dict[str, list[tuple[float, float]]] = {name: [] for name in sides}
    for i in range(repeat):
        for name, path in list(sides.items())[:: -1 if i % 2 else 1]:
            out = subprocess.run([sys.executable, "-c", code], env=envs[name], cwd=path, capture_output=True, text=True, check=True)
            one, eight = (float(x) for x in out.stdout.split()[-2:])
            ns[name].append((one, eight))
    a, b = "this checkout", other
    for w in workloads:
        for name in sides:
            print(f"{name}: {w.name} sweep ({w.episodes} episodes) end to end {spread(walls[(w.name, name)], '.3f')} s")
        print(f"this / other, per pair: {w.name} sweep {spread([x / y for x, y in zip(walls[(w.name, a)], walls[(w.name, b)])], '.3f')}"
              " (target <= 1: no slower)")
    for name in sides:
        print(f"{name}: predictor per horizon step {spread([x[0] for x in ns[name]], '.1f')} ns (one vehicle), "
              f"{spread([x[1] for x in ns[name]], '.1f')} ns (batch of 8)")
    print(f"this / other, per pair: predictor one vehicle {spread([x[0] / y[0] for x, y in zip(ns[a], ns[b])], '.3f')}, "
          f"batch of 8 {spread([x[1] / y[1] for x, y in zip(ns[a], ns[b])], '.3f')}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", default=None, help="comma list of workloads (default: all; with --against: standard,large)")
    ap.add_argument("--against", default=None, metavar="DIR",
                    help="instead: the sweeps end to end, this checkout against the one in DIR (a git worktree), alternating")
    args = ap.parse_args()
    names = [n for n in (args.only or ("standard,large" if args.against else ",".join(w.name for w in WORKLOADS))).split(",") if n]
    unknown = set(names) - {w.name for w in WORKLOADS}
    if unknown:
        ap.error(f"--only: unknown workload(s) {', '.join(sorted(unknown))}")
    if args.against:
        return against(args.against, args.repeat, names)
    workloads = [w for w in WORKLOADS if w.name in names]
    ncpu = len(os.sched_getaffinity(0))
    from quadattitude.controllers import _kernels as controller_kernels
    from quadattitude.plant import _kernels as plant_kernels

    controller_kernels.warm_up()
    plant_kernels.warm_up()
    qa.simulate("predictor", delay=0.3, horizon=0.1)
    models = {w.name: floor_model(w) for w in workloads}
    runs: dict[str, dict[str, list[float]]] = {w.name: {"sweep": [], "floor": [], "steps": []} for w in workloads}
    warm: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for w in workloads:
                wall, steps = sweep_end_to_end(w, Path(tmp) / f"{w.name}{i}")
                runs[w.name]["sweep"].append(wall)
                runs[w.name]["floor"].append(engine_floor(models[w.name], steps, ncpu))
                runs[w.name]["steps"].append(steps)
            warm.append(sweep_in_process(Path(tmp) / f"w{i}"))
            print(f"run {i + 1}/{args.repeat} done", file=sys.stderr, flush=True)
    parts = [breakdown() for _ in range(args.repeat)] if "standard" in names else []
    ns_single = [predictor_ns_per_step(1) for _ in range(args.repeat)]
    ns_batch = [predictor_ns_per_step(8) for _ in range(args.repeat)]
    ep = [episode_wall() for _ in range(args.repeat)]
    with tempfile.TemporaryDirectory() as tmp:
        starts = [startup_phases(Path(tmp) / f"h{i}.png") for i in range(args.repeat)]
    print(f"cores: {ncpu}; MuJoCo {mujoco.__version__}; numba {__import__('numba').__version__}; "
          f"median [min, max] of {args.repeat} runs, sweep and floor alternating\n")
    print("| workload | episodes | physics steps | engine floor (s) | sweep end to end (s) | sweep / floor, per run | target | met |")
    print("|---|---|---|---|---|---|---|---|")
    floors_standard = None
    for w in workloads:
        r = runs[w.name]
        ratios = [a / b for a, b in zip(r["sweep"], r["floor"])]
        if w.name == "standard":
            floors_standard = r["floor"]
        met = "yes" if statistics.median(ratios) <= w.target else "no"
        cmd = " ".join(("quadattitude sweep", *w.args))
        print(f"| {w.name} (`{cmd}`) | {w.episodes:,} | {int(statistics.median(r['steps'])):,} | {spread(r['floor'], '.3f')} | "
              f"{spread(r['sweep'], '.3f')} | **{spread(ratios)}** | <= {w.target:g} | {met} |")
    print()
    if floors_standard is not None:
        wr = [a / b for a, b in zip(warm, floors_standard)]
        print(f"run_sweep (standard grid) in a warm process, no start-up or figures: {spread(warm, '.3f')} s, {spread(wr)} x the floor")
    if parts:
        phys = [p["physics (BatchPlant.step)"] for p in parts]
        print("where the standard grid's time goes, one warm process (run_sweep, 1 job), per run as a fraction of its physics:")
        for key in parts[0]:
            print(f"  {key}: {spread([p[key] for p in parts], '.2f')} s, {spread([p[key] / f for p, f in zip(parts, phys)])} x physics")
    if floors_standard is not None:
        fixed = [a - b for a, b in zip(runs["standard"]["sweep"], warm)]
        print(f"fixed cost of the standard sweep (end to end minus the warm run_sweep): {spread(fixed, '.3f')} s, "
              f"{spread([f / b for f, b in zip(fixed, floors_standard)])} x the floor; its parts, each in a fresh interpreter:")
    else:
        print("the fixed costs of a sweep, each in a fresh interpreter:")
    for key in starts[0]:
        print(f"  {key}: {spread([s_[key] for s_ in starts], '.3f')} s")
    print(f"predictor per horizon step, one vehicle: {spread(ns_single, '.1f')} ns (target <= 30)")
    print(f"predictor per horizon step and vehicle, batch of 8: {spread(ns_batch, '.1f')} ns (target <= 8)")
    print(f"one 10 s predictor episode at D = 0.3 s (simulate): {spread(ep, '.3f')} s, real-time factor {10 / statistics.median(ep):.1f}")


if __name__ == "__main__":
    main()

"""Speed of the harness against the physics engine's own speed, measured in one run.

    python benchmarks/bench_sweep.py [--repeat 3]

Prints:
1. engine floor: ``mujoco.rollout`` stepping the same model (RK4, 1 ms) with zero control for
   as many physics steps as the standard sweep takes, on all cores;
2. the standard sweep end to end: ``quadattitude sweep`` with defaults, as a subprocess
   (and, for insight, ``run_sweep`` in a warm process: the computing part alone);
3. their ratio (target <= 2.0, goal 1.5), the predictor's cost per horizon step in ns
   (target <= 100), and the real-time factor of one 10 s predictor episode at D = 0.3 s.

Each figure is the best of ``--repeat`` runs: the machine is shared, and the minimum is the
least disturbed measurement; the sweep / floor ratio is also given per run (median and range).
The floor and the sweep alternate so that both see the same load.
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
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

import quadattitude as qa


def sweep_end_to_end(out: Path) -> tuple[float, int]:
    """Wall time of ``quadattitude sweep`` (defaults) and the physics steps it took."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "quadattitude.cli", "sweep", "--out", str(out), "--quiet"], check=True)
    wall = time.perf_counter() - t0
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 84, len(rows)
    steps = sum(round(float(r["end_time"]) / qa.CONTROL_DT) for r in rows)
    return wall, steps


def sweep_in_process(out: Path) -> float:
    """Wall time of run_sweep (defaults, all cores) in a warm process: no start-up, no plots."""
    from quadattitude.sweep import SweepConfig, run_sweep

    t0 = time.perf_counter()
    run_sweep(SweepConfig(), out, jobs=len(os.sched_getaffinity(0)))
    return time.perf_counter() - t0


def engine_floor(total_steps: int, nthread: int) -> float:
    """Wall time of mujoco.rollout for total_steps physics steps, zero control, nthread threads."""
    model = qa.load_model()
    nbatch = 84
    nstep = total_steps // nbatch
    data = [mujoco.MjData(model) for _ in range(nthread)]
    d = mujoco.MjData(model)
    d.qpos[:] = qa.so3.matrix_to_quat_wxyz(qa.PAPER_R0)
    d.qvel[:] = qa.PAPER_OMEGA0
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


def episode_rtf() -> float:
    qa.simulate("predictor", delay=0.3, horizon=0.1)  # compile / load caches
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        qa.simulate("predictor", delay=0.3, horizon=10.0)
        best = min(best, time.perf_counter() - t0)
    return 10.0 / best, best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    ncpu = len(os.sched_getaffinity(0))
    sweeps, floors, warm = [], [], []
    from quadattitude.controllers import _kernels as controller_kernels
    from quadattitude.plant import _kernels as plant_kernels

    controller_kernels.warm_up()
    plant_kernels.warm_up()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            wall, steps = sweep_end_to_end(Path(tmp) / f"s{i}")
            sweeps.append(wall)
            floors.append(engine_floor(steps, ncpu))
            warm.append(sweep_in_process(Path(tmp) / f"w{i}"))
    sweep, floor, compute = min(sweeps), min(floors), min(warm)
    ratios = [a / b for a, b in zip(sweeps, floors)]
    ns_single = predictor_ns_per_step(1)
    ns_batch = predictor_ns_per_step(8)
    rtf, ep_wall = episode_rtf()
    print(f"cores: {ncpu}; MuJoCo {mujoco.__version__}; physics steps in the standard sweep: {steps}")
    print(f"engine floor (mujoco.rollout, zero control, {ncpu} threads): {floor:.3f} s   (runs: {', '.join(f'{x:.3f}' for x in floors)})")
    print(f"standard sweep end to end (quadattitude sweep): {sweep:.3f} s   (runs: {', '.join(f'{x:.3f}' for x in sweeps)})")
    print(f"sweep / floor: best {sweep / floor:.2f}; per run (each sweep over the floor beside it): median {statistics.median(ratios):.2f}, "
          f"range {min(ratios):.2f}-{max(ratios):.2f}   (target <= 2.0, goal 1.5)")
    print(f"run_sweep in a warm process (no interpreter start, imports, numba start-up or figures): {compute:.3f} s, {compute / floor:.2f} x the floor")
    print(f"predictor cost per horizon step: {ns_single:.1f} ns for one vehicle, {ns_batch:.1f} ns per vehicle in a batch of 8   (target <= 100)")
    print(f"one 10 s predictor episode at D = 0.3 s: {ep_wall:.3f} s wall, real-time factor {rtf:.1f}")


if __name__ == "__main__":
    main()

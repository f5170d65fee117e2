"""Cost of the plant layer per control step, against a bare ``mujoco.batch.Batch`` loop, in one run.

    python benchmarks/perf_plant.py [--repeat 7] [--steps 2000]

For batch sizes 1, 8 and 64 it times, alternately in the same process,

* bare step: write ``ctrl`` and ``Batch.step()``, the least any loop on this engine can do;
* plant step: ``BatchPlant.sense()`` (state read, divergence and warning check),
  ``actuate()`` (the ctrl write, clamp and torque check) and ``step()``, which is what
  :func:`quadattitude.run_batch` and the Gymnasium env do per step besides the controller;
* the bookkeeping alone, without the physics (which is the same call in both), so that the
  overhead is measured without the physics' noise: the plant's ``sense`` + ``actuate``
  against the minimum a loop needs (copy the rates, quaternions to matrices, write ctrl).

It prints medians and ranges over ``--repeat`` runs in microseconds per step, and the
plant's bookkeeping overhead (target: < 2 % of the physics for B >= 8, the sweep's batches; at
B = 1, the Gymnasium env's case, the overhead is a larger share: the speed issue owns that).
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import mujoco.batch
import numpy as np

import quadattitude as qa
from quadattitude.plant import BatchPlant, PlantParams
from quadattitude.plant import _kernels


def _batch(B: int) -> tuple[mujoco.batch.Batch, np.ndarray, np.ndarray, np.ndarray]:
    sim = mujoco.batch.Batch(qa.load_model(), B, nthread=1)
    qpos, qvel, ctrl = sim.bind("qpos"), sim.bind("qvel"), sim.bind("ctrl")
    qpos[:] = [1.0, 0.0, 0.0, 0.0]
    qvel[:] = qa.PAPER_OMEGA0
    return sim, qpos, qvel, ctrl


def _plant(B: int) -> BatchPlant:
    p = BatchPlant([PlantParams()] * B)
    p.reset(np.tile([1.0, 0.0, 0.0, 0.0], (B, 1)), np.tile(qa.PAPER_OMEGA0, (B, 1)))
    return p


def bare(B: int, steps: int) -> float:
    sim, _, _, ctrl = _batch(B)
    u = np.full((B, 3), 1e-3)
    t0 = time.perf_counter()
    for _ in range(steps):
        ctrl[:] = u
        sim.step(None)
    return (time.perf_counter() - t0) / steps * 1e6


def plant(B: int, steps: int) -> float:
    p = _plant(B)
    u = np.full((B, 3), 1e-3)
    t0 = time.perf_counter()
    for _ in range(steps):
        p.sense()
        p.actuate(u)
        p.step()
    return (time.perf_counter() - t0) / steps * 1e6


def bookkeeping_bare(B: int, steps: int) -> float:
    _, qpos, qvel, ctrl = _batch(B)
    R, w = np.empty((B, 3, 3)), np.empty((B, 3))
    u = np.full((B, 3), 1e-3)
    t0 = time.perf_counter()
    for _ in range(steps):
        np.copyto(w, qvel)
        _kernels.quat_to_matrix(qpos, R)
        ctrl[:] = u
    return (time.perf_counter() - t0) / steps * 1e6


def bookkeeping_plant(B: int, steps: int) -> float:
    p = _plant(B)
    u = np.full((B, 3), 1e-3)
    t0 = time.perf_counter()
    for _ in range(steps):
        p.sense()
        p.actuate(u)
    return (time.perf_counter() - t0) / steps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    _kernels.warm_up()
    plant(1, 10)
    print(f"MuJoCo {mujoco.__version__}; {args.steps} steps per run, {args.repeat} runs, bare and plant alternating")
    for B in (1, 8, 64):
        b, p, kb, kp = [], [], [], []
        for _ in range(args.repeat):
            b.append(bare(B, args.steps))
            p.append(plant(B, args.steps))
            kb.append(bookkeeping_bare(B, 10 * args.steps))
            kp.append(bookkeeping_plant(B, 10 * args.steps))
        over = [y - x for x, y in zip(kb, kp)]
        med = statistics.median
        print(
            f"B = {B:2d}: step bare {med(b):7.2f} us ({min(b):.2f}-{max(b):.2f}), plant {med(p):7.2f} us "
            f"({min(p):.2f}-{max(p):.2f}); bookkeeping bare {med(kb):.2f} us, plant {med(kp):.2f} us, "
            f"overhead {med(over):.2f} us ({min(over):.2f}-{max(over):.2f}) = {100 * med(over) / med(b):.1f} % of the physics"
        )


if __name__ == "__main__":
    main()

"""Gymnasium env speed against a bare ``mj_step`` loop, and sync vs async vector envs.

    python benchmarks/perf_env.py [--repeat 5] [--steps 20000]

Prints, each the median [min, max] of ``--repeat`` runs, in one process, alternating:

1. bare ``mujoco.mj_step`` on the same model (``models/quadrotor.xml``, RK4, 1 ms) with a
   constant ctrl: the engine's own steps per second;
2. ``gymnasium.make("quadattitude/Attitude-v0")`` (delay wrapper, ``TimeLimit``, Gymnasium's
   checkers) stepped with a zero action: env steps per second and their ratio to 1
   (target: >= 0.5);
3. the training id (10 ms decisions: 10 physics steps per env step), in physics steps/s;
4. ``gymnasium.make_vec`` with 2 and 4 sub-envs, ``vectorization_mode="sync"`` and
   ``"async"``: sub-env steps per second, so the docs' advice on vector modes is measured here;
5. where one step's time goes: microseconds per call of each layer (bare ``mj_step``,
   MuJoCo's batch of one, the plant's kernels, the unwrapped env, the wrapped stack).

``--vector`` instead measures the native vector env (``make_vec(id, num_envs=N)``, every
sub-env in one MuJoCo batch) for N = 1, 16, 256, 1024: sub-env steps per second against the
engine floor (``mujoco.rollout`` of the same model, the same steps, all cores), one env,
and ``make_vec(..., "sync")`` with N sub-envs, each the median [min, max] of ``--repeat``
runs alternating in one process; then the memory of the vector env for N = 256, 1024, 4096,
each in a fresh interpreter (resident set after a reset and 10 steps, less the interpreter's
before it). Targets: >= 0.7x the floor at N = 256, no worse at 1024; >= 20x sync at 256;
memory linear in N and <= 2 GB at 4096.

``--against DIR`` instead times the benchmark id's single env in fresh interpreters,
alternating this checkout with the one in DIR (``PYTHONPATH=DIR``, e.g. a ``git worktree``
of an earlier commit), ``--repeat`` times each: a before/after on the same load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import gymnasium
import mujoco
import numpy as np

import quadattitude as qa
from quadattitude.env import ENV_ID, TRAIN_ENV_ID


def bare(n: int) -> float:
    model = qa.load_model()
    data = mujoco.MjData(model)
    data.qpos[:] = qa.so3.matrix_to_quat_wxyz(qa.PAPER_R0)
    data.ctrl[:] = 0.0
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    return n / (time.perf_counter() - t0)


def env_rate(env_id: str, n: int) -> float:
    env = gymnasium.make(env_id)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    t0 = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate


def vec_rate(num_envs: int, mode: str, n: int) -> float:
    envs = gymnasium.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode=mode)
    envs.reset(seed=0)
    a = np.zeros((num_envs, 3))
    envs.step(a)  # async: the workers are up
    t0 = time.perf_counter()
    for _ in range(n // num_envs):
        envs.step(a)
    rate = (n // num_envs) * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


def native_rate(num_envs: int, steps: int) -> float:
    """Sub-env steps/s of the native vector env of the benchmark id, zero actions."""
    envs = gymnasium.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    a = np.zeros((num_envs, 3))
    for _ in range(5):
        envs.step(a)
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(a)
    rate = num_envs * steps / (time.perf_counter() - t0)
    envs.close()
    return rate


def engine_floor(num_envs: int, steps: int) -> float:
    """Steps/s of ``mujoco.rollout`` on the env's model: ``num_envs`` states rolled ``steps``
    steps with zero control on all cores, the engine's own batch without Python in the loop."""
    from mujoco import rollout

    model = qa.load_model()
    nthread = os.cpu_count() or 1
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    x0 = np.zeros((num_envs, mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    x0[:, 1] = 1.0  # qpos = the identity quaternion (the state starts with the time)
    ctrl = np.zeros((num_envs, steps, model.nu))
    with rollout.Rollout(nthread=nthread) as r:
        r.rollout(model, datas, x0, ctrl)  # threads up, memory touched
        t0 = time.perf_counter()
        r.rollout(model, datas, x0, ctrl)
        return num_envs * steps / (time.perf_counter() - t0)


MEMORY = """
import sys, numpy as np, gymnasium, quadattitude
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
gymnasium.make_vec(quadattitude.env.ENV_ID, num_envs=2).reset(seed=0)  # kernels and model loaded
before = rss()
n = int(sys.argv[1])
envs = gymnasium.make_vec(quadattitude.env.ENV_ID, num_envs=n)
envs.reset(seed=0)
for _ in range(10):
    envs.step(np.zeros((n, 3)))
print(rss() - before)
"""


def vector_table(repeat: int) -> int:
    sizes = (1, 16, 256, 1024)
    steps = {n: max(100, 100_000 // n) for n in sizes}
    native_rate(16, 50)  # compile and warm up
    runs: dict[str, list[float]] = {}
    for _ in range(repeat):
        for n in sizes:
            runs.setdefault(f"native {n}", []).append(native_rate(n, steps[n]))
            runs.setdefault(f"floor {n}", []).append(engine_floor(n, steps[n]))
        runs.setdefault("single", []).append(env_rate(ENV_ID, 20_000))
        runs.setdefault("sync 16", []).append(vec_rate(16, "sync", 16 * 400))
        runs.setdefault("sync 256", []).append(vec_rate(256, "sync", 256 * 40))

    def fmt(v: list[float]) -> str:
        return f"{statistics.median(v) / 1e3:.1f}k [{min(v) / 1e3:.1f}k, {max(v) / 1e3:.1f}k]"

    def ratio(a: list[float], b: list[float]) -> str:
        r = [x / y for x, y in zip(a, b)]
        return f"{statistics.median(r):.2f} [{min(r):.2f}, {max(r):.2f}]"

    print(f"sub-env steps/s, median [min, max] of {repeat} runs; the floor is mujoco.rollout on {os.cpu_count()} threads\n")
    print("| N | native vector env | engine floor | native / floor |")
    print("|---|---|---|---|")
    for n in sizes:
        target = " (target >= 0.7)" if n in (256, 1024) else ""
        print(f"| {n} | {fmt(runs[f'native {n}'])} | {fmt(runs[f'floor {n}'])} | {ratio(runs[f'native {n}'], runs[f'floor {n}'])}{target} |")
    print(f"\none env ({ENV_ID}, gymnasium.make): {fmt(runs['single'])} steps/s")
    for n in (16, 256):
        print(f"make_vec(..., 'sync'), {n} sub-envs: {fmt(runs[f'sync {n}'])} sub-env steps/s; native / sync: "
              f"{ratio(runs[f'native {n}'], runs[f'sync {n}'])}" + (" (target >= 20)" if n == 256 else "")
              + f"; engine floor / sync: {ratio(runs[f'floor {n}'], runs[f'sync {n}'])}")
    print("\nmemory of the vector env, one fresh interpreter each (resident set after reset and 10 steps, less before):")
    per = []
    for n in (256, 1024, 4096):
        out = subprocess.run([sys.executable, "-c", MEMORY, str(n)], capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"perf_env: memory at N = {n}: {out.stderr.strip().splitlines()[-1:]}")
        used = int(out.stdout.strip().splitlines()[-1])
        per.append(used / n)
        print(f"  N = {n}: {used / 2**20:.0f} MB, {used / n / 1024:.0f} KB per sub-env" + (" (target <= 2048 MB)" if n == 4096 else ""))
    print(f"  per sub-env, largest / smallest of the three: {max(per) / min(per):.2f} (1 for memory linear in N)")
    return 0


def step_costs(n: int) -> dict[str, float]:
    """Microseconds per call of each layer of one env step, in this process: the bare
    ``mj_step``, MuJoCo's batch of one (``Batch.step``, what the plant steps), the plant's
    ``actuate`` + ``sense`` kernels, the unwrapped env's ``step`` and the full
    ``gymnasium.make`` stack (delay, TimeLimit, order and passive checkers)."""
    def per_call(f) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            f()
        return (time.perf_counter() - t0) / n * 1e6

    model = qa.load_model()
    data = mujoco.MjData(model)
    env = gymnasium.make(ENV_ID)
    env.reset(seed=0)
    a = np.zeros(3)
    inner = env.unwrapped
    plant = inner.plant
    out = {"bare mj_step": per_call(lambda: mujoco.mj_step(model, data))}
    out["MuJoCo Batch.step, one sim"] = per_call(lambda: plant._sim.step(None))
    out["plant actuate + sense"] = per_call(lambda: (plant.actuate(a[None]), plant.sense()))
    inner.reset(seed=0)
    out["env.unwrapped.step"] = per_call(lambda: inner.step(a))
    env.reset(seed=0)
    out["gymnasium.make stack"] = per_call(lambda: env.step(a))
    env.close()
    return out


ONE_ENV = """
import sys
sys.path.insert(0, {bench!r})
import perf_env, quadattitude
assert quadattitude.__file__.startswith(sys.argv[1]), (quadattitude.__file__, sys.argv[1])
perf_env.env_rate(perf_env.ENV_ID, 500)  # kernels loaded (or compiled) outside the timing
print(perf_env.env_rate(perf_env.ENV_ID, {n}))
"""


def against(other: str, repeat: int, n: int) -> int:
    """This checkout against ``other``, alternating, env steps/s of one env each run."""
    here = str(Path(__file__).resolve().parents[1])
    code = ONE_ENV.format(bench=str(Path(__file__).resolve().parent), n=n)
    runs: dict[str, list[float]] = {"this checkout": [], other: []}
    for i in range(repeat):
        # which side runs first alternates from pair to pair (the first of a pair can run faster)
        for name, path in (("this checkout", here), (other, other))[:: -1 if i % 2 else 1]:
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([path, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
            # cwd = the checkout: ``python -c`` puts the working directory first on sys.path
            out = subprocess.run([sys.executable, "-c", code, path], env=env, capture_output=True, text=True, cwd=path)
            if out.returncode != 0:
                raise SystemExit(f"perf_env: {name}: {out.stderr.strip().splitlines()[-1:]}")
            runs[name].append(float(out.stdout.strip().splitlines()[-1]))
    for name, v in runs.items():
        print(f"{name}: {ENV_ID} steps/s median {statistics.median(v) / 1e3:.1f}k, runs " + ", ".join(f"{x / 1e3:.1f}k" for x in v))
    ratios = [x / y for x, y in zip(runs["this checkout"], runs[other])]
    print(f"this / other, per pair: median {statistics.median(ratios):.2f} [{min(ratios):.2f}, {max(ratios):.2f}]")
    return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--against", default=None, metavar="DIR", help="a checkout to time the single env against, alternating")
    p.add_argument("--vector", action="store_true", help="the native vector env against the engine floor, one env and sync")
    a = p.parse_args()
    n = a.steps
    if a.vector:
        return vector_table(a.repeat)
    if a.against:
        return against(a.against, a.repeat, n)
    env_rate(ENV_ID, 200)  # compile and warm up
    runs: dict[str, list[float]] = {}
    for _ in range(a.repeat):
        runs.setdefault("bare", []).append(bare(n))
        runs.setdefault("env", []).append(env_rate(ENV_ID, n))
        runs.setdefault("train", []).append(10 * env_rate(TRAIN_ENV_ID, n // 10))
        for k in (2, 4):
            for mode in ("sync", "async"):
                runs.setdefault(f"vec {k} {mode}", []).append(vec_rate(k, mode, n))

    def fmt(v: list[float]) -> str:
        return f"{statistics.median(v) / 1e3:.1f}k [{min(v) / 1e3:.1f}k, {max(v) / 1e3:.1f}k]"

    ratios = [e / b for e, b in zip(runs["env"], runs["bare"])]
    print(f"steps/s, median [min, max] of {a.repeat} runs of {n:,} steps\n")
    print("| what | steps/s | / bare mj_step |")
    print("|---|---|---|")
    print(f"| bare mj_step loop | {fmt(runs['bare'])} | 1 |")
    print(f"| {ENV_ID} (delay, TimeLimit, checkers), 1 ms steps | {fmt(runs['env'])} | "
          f"{statistics.median(ratios):.3f} [{min(ratios):.3f}, {max(ratios):.3f}] (target >= 0.5) |")
    tr = [t / b for t, b in zip(runs["train"], runs["bare"])]
    print(f"| {TRAIN_ENV_ID}, physics steps (10 per env step) | {fmt(runs['train'])} | {statistics.median(tr):.3f} |")
    for k in (2, 4):
        for mode in ("sync", "async"):
            v = runs[f"vec {k} {mode}"]
            r = [x / b for x, b in zip(v, runs["bare"])]
            print(f"| make_vec {k} envs, {mode} (sub-env steps) | {fmt(v)} | {statistics.median(r):.3f} |")
    costs = [step_costs(n // 4) for _ in range(a.repeat)]
    print(f"\nwhere one env step's time goes: us per call, median [min, max] of {a.repeat} runs of {n // 4:,}")
    for key in costs[0]:
        v = [c[key] for c in costs]
        print(f"  {key}: {statistics.median(v):.1f} [{min(v):.1f}, {max(v):.1f}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

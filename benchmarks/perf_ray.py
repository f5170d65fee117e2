"""Scale-out figures: a Monte Carlo sweep on the local process pool and on Ray, same cores.

    python benchmarks/perf_ray.py [--repeat 5] [--initial random:25] [--horizon 2]

The sweep is the standard grid (lee, predictor x 6 delays x 7 inertia scales) from
``--initial random:25`` starts with a 2 s horizon: 2,100 episodes, about 4 million physics
steps. It runs with 1 and 2 workers on each executor:

* local: ``--jobs 1`` (this process) and ``--jobs 2`` (a fork process pool);
* Ray: ``--executor ray --jobs 1`` and ``--jobs 2`` against a 2-CPU Ray head on 127.0.0.1
  that this script starts (``ray start --head``) before and stops after, so cluster start-up
  is not in the figures; connecting to it and shipping the job are.

Each run is a fresh interpreter timing ``sweep_into`` (executor start, every batch, the
fsync'd CSV), imports excluded. The four configurations alternate within each repeat so
that all see the same load. Printed: episodes/s and physics steps/s per configuration
(median and range over the repeats), Ray's overhead (local / Ray throughput at the same
worker count), the parallel efficiency from 1 to 2 workers (target >= 0.85), and the time
a 1.3-million-episode study (8 scenarios x 6 delays x 7 inertia
scales x 4 controllers x 1,000 starts) would take on N cores at the measured per-core
rate and efficiency.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, sys, time
from quadattitude.harness.grid import parse_initial
from quadattitude.harness.store import iter_results
from quadattitude.harness.sweep import SweepConfig, sweep_into

out, executor, jobs, address, initial, horizon = sys.argv[1:7]
kind, n = parse_initial(initial)
config = SweepConfig(initial=kind, n_initial=n, horizon=float(horizon))
t0 = time.perf_counter()
path = sweep_into(config, out, jobs=int(jobs), executor=executor, ray_address=None if address == "-" else address)
wall = time.perf_counter() - t0
rows = list(iter_results(path))
steps = sum(round(float(r["end_time"]) / 1e-3) for r in rows)
print(json.dumps({"wall_s": wall, "episodes": len(rows), "steps": steps}))
"""

#: Ray's single-node mode: every Ray process binds and talks on 127.0.0.1 (else Ray swaps it for
#: the machine's outward address).
LOOPBACK = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}

#: A robustness study at scale: 8 scenarios x 6 delays x 7 inertia scales x 4 controllers x 1,000 starts, 10 s each.
STUDY_EPISODES = 8 * 6 * 7 * 4 * 1000
STUDY_HORIZON_S = 10.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_once(tmp: Path, executor: str, jobs: int, address: str | None, initial: str, horizon: float) -> dict[str, float]:
    out = Path(tempfile.mkdtemp(dir=tmp))
    res = subprocess.run([sys.executable, "-c", CHILD, str(out / "s"), executor, str(jobs), address or "-", initial, str(horizon)],
                         capture_output=True, text=True, check=False, env=dict(os.environ, **LOOPBACK))
    if res.returncode != 0:
        raise SystemExit(f"perf_ray: the {executor} run failed: {res.stderr.strip().splitlines()[-1:]}")
    shutil.rmtree(out)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--initial", default="random:25")
    p.add_argument("--horizon", type=float, default=2.0)
    a = p.parse_args()
    if shutil.which("ray") is None:
        print('perf_ray: needs Ray (pip install ".[ray]")', file=sys.stderr)
        return 2
    port = _free_port()
    tmp = Path(tempfile.mkdtemp(prefix="perf_ray-"))
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", **LOOPBACK)
    subprocess.run(["ray", "start", "--head", "--num-cpus=2", "--include-dashboard=false", "--node-ip-address=127.0.0.1",
                    f"--port={port}", f"--temp-dir={tmp / 'ray'}", "--disable-usage-stats"], check=True, capture_output=True, env=env)
    address = f"127.0.0.1:{port}"
    configs = [("local", 1), ("ray", 1), ("local", 2), ("ray", 2)]
    runs: dict[tuple[str, int], list[dict[str, float]]] = {c: [] for c in configs}
    try:
        for r in range(a.repeat):
            for executor, jobs in configs:
                m = run_once(tmp, executor, jobs, address if executor == "ray" else None, a.initial, a.horizon)
                runs[(executor, jobs)].append(m)
                print(f"  repeat {r + 1}: {executor:5s} {jobs} worker(s): {m['wall_s']:6.2f} s", flush=True)
    finally:
        subprocess.run(["ray", "stop", "--force"], capture_output=True, env=env)
        shutil.rmtree(tmp, ignore_errors=True)

    first = runs[configs[0]][0]
    print(f"\nMonte Carlo sweep: {first['episodes']} episodes, {first['steps']:,} physics steps ({a.initial}, horizon {a.horizon:g} s), "
          f"{a.repeat} repeats; median [min, max]\n")
    print("| executor | workers | wall (s) | episodes/s | physics steps/s |")
    print("|---|---|---|---|---|")
    rate: dict[tuple[str, int], float] = {}
    for c in configs:
        walls = [m["wall_s"] for m in runs[c]]
        eps = [m["episodes"] / w for m, w in zip(runs[c], walls)]
        sps = [m["steps"] / w for m, w in zip(runs[c], walls)]
        rate[c] = statistics.median(sps)
        print(f"| {c[0]} | {c[1]} | {statistics.median(walls):.2f} [{min(walls):.2f}, {max(walls):.2f}] | "
              f"{statistics.median(eps):.0f} [{min(eps):.0f}, {max(eps):.0f}] | "
              f"{statistics.median(sps) / 1e3:.0f}k [{min(sps) / 1e3:.0f}k, {max(sps) / 1e3:.0f}k] |")
    print()
    for w in (1, 2):
        ratios = [lm["wall_s"] / rm["wall_s"] for lm, rm in zip(runs[("local", w)], runs[("ray", w)])]
        print(f"Ray / local throughput, {w} worker(s): {statistics.median(ratios):.3f} [{min(ratios):.3f}, {max(ratios):.3f}] "
              f"(1 = no overhead; per repeat, runs side by side)")
    for ex in ("local", "ray"):
        effs = [o["wall_s"] / (2 * t["wall_s"]) for o, t in zip(runs[(ex, 1)], runs[(ex, 2)])]
        print(f"parallel efficiency 1 -> 2 workers, {ex}: {statistics.median(effs):.3f} [{min(effs):.3f}, {max(effs):.3f}] (target >= 0.85)")
    # per core with every core busy: the 2-worker Ray rate over 2 (its efficiency included);
    # the projection scales it linearly, which a real cluster's network and scheduler only approach
    per_core = rate[("ray", 2)] / 2
    steps_study = STUDY_EPISODES * STUDY_HORIZON_S / 1e-3
    print(f"\nA study of {STUDY_EPISODES:,} episodes of {STUDY_HORIZON_S:g} s = {steps_study:.3g} physics steps at most "
          f"(no early divergence). At Ray's {per_core / 1e3:.1f}k steps/s per core (2 workers, median), scaled linearly:")
    for cores in (2, 64, 1024):
        hours = steps_study / (per_core * cores) / 3600
        print(f"  {cores:5d} cores: {hours:8.2f} h")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

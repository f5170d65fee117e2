"""Peak memory of a 100,000-episode sweep against a 1,000-episode one.

    python benchmarks/perf_memory.py [--repeat 5] [--jobs 2]

Runs ``quadattitude sweep --initial random:N --horizon 0.02`` as a subprocess for N = 12
(84 x 12 = 1,008 episodes) and N = 1200 (100,800 episodes), alternating, ``--repeat`` times.
The horizon is short so that the episode count, not the physics, is what grows: the memory
that scales with a sweep's size is the driver's (the episode list, the pending batches, the
CSV and the tables), which does not depend on how long each episode runs.

Memory is the **proportional set size** (PSS, ``/proc/PID/smaps_rollup``) summed over the
sweep's process tree (the driver and its workers), sampled every 20 ms: forked workers share
the driver's pages, which a sum of RSS would count twice. Prints the peaks, median [min, max],
and their ratio per pair (target <= 1.2). Linux only.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def spread(xs: list[float], fmt: str = ".2f") -> str:
    return f"{statistics.median(xs):{fmt}} [{min(xs):{fmt}}, {max(xs):{fmt}}]"


def _children(pid: int) -> list[int]:
    out = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            text = (task / "children").read_text().split()
            out.extend(int(c) for c in text)
    except OSError:
        pass
    return out


def _pss_kb(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def tree_pss_kb(root: int) -> int:
    total, stack = 0, [root]
    while stack:
        pid = stack.pop()
        total += _pss_kb(pid)
        stack.extend(_children(pid))
    return total


def peak_memory(n_initial: int, out: Path, jobs: int) -> tuple[float, float, int]:
    """(peak PSS of the tree in MB, wall s, episodes written)."""
    cmd = [sys.executable, "-m", "quadattitude.cli", "sweep", "--initial", f"random:{n_initial}", "--horizon", "0.02",
           "--jobs", str(jobs), "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    peak = 0
    while proc.poll() is None:
        peak = max(peak, tree_pss_kb(proc.pid))
        time.sleep(0.02)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"perf_memory: {' '.join(cmd)} exited with {proc.returncode}")
    with open(out / "results.csv") as fh:
        rows = sum(1 for _ in fh) - 1
    return peak / 1024, wall, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    small, large, walls = [], [], {12: [], 1200: []}
    counts = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for n, sink in ((12, small), (1200, large)):
                mb, wall, rows = peak_memory(n, Path(tmp) / f"m{n}-{i}", args.jobs)
                sink.append(mb)
                walls[n].append(wall)
                counts[n] = rows
            print(f"run {i + 1}/{args.repeat} done", file=sys.stderr, flush=True)
    ratios = [b / a for a, b in zip(small, large)]
    print(f"{args.repeat} runs, --jobs {args.jobs}, peak PSS of the process tree, median [min, max]\n")
    print("| sweep | episodes | wall (s) | peak memory (MB) |")
    print("|---|---|---|---|")
    print(f"| `--initial random:12 --horizon 0.02` | {counts[12]:,} | {spread(walls[12], '.1f')} | {spread(small, '.0f')} |")
    print(f"| `--initial random:1200 --horizon 0.02` | {counts[1200]:,} | {spread(walls[1200], '.1f')} | {spread(large, '.0f')} |")
    met = "met" if statistics.median(ratios) <= 1.2 else "not met"
    print(f"\npeak memory 100,800 / 1,008 episodes, per pair: **{spread(ratios)}** (target <= 1.2: {met})")


if __name__ == "__main__":
    main()

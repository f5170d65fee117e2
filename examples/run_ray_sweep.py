"""
A sweep on Ray, checked against the same sweep run locally
==========================================================

The harness runs a sweep's batches wherever its executor puts them: in this process, a
process pool, or Ray tasks (``executor="ray"``, the extra ``quadattitude[ray]``). This
example runs one small grid twice through the Python API,
:func:`quadattitude.harness.run_sweep`, once in this process and once on a Ray instance
started for the run (``ray_address="local"``; a cluster's address, or ``None`` for
``RAY_ADDRESS`` or a cluster running on this machine, runs it there instead), and checks
that the rows agree: every episode's random streams come from the seed and the index of
its start, not from where it ran.
"""

import statistics
import tempfile
from pathlib import Path

from quadattitude.harness import SweepConfig, run_sweep

# %%
# The grid: Lee and the predictor at two delays, the nominal inertia, four random starts
# of 5 s each: 16 episodes.

config = SweepConfig(
    controllers=("lee", "predictor"),
    delays=(0.05, 0.1),
    inertia_scales=((1.0, 1.0, 1.0),),
    initial="random",
    n_initial=4,
    horizon=5.0,
)
out = Path(tempfile.mkdtemp(prefix="ray-sweep-"))

# %%
# Locally, then on Ray
# --------------------
# ``jobs=2`` is the number of Ray tasks in flight (and the CPUs of the local instance);
# the instance is shut down when the sweep ends. Each call writes ``config.json`` and the
# durable ``results.csv`` into its own directory and returns the rows sorted by episode id.

local_rows = run_sweep(config, out / "local")
ray_rows = run_sweep(config, out / "ray", executor="ray", ray_address="local", jobs=2)
print(f"local: {len(local_rows)} rows; Ray: {len(ray_rows)} rows")

# %%
# The rows agree
# --------------
# Every column but ``wall_s`` (the wall time of the episode's batch) is the same, digit for
# digit.


def without_wall(rows):
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


same = without_wall(local_rows) == without_wall(ray_rows)
print(f"rows identical without wall_s: {same}")
assert same

# %%
# What the sweep found, per controller and delay (from the Ray run's rows):

print(f"{'controller':10s} {'D (s)':>6s} {'settled':>8s} {'diverged':>9s} {'median final (deg)':>19s}")
for controller in config.controllers:
    for delay in config.delays:
        cell = [r for r in ray_rows if r["controller"] == controller and float(r["delay"]) == delay]
        settled = sum(r["converged"] == "true" for r in cell)
        diverged = sum(r["diverged"] == "true" for r in cell)
        median = statistics.median(float(r["final_angle_deg"]) for r in cell)
        print(f"{controller:10s} {delay:6.2f} {settled:5d}/{len(cell)} {diverged:6d}/{len(cell)} {median:19.2f}")

# %%
# Lee's controller diverges from every start at D = 0.1 s and the predictor from none; an
# episode "settles" when it ends within the 1 degree band, which two of the four starts of
# every other cell reach in these 5 s. The same grid on a cluster is one argument away (``ray_address="HOST:PORT"``, or
# ``None`` on a node of the cluster); :doc:`../ray` says what runs where, what is shipped to
# the workers and what happens when a worker or the head is lost.

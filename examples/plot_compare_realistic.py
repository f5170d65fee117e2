"""
Controllers in the realistic scenario
=====================================

The ``realistic`` scenario has the x500's rotors (at most 2.99 N m), a 50 ms motor lag, a noisy
IMU with a turn-on gyro bias, a constant 0.05 N m disturbance torque, gusts and a jittering
delay. This example compares four entries of the benchmark suite there: Lee's geometric
controller (``lee``), PX4's attitude cascade (``px4``), the paper's predictor (``predictor``)
and the predictor with a disturbance observer (``predictor-dob``). It runs them at two delays
from a handful of random starts. This is a reduced ``quadattitude bench``, run through the
Python API: every entry uses the options the package ships for this scenario and delay, and
all entries start from the same states with the same noise. It prints the success rate and
median settling time per cell and draws the score card's figure.
"""

# %%
# A reduced suite
# ---------------
# ``quadattitude-bench/2`` is the suite that ``quadattitude bench`` runs.
# ``with_changes`` replaces some of its axes, and the suite id becomes
# ``quadattitude-bench/2+custom``. The run writes one sweep directory per scenario into a
# temporary directory and returns the score card.

import tempfile

import matplotlib.pyplot as plt

from quadattitude.harness.bench import run_bench
from quadattitude.harness.suites import SUITES
from quadattitude.plots import plot_scorecard

suite = SUITES["quadattitude-bench/2"].with_changes(
    controllers=("lee", "px4", "predictor", "predictor-dob"),
    scenarios=("realistic",),
    delays_s=(0.1, 0.2),
    n_initial=6,
)
print(f"{suite.suite_id}: {suite.n_episodes} episodes of {suite.horizon_s:g} s")

card = run_bench(suite, tempfile.mkdtemp(prefix="quadattitude-example-"))

# %%
# Success and settling time
# -------------------------
# Success means settling in the scenario's band (attitude error below 5 deg and
# ``|Omega|`` below 0.11 rad/s for a first dwell of 1 s) within the 10 s horizon. The
# interval is the 95 % Wilson interval. The median settling time counts an episode that
# never settled as never settling, so it reads "> 10" when half or more did not settle. The
# ceiling is the success rate of the perfect-knowledge reference at that delay.

horizon = suite.horizon_s


def seconds(t):
    return f"> {horizon:g}" if t == float("inf") else f"{t:.2f}"


print(f"{'controller':14s} {'D (s)':>5s}  {'success [95 % CI]':22s} {'median settling (s)':>19s}  options")
for c in card.cells:
    success = f"{c.successes}/{c.n} = {100 * c.success_rate:3.0f} % [{100 * c.success_ci[0]:.0f}, {100 * c.success_ci[1]:.0f}]"
    print(f"{c.controller:14s} {c.delay_s:5g}  {success:22s} {seconds(c.settling_median_s):>19s}  {c.options_source}")
for d, ceil in sorted(card.ceilings["realistic"].items()):
    print(f"ceiling at D = {d:g} s: {100 * ceil['success_rate']:.2f} % ({ceil['method']})")

# %%
# The ranking
# -----------
# Entries are ranked by paired sign tests, on success and then on the RMS error, over the
# episodes that started from the same state with the same noise. Six starts per cell
# separate few pairs, so most entries share a rank ("1=").

for row in card.ranked("realistic"):
    print(f"{card.rank_label(row.controller, 'realistic'):3s} {row.controller:14s} mean success {100 * row.mean_success:5.1f} %")
print(card.separation("realistic"))

# %%
# The figure
# ----------
# :func:`quadattitude.plots.plot_scorecard` draws the success rate with its interval and the
# ceiling (top), and the median settling time with its interval (bottom). A hollow marker on
# the 10 s line is a median that did not settle.

fig = plot_scorecard(card)
fig.set_size_inches(8.0, 6.4)  # one column per scenario: give a single scenario the room of two
plt.show()

"""Rows of the suite-2 card that the tuning, not the law, sets: each tuned entry's objective
and settled count on its 16 tuning starts (the tuning stream, the robust conditions), beside
a point of the same search box that does better.

    python benchmarks/tuning_holes.py

* ``pd-i`` in ``rotors`` at 0.25 and 0.3 s: its tuned file, and ``pd``'s tuned gains at the
  box's corner k_I = 0.01, i_zone = 0.02 (integral action all but off);
* ``px4`` in ``rotors`` at 0.2 and 0.3 s: its tuned file, and the same options with the
  0.15 s file's ``yaw_rate_k``.

Prints ``objective / settled of 16`` for each; docs/scorecard.md quotes them.
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np

from quadattitude.harness.tune import ROBUST_DELAY, ROBUST_INERTIA, evaluate_candidates, robust_conditions
from quadattitude.sim.initial import initial_conditions
from quadattitude.plant.params import STREAM_TUNE
from quadattitude.plant.scenario import scenario as as_scenario


def tuned(entry: str, scenario: str) -> dict[float, dict[str, float]]:
    text = resources.files("quadattitude").joinpath(f"tuned/bench-2/{entry}-{scenario}.json").read_text()
    return {round(r["delay_s"], 9): r["options"] for r in json.loads(text)["delays"]}


def main() -> None:
    ics = initial_conditions("random", 16, 0, STREAM_TUNE)
    R0 = np.array([r for _, r, _ in ics])
    w0 = np.array([w for _, _, w in ics])
    conditions = robust_conditions(ROBUST_DELAY, ROBUST_INERTIA)
    scenario = as_scenario("rotors")

    def score(entry: str, options: dict[str, float], d: float) -> str:
        (j,), (k,) = evaluate_candidates(entry, [options], {}, d, scenario, R0, w0, 10.0, 10.0, 0, None, conditions)
        return f"{j:.2f} / {k} of 16"

    pd, pd_i, px4 = tuned("pd", "rotors"), tuned("pd-i", "rotors"), tuned("px4", "rotors")
    for d in (0.25, 0.3):
        print(f"pd-i rotors D = {d:g} s: tuned {score('pd-i', pd_i[d], d)}; "
              f"pd's gains, k_I 0.01, i_zone 0.02: {score('pd-i', {**pd[d], 'k_I': 0.01, 'i_zone': 0.02}, d)}")
    for d in (0.2, 0.3):
        print(f"px4 rotors D = {d:g} s: tuned {score('px4', px4[d], d)}; "
              f"yaw_rate_k of the 0.15 s file: {score('px4', {**px4[d], 'yaw_rate_k': px4[0.15]['yaw_rate_k']}, d)}")


if __name__ == "__main__":
    main()

"""Each tuned entry past its delay: its options tuned at D, run at the true delay 1.1 D.

    python benchmarks/tuned_past_delay.py [DIR] [--factor 1.1] [--starts 32]

For every ``*.json`` in DIR (default ``benchmarks/tuned``) and every tuned delay D: the
controller with the options tuned at D and D_hat = D (if it compensates a delay), in the
scenario it was tuned for, from ``--starts`` evaluation starts (seed 0, the evaluation stream,
the same noise per start), at the true delay D and at ``factor`` x D (rounded to 1 ms).
Prints settled / starts at each, and how many diverged: a robust tuning keeps them close.
"""

from __future__ import annotations

import argparse
import glob
import json
from pathlib import Path

import numpy as np

from quadattitude.controllers import controller_spec
from quadattitude.sim.initial import initial_conditions
from quadattitude.plant import episode_seed
from quadattitude.plant.limits import ActuatorLimits
from quadattitude.plant.scenario import scenario as as_scenario
from quadattitude.sim import controller_groups, run_batch


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", nargs="?", default=str(Path(__file__).resolve().parent / "tuned"))
    ap.add_argument("--factor", type=float, default=1.1)
    ap.add_argument("--starts", type=int, default=32)
    a = ap.parse_args()
    ics = initial_conditions("random", a.starts, 0)
    R0 = np.array([r for _, r, _ in ics])
    w0 = np.array([w for _, _, w in ics])
    for path in sorted(glob.glob(str(Path(a.dir) / "*.json"))):
        data = json.loads(Path(path).read_text())
        name, scenario = data["controller"], as_scenario(data["scenario"]["name"])
        compensates = controller_spec(name).compensates_delay
        cells = []
        for entry in data["delays"]:
            D = float(entry["delay_s"])
            for factor in (1.0, a.factor):
                true = round(factor * D * 1000) / 1000
                order, groups = controller_groups([(name, true, D if compensates else None)] * a.starts, {name: entry["options"]},
                                                  actuator_limits=ActuatorLimits.of(scenario.plant_params()))
                res = run_batch(groups, true, 10.0, R0[order], w0[order], [scenario.plant_params()] * a.starts,
                                seeds=[episode_seed(0, i) for i in order], success_band=(scenario.success_angle_deg, scenario.success_rate_rad_s),
                                delay_process=scenario.delay_process, success_dwell_s=scenario.success_dwell_s)
                settled = sum(res.metrics(b).converged for b in range(a.starts))
                cells.append(f"D={D:g}x{factor:g}:{settled}/{a.starts}" + (f"({int(res.diverged.sum())} diverged)" if res.diverged.any() else ""))
        print(name, scenario.name, " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

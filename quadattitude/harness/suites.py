"""The versioned benchmark suites, and the tuned files that ship with them.

A :class:`BenchSuite` names the controllers, scenarios, delays and initial conditions of a
benchmark run, which of its scenarios are ranked, and the package directory of its tuned files.

* ``quadattitude-bench/2`` (the default of ``quadattitude bench``): nine entries, from the
  baselines (``lee``, ``pd``, ``px4``, and ``lee-i``, ``pd-i`` with integral action) to the
  predictors (``predictor``, ``predictor-omega``, ``predictor-lag``, ``predictor-dob``);
  ranked only in scenarios with declared actuator limits (``rotors``: ideal sensors, real
  rotors; ``realistic``), ``paper`` run beside them as the reproduction, unranked; 64 random
  starts per cell; every entry with its options tuned for each ranked scenario and delay by
  ``quadattitude tune-suite`` with the same budget (files in ``quadattitude/tuned/bench-2``).
* ``quadattitude-bench/1``: the first suite (four entries, ``paper`` and ``realistic``, both
  ranked, 32 starts), reproducible by its id; its tuned files live in ``benchmarks/tuned``.

Each has a ``-quick`` variant (two delays, eight starts) for CI and for trying it out.
Changing an axis makes the id ``<id>+custom``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .. import _validate
from ..controllers import controller_spec
from ..plant.limits import ActuatorLimits
from ..plant.scenario import scenario as as_scenario
from ..model import STANDARD_DELAYS

__all__ = ["BenchSuite", "SUITES", "DEFAULT_SUITE", "MAX_BENCH_EPISODES", "STANDARD_DELAYS", "packaged_tuned", "suite_by_id"]

#: The most episodes one bench run may hold (a 10 s episode is 10^4 physics steps).
MAX_BENCH_EPISODES: int = 200_000
#: Ranking rules: every scenario, or only scenarios whose actuators have declared limits.
RANK_RULES = ("all", "physical")


@dataclass(frozen=True)
class BenchSuite:
    """The axes of a benchmark run; ``suite_id`` versions them.

    ``rank``: ``"all"`` ranks every scenario; ``"physical"`` only those with declared actuator
    limits (:class:`~quadattitude.plant.limits.ActuatorLimits`), the others are scored and
    shown unranked. ``tuned_dir``: the package directory (``quadattitude/tuned/<dir>``) of
    the suite's tuned files, used unless the run asks for defaults.
    """

    suite_id: str = "quadattitude-bench/1"
    controllers: tuple[str, ...] = ("lee", "pd", "predictor", "predictor-omega")
    scenarios: tuple[str, ...] = ("paper", "realistic")
    delays_s: tuple[float, ...] = STANDARD_DELAYS
    n_initial: int = 32
    seed: int = 0
    horizon_s: float = 10.0
    rank: str = "all"
    tuned_dir: str | None = None

    def with_changes(self, **changes: Any) -> BenchSuite:
        """This suite with some axes replaced; the id becomes ``<id>+custom`` if any differs."""
        changes = {k: v for k, v in changes.items() if v is not None}
        new = dataclasses.replace(self, **changes)
        if any(getattr(new, k) != getattr(self, k) for k in changes) and not self.suite_id.endswith("+custom"):
            new = dataclasses.replace(new, suite_id=self.suite_id + "+custom")
        return new

    @property
    def n_episodes(self) -> int:
        return len(self.controllers) * len(self.scenarios) * len(self.delays_s) * self.n_initial

    def ranked(self, scenario: Any) -> bool:
        """Whether the suite ranks its entries in ``scenario`` (a name or a TOML file)."""
        if self.rank == "all":
            return True
        return ActuatorLimits.of(as_scenario(scenario).plant_params()).limited

    def ranked_scenarios(self) -> tuple[str, ...]:
        """The scenarios whose entries are ranked, in suite order."""
        return tuple(w for w in self.scenarios if self.ranked(w))

    def validate(self) -> None:
        """Raise ``ValueError`` naming the bad axis before anything runs or is written."""
        for axis, values in (("--controllers", self.controllers), ("--scenarios", self.scenarios), ("--delays", self.delays_s)):
            if not values:
                raise ValueError(f"{axis} is empty")
            if len(set(values)) != len(values):
                raise ValueError(f"{axis} has repeated values: {', '.join(map(str, values))}")
        _validate.integer(self.n_initial, "--initial random:N", low=1, high=100_000)
        _validate.integer(self.seed, "--seed", low=0)
        if self.rank not in RANK_RULES:
            raise ValueError(f"suite rank rule must be one of {', '.join(RANK_RULES)}, got {self.rank!r}")
        if self.n_episodes > MAX_BENCH_EPISODES:
            raise ValueError(f"the suite holds {self.n_episodes} episodes, more than {MAX_BENCH_EPISODES}; use fewer --delays or initial conditions")
        for name in self.controllers:
            controller_spec(name)
        names: dict[str, str] = {}
        for spec in self.scenarios:
            scenario = as_scenario(spec).name
            if scenario in names:
                raise ValueError(f"--scenarios: {names[scenario]} and {spec} are both named {scenario!r}; a bench run scores each scenario once")
            names[scenario] = spec

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["n_episodes"] = self.n_episodes
        return d


_SUITE2_ENTRIES = ("lee", "lee-i", "pd", "pd-i", "px4", "predictor", "predictor-omega", "predictor-lag", "predictor-dob")
_SUITE2 = BenchSuite(
    suite_id="quadattitude-bench/2", controllers=_SUITE2_ENTRIES, scenarios=("paper", "rotors", "realistic"),
    n_initial=64, rank="physical", tuned_dir="bench-2",
)
_SUITE1 = BenchSuite()

#: The suites by id; ``quadattitude bench`` runs :data:`DEFAULT_SUITE`, ``--quick`` its ``-quick`` variant.
SUITES: dict[str, BenchSuite] = {
    s.suite_id: s
    for s in (
        _SUITE2,
        # about two minutes on a 2-core machine: two delays, eight starts
        dataclasses.replace(_SUITE2, suite_id="quadattitude-bench/2-quick", delays_s=(0.1, 0.3), n_initial=8),
        _SUITE1,
        dataclasses.replace(_SUITE1, suite_id="quadattitude-bench/1-quick", delays_s=(0.1, 0.2, 0.3), n_initial=8),
    )
}
DEFAULT_SUITE: str = "quadattitude-bench/2"


def suite_by_id(suite_id: str, quick: bool = False) -> BenchSuite:
    """The suite ``suite_id`` (``quadattitude-bench/2`` or ``2``, ...), or its quick variant."""
    key = suite_id if suite_id.startswith("quadattitude-bench/") else f"quadattitude-bench/{suite_id}"
    if quick and not key.endswith("-quick"):
        key += "-quick"
    if key not in SUITES:
        raise ValueError(f"--suite {suite_id}: no such suite; suites: {', '.join(SUITES)}")
    return SUITES[key]


def packaged_tuned(suite: BenchSuite) -> list[str]:
    """The tuned files that ship with ``suite`` for its controllers and ranked scenarios (paths)."""
    if suite.tuned_dir is None:
        return []
    root = Path(str(resources.files("quadattitude") / "tuned" / suite.tuned_dir))
    if not root.is_dir():
        return []
    from .tuned import load_tuned

    scenarios = {as_scenario(w).name for w in suite.scenarios}
    out = []
    for path in sorted(root.glob("*.json")):
        data = load_tuned(str(path))
        if data["controller"] in suite.controllers and data["scenario"]["name"] in scenarios:
            out.append(str(path))
    return out

"""A sweep's configuration: :class:`SweepConfig`, the grid of a benchmark sweep (controllers x
delays x inertia scales x delay mismatch x starts x scenarios), its checks and its JSON record.

:func:`~quadattitude.harness.sweep.episodes` expands it into the runner's episodes and
:func:`~quadattitude.harness.sweep.run_sweep` runs them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate
from ..controllers import DEFAULT_K_OMEGA, DEFAULT_K_R, controller_spec, load_plugin, make_controller
from ..model import CONTROL_DT, STANDARD_DELAYS
from ..plant import PlantParams, Scenario
from ..plant.scenario import scenario as as_scenario
from .grid import check_scales

__all__ = ["SweepConfig", "STANDARD_SCALES", "STANDARD_DELAYS"]

STANDARD_SCALES: tuple[float, ...] = (0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3)

_Options = tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]


def _freeze_options(options: Mapping[str, Mapping[str, Any]] | _Options) -> _Options:
    items = options.items() if isinstance(options, Mapping) else options
    out = []
    for name, opts in items:
        pairs = opts.items() if isinstance(opts, Mapping) else opts
        out.append((str(name), tuple(sorted((str(k), tuple(v) if isinstance(v, list) else v) for k, v in pairs))))
    return tuple(sorted(out))


def _resolve_scenarios(specs: tuple[str, ...]) -> tuple[tuple[str, Scenario], ...]:
    out: dict[str, Scenario] = {}
    for spec in specs:
        scenario = as_scenario(spec)
        if scenario.name in out:
            raise ValueError(f"--scenarios: two scenarios are named {scenario.name!r}")
        out[scenario.name] = scenario
    return tuple(out.items())


@dataclass(frozen=True)
class SweepConfig:
    """A benchmark grid. Inertia scale = true plant inertia / controller's model inertia.

    The controllers' model inertia is the paper's; the plant's is ``scale * PAPER_INERTIA``
    per axis. ``delay_mismatch`` is D_hat / D for controllers that compensate a delay
    (their spec says so); D_hat is rounded to the nearest control period and recorded.

    ``k_R``, ``k_Omega`` are the shorthand for every controller that declares those
    options; ``controller_options`` (``{name: {option: value}}``, the CLI's ``--set``) sets
    any declared option of one controller and wins over the shorthand. ``plugins`` are
    modules imported (in every worker too) before the controllers are looked up. ``plant``
    is the base plant of every episode; an inertia scale multiplies its inertia.
    ``scenarios`` (names of ``quadattitude.plant.SCENARIOS`` or TOML files) is the
    outermost grid axis: each scenario's effects replace the base plant's (the ``paper``
    scenario keeps them) and its success band judges settling. Random effects draw from
    ``episode_seed(seed, index of the initial condition)`` (common random numbers: every
    controller, delay and inertia scale sees the same noise from the same start), the same
    on any executor and any ``--jobs``.
    """

    controllers: tuple[str, ...] = ("lee", "predictor")
    delays: tuple[float, ...] = STANDARD_DELAYS
    inertia_scales: tuple[tuple[float, float, float], ...] = tuple((s, s, s) for s in STANDARD_SCALES)
    delay_mismatch: tuple[float, ...] = (1.0,)
    initial: str = "paper"
    n_initial: int = 1
    seed: int = 0
    k_R: float = DEFAULT_K_R
    k_Omega: float = DEFAULT_K_OMEGA
    horizon: float = 10.0
    control_dt: float = CONTROL_DT
    controller_options: _Options = field(default=())
    plugins: tuple[str, ...] = ()
    plant: PlantParams = field(default_factory=PlantParams)
    scenarios: tuple[str, ...] = ("paper",)
    #: tuned options per controller and delay (``quadattitude tune``'s tuned.json, ``--tuned``):
    #: ``((controller, ((delay_s, ((option, value), ...)), ...)), ...)``; they override the
    #: shorthand and ``controller_options`` for that controller at that delay
    tuned: tuple[tuple[str, tuple[tuple[float, tuple[tuple[str, Any], ...]], ...]], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "controller_options", _freeze_options(self.controller_options))
        object.__setattr__(self, "plugins", tuple(self.plugins))
        object.__setattr__(self, "scenarios", tuple(str(s) for s in self.scenarios))
        object.__setattr__(self, "tuned", tuple(
            (str(name), tuple((float(d), tuple(sorted((str(k), v) for k, v in dict(opts).items()))) for d, opts in per_delay))
            for name, per_delay in self.tuned
        ))

    def tuned_for(self, name: str, delay_s: float) -> dict[str, Any] | None:
        """The tuned options of ``name`` at ``delay_s``, or None when it was not tuned."""
        for n, per_delay in self.tuned:
            if n == name:
                for d, opts in per_delay:
                    if abs(d - delay_s) < 1e-6:
                        return controller_spec(name).resolve(dict(opts))
                raise ValueError(f"--tuned: {name} was not tuned at D = {delay_s:g} s (tuned: {', '.join(f'{d:g}' for d, _ in per_delay)})")
        return None

    def scenarios_by_name(self) -> dict[str, Scenario]:
        """The scenarios by name (a TOML file's name is its stem), read from their specs."""
        return dict(_resolve_scenarios(self.scenarios))

    def load_plugins(self) -> None:
        """Import the ``plugins`` modules (they register controllers)."""
        for module in self.plugins:
            load_plugin(module)

    def options_for(self, name: str) -> dict[str, Any]:
        """The options controller ``name`` is built with: the ``--gains`` shorthand where it
        declares ``k_R`` / ``k_Omega``, then its ``controller_options``, all checked by its spec."""
        spec = controller_spec(name)
        opts: dict[str, Any] = {}
        for key, value in (("k_R", self.k_R), ("k_Omega", self.k_Omega)):
            if spec.has_option(key):
                opts[key] = value
        opts.update(dict(dict(self.controller_options).get(name, ())))
        return spec.resolve(opts)

    def prepare(self) -> SweepConfig:
        """The boundary's one call before a sweep runs or writes anything: import the
        ``plugins`` (:meth:`load_plugins`), check every value (:meth:`validate`) and let each
        controller's factory check its options (:meth:`check_factories`). Returns ``self``."""
        self.load_plugins()
        self.validate()
        self.check_factories()
        return self

    def check_factories(self) -> None:
        """Build each controller once with its options at the first delay, so that a
        factory's own refusal of a value (a plugin's, say) is a one-line ``ValueError``
        before anything runs; nothing is kept."""
        for name in self.controllers:
            make_controller(name, delay=self.delays[0], control_dt=self.control_dt, **self.options_for(name))

    def validate(self) -> None:
        """Raise ``ValueError`` with a one-line reason for any invalid axis or value. Only
        checks: it imports nothing and builds nothing, so a plugin's controllers must be
        registered first (:meth:`prepare` does both)."""
        if not self.controllers:
            raise ValueError("--controllers is empty")
        if not self.scenarios:
            raise ValueError("--scenarios is empty")
        self.scenarios_by_name()
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError("--controllers has repeated names")
        for axis, values in (("--delays", self.delays), ("--inertia-scales", self.inertia_scales), ("--delay-mismatch", self.delay_mismatch)):
            if not values:
                raise ValueError(f"{axis} is empty")
        for d in self.delays:
            _validate.delay_steps(d, self.control_dt, "--delays value")
        if not isinstance(self.plant, PlantParams):
            raise ValueError(f"plant must be a quadattitude.plant.PlantParams, got {self.plant!r}")
        check_scales(list(self.inertia_scales), "--inertia-scales", self.plant.inertia_array)
        for m in self.delay_mismatch:
            if not (math.isfinite(m) and m >= 0):
                raise ValueError(f"--delay-mismatch values must be finite and >= 0, got {_validate.show(m)}")
            if m * max(self.delays) > _validate.MAX_DELAY_S:
                raise ValueError(f"--delay-mismatch {m:g}: D_hat = {m:g} x {max(self.delays):g} s is longer than the longest model delay {_validate.MAX_DELAY_S:g} s")
        if self.initial == "random":
            _validate.integer(self.n_initial, "--initial random:N", low=1, high=_validate.MAX_INITIAL)
        n = self.n_episodes
        if n > _validate.MAX_EPISODES:
            raise ValueError(f"the grid holds {n} episodes, more than {_validate.MAX_EPISODES} in one sweep; split it (fewer --delays, --inertia-scales, --initial) into several sweeps")
        _validate.integer(self.seed, "--seed", low=0)
        _validate.gain(self.k_R, "k_R (--gains)")
        _validate.gain(self.k_Omega, "k_Omega (--gains)")
        _validate.horizon_steps(self.horizon, self.control_dt, "--horizon")
        if self.initial not in ("paper", "random") or self.n_initial < 1:
            raise ValueError(f"--initial must be 'paper' or 'random:N', got {self.initial}:{self.n_initial}")
        for name, opts in self.controller_options:
            if name not in self.controllers:
                raise ValueError(f"--set names controller {name!r}, which is not in --controllers ({', '.join(self.controllers)})")
            if controller_spec(name).compensates_delay and any(k == "delay_model" for k, _ in opts):
                raise ValueError(f"--set {name}.delay_model: the sweep sets D_hat per episode; use --delay-mismatch")
        for name in self.controllers:
            self.options_for(name)  # a registered name, with declared options of the declared types
        for name, _ in self.tuned:
            if name not in self.controllers:
                raise ValueError(f"--tuned tunes {name!r}, which is not in --controllers ({', '.join(self.controllers)})")
            for d in self.delays:
                self.tuned_for(name, _validate.delay_steps(d, self.control_dt) * self.control_dt)

    @property
    def n_episodes(self) -> int:
        """Episodes in the grid, counted without building it."""
        n_ic = 1 if self.initial == "paper" else self.n_initial
        per_delay = sum(len(self.delay_mismatch) if controller_spec(c).compensates_delay else 1 for c in self.controllers)
        return len(self.scenarios) * per_delay * len(self.delays) * len(self.inertia_scales) * n_ic

    def as_dict(self) -> dict[str, Any]:
        """The configuration as JSON data, with each controller's resolved options and factory."""
        d: dict[str, Any] = {f: getattr(self, f) for f in self.__dataclass_fields__}
        d["controller_options"] = {name: dict(opts) for name, opts in self.controller_options}
        d["tuned"] = {name: [{"delay_s": dl, "options": dict(o)} for dl, o in per_delay] for name, per_delay in self.tuned}
        d["plant"] = self.plant.as_dict()
        d["scenario_parameters"] = {name: w.as_dict() for name, w in self.scenarios_by_name().items()}
        specs = {}
        for name in self.controllers:
            spec = controller_spec(name)
            specs[name] = {
                "factory": f"{getattr(spec.factory, '__module__', '?')}:{getattr(spec.factory, '__qualname__', repr(spec.factory))}",
                "compensates_delay": spec.compensates_delay,
                "shadows_builtin": spec.shadows_builtin,
                "options": self.options_for(name),
            }
        d["controller_specs"] = specs
        return json.loads(json.dumps(d, default=_json_default))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    raise TypeError(f"{obj!r} is not JSON data")

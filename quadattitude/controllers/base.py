"""The controller interface, declared options and capabilities, and the registry by name.

A controller is registered with a :class:`ControllerSpec`: its factory, its options (name,
type, default, valid range, tunable or not) and its capabilities (does it compensate a
model delay D_hat, does its factory want the true delay or the control period). The CLI,
the sweep configuration and the tuner read the spec instead of building a controller to
probe it, and options flow from them to the factory untouched.

Third-party controllers come in three ways, all equivalent:

* ``register(name, factory, options=[Option(...)], ...)`` in a script or a module;
* ``--plugin MODULE`` on the command line imports a module that calls :func:`register`;
* an installed distribution declares the entry point group ``quadattitude.controllers``
  (``name = "module:factory"``); it is loaded the first time the name is looked up.

Undeclared factories still work: their keyword parameters with defaults become options
(type from the default, no range, not tunable), and parameters named ``delay`` and
``control_dt`` are the capabilities.
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate

__all__ = [
    "Controller",
    "ControllerFactory",
    "ControllerSpec",
    "Option",
    "ENTRY_POINT_GROUP",
    "register",
    "make_controller",
    "controller_spec",
    "available_controllers",
    "load_plugin",
    "register_prefix",
    "ensure_registered",
    "register_spec",
    "as_batch",
    "DEFAULT_K_R",
    "DEFAULT_K_OMEGA",
]

#: Default attitude gain k_R (N m per unit of e_R). With k_Omega below, Lee's linearised
#: delay margin is 0.0817 s about x (quadattitude.analysis.margins): below the paper's D = 0.1 s.
DEFAULT_K_R: float = 2.0
#: Default rate gain k_Omega (N m s / rad).
DEFAULT_K_OMEGA: float = 1.5
#: Entry-point group of third-party controllers: ``name = "module:factory"``.
ENTRY_POINT_GROUP: str = "quadattitude.controllers"


@runtime_checkable
class Controller(Protocol):
    """What the simulator, the sweep harness and the Gymnasium tools call.

    A controller maps measured states to body torques, one control period at a time, for
    a batch of independent vehicles (a single vehicle is a batch of one). It may keep
    state between calls (the predictor records the commands it has issued);
    :meth:`reset` clears it before an episode.
    """

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Start a new episode.

        ``torque_history`` holds the commands issued before t = 0 and still in flight,
        oldest first, (M, 3) or (B, M, 3) in N m (the paper's ``U(theta)``,
        ``theta in [-D, 0)``); ``None`` means zeros. Controllers without memory ignore it.
        """
        ...

    def __call__(self, R: NDArray[np.float64], omega_body: NDArray[np.float64]) -> NDArray[np.float64]:
        """Body torque command (B, 3) in N m for attitudes R (B, 3, 3) and rates (B, 3) in rad/s."""
        ...


#: A factory builds a controller from keyword options (and ``delay`` / ``control_dt`` when
#: its spec says it wants them).
ControllerFactory = Callable[..., Controller]

_REQUIRED = object()
_TYPES = {"float": float, "int": int, "bool": bool, "str": str, "moments": tuple}


@dataclass(frozen=True)
class Option:
    """One option of a controller, as the CLI, the sweep and the tuner see it.

    Parameters
    ----------
    name
        Keyword of the factory.
    type
        ``"float"``, ``"int"``, ``"bool"``, ``"str"`` or ``"moments"`` (three principal
        moments of inertia in kg m^2, written ``a/b/c`` on the command line).
    default
        The value used when the option is not set; ``None`` means "the factory decides"
        (documented in ``doc``).
    low, high
        Valid range of a number (inclusive unless ``low_open``/``high_open``); ``None`` is
        unbounded.
    tunable
        Whether a tuner searches it; then ``search`` is its search range.
    search
        ``(low, high)`` the tuner searches, inside the valid range.
    log
        Search on a log scale.
    per_vehicle
        The harness may pass one value per vehicle of a batch (an array), e.g. D_hat.
    doc
        One line, with the unit.
    """

    name: str
    type: str = "float"
    default: Any = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    tunable: bool = False
    search: tuple[float, float] | None = None
    log: bool = False
    per_vehicle: bool = False
    choices: tuple[Any, ...] | None = None
    doc: str = ""

    def __post_init__(self) -> None:
        if self.type not in _TYPES:
            raise ValueError(f"option {self.name!r}: type must be one of {', '.join(_TYPES)}, got {self.type!r}")
        if self.tunable and (self.search is None or not all(math.isfinite(x) for x in self.search) or self.search[0] >= self.search[1]):
            raise ValueError(f"option {self.name!r} is tunable and needs a finite search range (low, high), low < high")

    @property
    def required(self) -> bool:
        return self.default is _REQUIRED

    def describe(self) -> str:
        """``name: type = default in [low, high]`` for messages and ``--help``."""
        text = f"{self.name} ({self.type}"
        if self.low is not None or self.high is not None:
            lo = "-inf" if self.low is None else f"{self.low:g}"
            hi = "inf" if self.high is None else f"{self.high:g}"
            text += f" in {'(' if self.low_open or self.low is None else '['}{lo}, {hi}{')' if self.high_open or self.high is None else ']'}"
        if self.choices is not None:
            text += f", one of {', '.join(map(str, self.choices))}"
        if not self.required:
            text += f", default {self.default!r}"
        return text + ")"

    def parse(self, value: Any, controller: str) -> Any:
        """Check (and, from a string, convert) ``value``; ``ValueError`` naming controller and option."""
        where = f"{controller}.{self.name}"
        if value is None and self.default is None:
            return None
        try:
            if self.per_vehicle and isinstance(value, np.ndarray) and value.ndim == 1:
                return np.array([self._scalar(v, where) for v in value])
            return self._scalar(value, where)
        except ValueError as exc:
            raise ValueError(f"{exc}; valid: {self.describe()}") from None

    def _scalar(self, value: Any, where: str) -> Any:
        if self.type == "moments":
            if isinstance(value, str):
                parts = value.replace(",", "/").split("/")
                try:
                    value = [float(p) for p in parts]
                except ValueError:
                    raise ValueError(f"{where} = {value!r} is not three numbers a/b/c") from None
            return tuple(float(x) for x in _validate.inertia(value, where))
        if self.type == "bool":
            if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
                return value.lower() in ("true", "1", "yes")
            return _validate.flag(value, where)
        if self.type == "str":
            if not isinstance(value, str):
                raise ValueError(f"{where} must be a string, got {value!r}")
            v: Any = value
        else:
            if isinstance(value, str):
                try:
                    value = int(value) if self.type == "int" else float(value)
                except ValueError:
                    raise ValueError(f"{where} = {value!r} is not {'an integer' if self.type == 'int' else 'a number'}") from None
            if self.type == "int":
                v = _validate.integer(value, where)
                lo = None if self.low is None else math.ceil(self.low)
                hi = None if self.high is None else math.floor(self.high)
                _validate.integer(v, where, low=lo, high=hi)
            else:
                v = _validate.number(value, where, low=self.low, high=self.high, low_open=self.low_open, high_open=self.high_open)
        if self.choices is not None and v not in self.choices:
            raise ValueError(f"{where} = {v!r} is not one of {', '.join(map(str, self.choices))}")
        return v


@dataclass(frozen=True)
class ControllerSpec:
    """A registered controller: its factory, declared options and capabilities.

    ``compensates_delay``: the controller takes a model delay D_hat (option
    ``delay_model``), which the sweep varies with ``--delay-mismatch`` and sets per
    episode. ``wants_delay`` / ``wants_control_dt``: the factory receives the true delay
    ``delay`` (s) and the control period ``control_dt`` (s) as keywords.
    ``accepts_any``: the factory takes ``**options`` beyond the declared ones.
    ``wants_limits``: the factory receives ``actuator_limits``, the world's declared torque
    limits (:class:`~quadattitude.plant.ActuatorLimits`; unlimited where the world
    has none), as a real controller knows its motors' range.
    """

    name: str
    factory: ControllerFactory = field(compare=False)
    options: tuple[Option, ...] = ()
    compensates_delay: bool = False
    wants_delay: bool = False
    wants_control_dt: bool = False
    accepts_any: bool = False
    wants_limits: bool = False
    summary: str = ""
    #: registered over a built-in controller of the same name (``register(..., shadow_builtin=True)``)
    shadows_builtin: bool = False

    def option(self, name: str) -> Option:
        for o in self.options:
            if o.name == name:
                return o
        raise ValueError(self._unknown(name))

    def has_option(self, name: str) -> bool:
        return any(o.name == name for o in self.options)

    def tunable(self) -> tuple[Option, ...]:
        return tuple(o for o in self.options if o.tunable)

    def _unknown(self, name: str) -> str:
        valid = ", ".join(o.describe() for o in self.options) or "none"
        return f"controller {self.name!r} has no option {name!r}; its options: {valid}"

    def resolve(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """Check ``options`` against the declaration; return them parsed (unset ones omitted)."""
        out: dict[str, Any] = {}
        for key, value in options.items():
            if not self.has_option(key):
                if self.accepts_any:
                    out[key] = value
                    continue
                raise ValueError(self._unknown(key))
            out[key] = self.option(key).parse(value, self.name)
        missing = [o.name for o in self.options if o.required and o.name not in out]
        if missing:
            raise ValueError(f"controller {self.name!r} needs option(s) {', '.join(missing)}")
        return out

    def defaults(self) -> dict[str, Any]:
        """Every declared option with its default (required ones omitted)."""
        return {o.name: o.default for o in self.options if not o.required}

    def build(self, *, delay: Any = None, control_dt: float | None = None, actuator_limits: Any = None, **options: Any) -> Controller:
        """Validate ``options`` and call the factory (with delay / control_dt / actuator_limits
        if it wants them; ``actuator_limits`` None: unlimited)."""
        kwargs = self.resolve(options)
        if self.wants_limits:
            from ..plant.limits import UNLIMITED

            kwargs["actuator_limits"] = UNLIMITED if actuator_limits is None else actuator_limits
        if self.wants_delay:
            if delay is None:
                raise ValueError(f"controller {self.name!r} needs the true delay: pass delay=... (s)")
            kwargs["delay"] = delay
        if self.wants_control_dt:
            from ..model import CONTROL_DT

            kwargs["control_dt"] = CONTROL_DT if control_dt is None else control_dt
        try:
            controller = self.factory(**kwargs)
        except TypeError as exc:
            raise ValueError(f"controller {self.name!r} rejected its options {sorted(kwargs)}: {exc}") from None
        except ValueError:
            raise  # the factory's own refusal of a value, already a message for the user
        except Exception as exc:  # a plugin's bug in its constructor: one line naming it, not a traceback
            raise ValueError(f"controller {self.name!r} could not be built: its factory raised {type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:200]}") from None
        if not isinstance(controller, Controller):
            raise ValueError(f"factory for {self.name!r} returned {type(controller).__name__}, which lacks reset() or __call__()")
        return controller


_REGISTRY: dict[str, ControllerSpec] = {}
_ENTRY_POINTS_LOADED = False


def _infer(name: str, factory: ControllerFactory) -> ControllerSpec:
    """A spec from the factory's signature (and its ``OPTIONS`` / ``COMPENSATES_DELAY`` attributes)."""
    declared = getattr(factory, "OPTIONS", None)
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):
        params = {}
    wants_delay = "delay" in params
    wants_dt = "control_dt" in params
    wants_limits = "actuator_limits" in params
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    if declared is not None:
        options = tuple(declared)
    else:
        opts = []
        for p in params.values():
            if p.name in ("delay", "control_dt", "actuator_limits", "self") or p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL):
                continue
            default = _REQUIRED if p.default is inspect.Parameter.empty else p.default
            kind = "float"
            if isinstance(default, bool):
                kind = "bool"
            elif isinstance(default, int):
                kind = "int"
            elif isinstance(default, str):
                kind = "str"
            opts.append(Option(p.name, kind, default))
        options = tuple(opts)
    names = {o.name for o in options}
    return ControllerSpec(
        name=name,
        factory=factory,
        options=options,
        compensates_delay=bool(getattr(factory, "COMPENSATES_DELAY", "delay_model" in names)),
        wants_delay=wants_delay,
        wants_control_dt=wants_dt,
        wants_limits=wants_limits,
        accepts_any=accepts_any,
        summary=(inspect.getdoc(factory) or "").split("\n")[0],
    )


def register(
    name: str,
    factory: ControllerFactory | None = None,
    *,
    options: Sequence[Option] | None = None,
    compensates_delay: bool | None = None,
    summary: str | None = None,
    overwrite: bool = False,
    shadow_builtin: bool = False,
) -> Any:
    """Register a controller factory under ``name``; usable as a decorator.

    ``options`` declares the factory's keyword options (then the only ones it is given, even
    if it takes ``**options``); without it they are read from its
    signature. The factory receives ``delay`` (true delay, s) and ``control_dt`` (s) only
    if its signature names them. ``compensates_delay`` marks controllers with a model
    delay ``delay_model`` (default: whether such an option exists). ``overwrite`` replaces a
    registered controller; a built-in one (``lee``, ``predictor``, ...) only with
    ``shadow_builtin=True`` as well, and the spec then says so (``shadows_builtin``, recorded
    in every sweep's ``config.json``).

    Examples
    --------
    >>> @register("zero", options=[])
    ... class Zero:
    ...     def reset(self, torque_history=None): pass
    ...     def __call__(self, R, omega_body): return np.zeros((len(R), 3))
    """
    if not isinstance(name, str) or not name or any(c in name for c in ",=. \t\n"):
        raise ValueError(f"controller name must be a non-empty string without ',', '=', '.' or spaces, got {name!r}")

    def _add(f: ControllerFactory) -> ControllerFactory:
        if not callable(f):
            raise ValueError(f"controller factory for {name!r} must be callable, got {f!r}")
        if name in _REGISTRY and not overwrite:
            raise ValueError(f"a controller named {name!r} is already registered; pass overwrite=True to replace it")
        if name in _BUILTINS and not shadow_builtin:
            raise ValueError(f"{name!r} is a built-in controller; replacing it takes register(..., overwrite=True, shadow_builtin=True)")
        spec = _infer(name, f)
        changes: dict[str, Any] = {"shadows_builtin": name in _BUILTINS}
        if options is not None:  # the declaration is the contract: a factory's **options take no undeclared ones
            changes["options"] = tuple(options)
            changes["accepts_any"] = False
            if compensates_delay is None:
                changes["compensates_delay"] = any(o.name == "delay_model" for o in options)
        if compensates_delay is not None:
            changes["compensates_delay"] = bool(compensates_delay)
        if summary is not None:
            changes["summary"] = summary
        _REGISTRY[name] = ControllerSpec(**{**spec.__dict__, **changes})
        return f

    return _add if factory is None else _add(factory)


_BUILTINS: frozenset[str] = frozenset()


def _freeze_builtins() -> None:
    """Mark every controller registered so far as built-in (the package's own modules)."""
    global _BUILTINS
    _BUILTINS = frozenset(_REGISTRY)


def register_spec(spec: ControllerSpec) -> None:
    """Register a complete spec (the harness sends specs to worker processes this way)."""
    _REGISTRY[spec.name] = spec


def ensure_registered(spec: ControllerSpec) -> None:
    """Register ``spec`` unless its name already has it (the same factory): what a worker
    does with the specs its parent sends, so that run-time registrations reach it."""
    known = _REGISTRY.get(spec.name)
    if known is None or known.factory is not spec.factory:
        register_spec(spec)


_ENTRY_POINT_ERRORS: dict[str, str] = {}


def _load_entry_points() -> None:
    """Register every installed entry point once; a broken one is remembered, not fatal."""
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _REGISTRY:
            continue
        try:
            factory = ep.load()
            if isinstance(factory, ControllerSpec):
                register_spec(factory)
            elif ep.name not in _REGISTRY:  # the module may have registered itself on import
                register(ep.name, factory)
        except Exception as exc:  # a broken plugin must not hide the others or the built-ins
            _ENTRY_POINT_ERRORS[ep.name] = (
                f"controller plugin {ep.name!r} ({ep.value}, entry point group {ENTRY_POINT_GROUP}) failed to load: "
                f"{type(exc).__name__}: {exc}"
            )


def load_plugin(module: str) -> None:
    """Import ``module`` (``--plugin``), which registers controllers with :func:`register`."""
    if not isinstance(module, str) or not module:
        raise ValueError(f"--plugin takes a module name, got {module!r}")
    try:
        importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(f"--plugin {module}: cannot import it ({exc}); is it on PYTHONPATH or installed?") from None
    except (Exception, SystemExit, KeyboardInterrupt) as exc:  # a plugin that exits must not end the command as a success
        raise ValueError(f"--plugin {module}: importing it raised {type(exc).__name__}: {' '.join(str(exc).split())}") from None


def available_controllers() -> list[str]:
    """Names of the registered controllers (built-in, registered, entry points), sorted."""
    _load_entry_points()
    return sorted(_REGISTRY)


#: Resolvers of controller names by prefix (``sb3:DIR``): a name not registered that starts
#: with a prefix is registered as its resolver's spec on first look-up.
_PREFIXES: dict[str, Callable[[str], ControllerSpec]] = {}


def register_prefix(prefix: str, resolver: Callable[[str], ControllerSpec]) -> None:
    """Resolve controller names that start with ``prefix`` with ``resolver(name)`` (a
    :class:`ControllerSpec`): how ``sb3:DIR`` loads the policy in DIR, and how a plugin can
    add a family of names without registering each."""
    if not isinstance(prefix, str) or not prefix:
        raise ValueError(f"register_prefix: a prefix is a non-empty string, got {prefix!r}")
    _PREFIXES[prefix] = resolver


def controller_spec(name: str) -> ControllerSpec:
    """The spec of the registered controller ``name``; ``ValueError`` naming the known ones."""
    if name not in _REGISTRY and isinstance(name, str):
        for prefix, resolver in _PREFIXES.items():
            if name.startswith(prefix):
                register_spec(resolver(name))
                break
    if name not in _REGISTRY:
        _load_entry_points()
    if name not in _REGISTRY:
        if name in _ENTRY_POINT_ERRORS:
            raise ValueError(_ENTRY_POINT_ERRORS[name])
        raise ValueError(f"unknown controller {name!r}; registered: {', '.join(available_controllers())}")
    return _REGISTRY[name]


def make_controller(name: str, *, delay: Any = None, control_dt: float | None = None, actuator_limits: Any = None, **options: Any) -> Controller:
    """Build the registered controller ``name`` with keyword ``options`` (checked against its spec).

    ``delay`` (the true delay, s), ``control_dt`` (s) and ``actuator_limits`` (the world's
    :class:`~quadattitude.plant.ActuatorLimits`, None: unlimited) reach the factory
    when its spec wants them and are ignored otherwise.
    """
    return controller_spec(name).build(delay=delay, control_dt=control_dt, actuator_limits=actuator_limits, **options)


def as_batch(R: ArrayLike, omega_body: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate and return (R (B,3,3), omega (B,3)) as contiguous float arrays.

    A single state (R (3,3), omega (3,)) becomes a batch of one.
    """
    R = np.ascontiguousarray(R, dtype=float)
    w = np.ascontiguousarray(omega_body, dtype=float)
    if R.shape == (3, 3):
        R = R[None]
    if w.shape == (3,):
        w = w[None]
    if R.ndim != 3 or R.shape[1:] != (3, 3) or w.ndim != 2 or w.shape[1] != 3 or len(R) != len(w):
        raise ValueError(f"expected R (B, 3, 3) and omega_body (B, 3), got {R.shape} and {w.shape}")
    return R, w


# Options shared by the built-in controllers (Lee's law kappa and the predictors).
K_R_OPTION = Option(
    "k_R", "float", DEFAULT_K_R, low=0.0, low_open=True, high=1e6, tunable=True, search=(0.05, 50.0), log=True,
    doc="attitude gain k_R, N m per unit of e_R (eq. 2)",
)
K_OMEGA_OPTION = Option(
    "k_Omega", "float", DEFAULT_K_OMEGA, low=0.0, low_open=True, high=1e6, tunable=True, search=(0.05, 20.0), log=True,
    doc="rate gain k_Omega, N m s/rad",
)
INERTIA_MODEL_OPTION = Option(
    "inertia_model", "moments", None,
    doc="the controller's model inertia I_hat, principal moments in kg m^2 (None: the paper's, section 5)",
)

"""The controller interface, its declared options and capabilities (the registry by name is
:mod:`quadattitude.controllers.registry`).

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

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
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
    ``wants_limits``: the factory receives ``actuator_limits``, the scenario's declared torque
    limits (:class:`~quadattitude.plant.ActuatorLimits`; unlimited where the scenario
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

"""The registry of controllers by name: :func:`register`, look-up (:func:`controller_spec`,
:func:`make_controller`), entry points, ``--plugin`` modules and name prefixes (``sb3:DIR``).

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
from collections.abc import Callable, Sequence
from importlib.metadata import entry_points
from typing import Any

from .base import _REQUIRED, ENTRY_POINT_GROUP, Controller, ControllerFactory, ControllerSpec, Option

__all__ = ["register", "register_spec", "ensure_registered", "register_prefix", "make_controller", "controller_spec",
           "available_controllers", "load_plugin"]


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

    ``delay`` (the true delay, s), ``control_dt`` (s) and ``actuator_limits`` (the scenario's
    :class:`~quadattitude.plant.ActuatorLimits`, None: unlimited) reach the factory
    when its spec wants them and are ignored otherwise.
    """
    return controller_spec(name).build(delay=delay, control_dt=control_dt, actuator_limits=actuator_limits, **options)

"""The controller interface and the registry of controllers by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Controller",
    "ControllerFactory",
    "register",
    "make_controller",
    "available_controllers",
    "as_batch",
    "uses_delay_model",
    "DEFAULT_K_R",
    "DEFAULT_K_OMEGA",
]

#: Default attitude gain k_R (N m per unit of e_R). With k_Omega below, Lee's linearised
#: delay margin is 0.0817 s about x (quadattitude.margins): below the paper's D = 0.1 s.
DEFAULT_K_R: float = 2.0
#: Default rate gain k_Omega (N m s / rad).
DEFAULT_K_OMEGA: float = 1.5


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


#: A factory builds a controller from keyword options. The harness always passes
#: ``delay`` (the true input delay in s) and ``control_dt`` (s); a factory may ignore them.
ControllerFactory = Callable[..., Controller]

_REGISTRY: dict[str, ControllerFactory] = {}


def register(name: str, factory: ControllerFactory | None = None, *, overwrite: bool = False) -> Any:
    """Register a controller factory under ``name``; usable as a decorator.

    The factory is called as ``factory(delay=..., control_dt=..., **options)`` and must
    return an object following :class:`Controller`.

    Examples
    --------
    >>> @register("zero")
    ... class Zero:
    ...     def __init__(self, **options): pass
    ...     def reset(self, torque_history=None): pass
    ...     def __call__(self, R, omega_body): return np.zeros((len(R), 3))
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"controller name must be a non-empty string, got {name!r}")

    def _add(f: ControllerFactory) -> ControllerFactory:
        if not callable(f):
            raise ValueError(f"controller factory for {name!r} must be callable, got {f!r}")
        if name in _REGISTRY and not overwrite:
            raise ValueError(f"a controller named {name!r} is already registered; pass overwrite=True to replace it")
        _REGISTRY[name] = f
        return f

    return _add if factory is None else _add(factory)


def available_controllers() -> list[str]:
    """Names of the registered controllers, sorted."""
    return sorted(_REGISTRY)


def make_controller(name: str, **options: Any) -> Controller:
    """Build the registered controller ``name`` with keyword ``options``."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown controller {name!r}; registered: {', '.join(available_controllers())}")
    try:
        controller = _REGISTRY[name](**options)
    except TypeError as exc:
        raise ValueError(f"controller {name!r} rejected its options {sorted(options)}: {exc}") from None
    if not isinstance(controller, Controller):
        raise ValueError(f"factory for {name!r} returned {type(controller).__name__}, which lacks reset() or __call__()")
    return controller


def uses_delay_model(name: str, control_dt: float = 0.001) -> bool:
    """Whether registered controller ``name`` compensates a model delay D_hat.

    Such controllers have a ``delay_model`` attribute; the sweep harness then builds them
    with one D_hat per episode (an array) and varies it with ``--delay-mismatch``.
    """
    return hasattr(make_controller(name, delay=0.0, control_dt=control_dt), "delay_model")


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

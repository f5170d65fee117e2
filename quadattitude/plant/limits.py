"""What a controller is told of its vehicle's actuators: the declared torque limits.

A real attitude controller knows its motors' range (PX4's control allocator is configured
with the rotors' geometry and thrust), not the disturbances or the noise of the day. A
scenario's :class:`ActuatorLimits` is that knowledge: the rule by which a commanded body torque
becomes the torque the actuators produce, before any motor lag.

* ``none`` (the paper's scenario, ``motor-lag``, the sensor and disturbance scenarios): every
  command is produced;
* ``box`` (``saturated``): each axis clamped to ``[-torque_limit_Nm, torque_limit_Nm]``,
  MuJoCo's ``ctrlrange`` rule;
* ``rotors`` (``rotors``, ``realistic``): the X airframe's allocation of
  :mod:`quadattitude.plant.rotors` (collective free, yaw given up first, roll-pitch direction
  kept), computed by the plant's own compiled kernel.

The motor lag is not part of it: a controller that models one says so in its own options
(``predictor-lag``'s ``tau_model_s``). A controller asks for the limits by naming a factory
parameter ``actuator_limits`` (:class:`~quadattitude.controllers.ControllerSpec`'s
``wants_limits``); the harness, the simulator and the env pass the scenario's.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import PlantParams

__all__ = ["ActuatorLimits", "UNLIMITED"]


@dataclass(frozen=True, eq=False)
class ActuatorLimits:
    """The torque a commanded body torque becomes: ``kind`` ``"none"``, ``"box"`` or ``"rotors"``.

    ``torque_limit_Nm``: the box's per-axis limit (N m). ``allocator``: the rotors' ``(M, n,
    s_hover, T_max)`` (``quadattitude.plant.rotors.allocator``).
    """

    kind: str = "none"
    torque_limit_Nm: float | None = None
    allocator: tuple[NDArray[np.float64], NDArray[np.float64], float, float] | None = None

    @classmethod
    def of(cls, params: PlantParams) -> ActuatorLimits:
        """The declared limits of a plant (one per actuation, limit: cached)."""
        return _limits(params.actuation, params.torque_limit_Nm)

    @property
    def limited(self) -> bool:
        return self.kind != "none"

    def applied(self, torque_cmd: ArrayLike) -> NDArray[np.float64]:
        """The body torque (B, 3), N m, the actuators produce for ``torque_cmd`` (B, 3) (before a lag)."""
        u = np.ascontiguousarray(np.atleast_2d(np.asarray(torque_cmd, dtype=float)))
        if self.kind == "none":
            return u.copy()
        if self.kind == "box":
            lim = float(self.torque_limit_Nm)  # type: ignore[arg-type]
            return np.clip(u, -lim, lim)
        from . import _kernels

        M, n, s_hover, t_max = self.allocator  # type: ignore[misc]
        thrust = np.empty((len(u), 4))
        _kernels.allocate(u, M, n, s_hover, t_max, thrust, np.ones(len(u), dtype=np.bool_), np.zeros(len(u), dtype=np.int64))
        return thrust @ _torque_rows(M, n)

    def saturated(self, torque_cmd: ArrayLike) -> NDArray[np.bool_]:
        """(B,) whether the actuators reduce ``torque_cmd`` (B, 3) (by more than 1e-9 N m on an axis)."""
        u = np.atleast_2d(np.asarray(torque_cmd, dtype=float))
        if self.kind == "none":
            return np.zeros(len(u), dtype=bool)
        return np.any(np.abs(self.applied(u) - u) > 1e-9, axis=1)

    @functools.cached_property
    def authority_Nm(self) -> tuple[float, float, float]:
        """The largest torque about each body axis alone, N m (inf: unlimited); rotors: the
        collective moved as far as the allocation allows (x500: 2.99, 2.99, 0.27 N m)."""
        if self.kind == "none":
            return (math.inf, math.inf, math.inf)
        big = 1e6 * np.eye(3)
        return tuple(float(abs(self.applied(big)[i, i])) for i in range(3))  # type: ignore[return-value]

    @functools.cached_property
    def max_torque_norm_Nm(self) -> float:
        """The largest ``|tau|`` the actuators produce in any direction, N m (inf: unlimited):
        over the body axes and 2,000 directions of a Fibonacci sphere (to 0.5 %)."""
        if self.kind == "none":
            return math.inf
        n = 2000
        i = np.arange(n) + 0.5
        z = 1.0 - 2.0 * i / n
        r = np.sqrt(1.0 - z * z)
        phi = math.pi * (1.0 + math.sqrt(5.0)) * i
        dirs = np.vstack([np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1), np.eye(3), -np.eye(3)])
        return float(np.max(np.linalg.norm(self.applied(1e6 * dirs), axis=1)))

    def describe(self) -> str:
        """One line for messages and cards."""
        if self.kind == "none":
            return "unlimited"
        a = self.authority_Nm
        what = "per-axis box" if self.kind == "box" else "rotor allocation"
        return f"{what}: {a[0]:.3g} / {a[1]:.3g} / {a[2]:.3g} N m about x / y / z, |tau| <= {self.max_torque_norm_Nm:.3g} N m"


def _torque_rows(M: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.float64]:
    # A^-1 = [n, M], so A[1:] is the torque rows of its inverse, (4, 3) after transposing
    return np.ascontiguousarray(np.linalg.inv(np.column_stack([n, M]))[1:].T)


@functools.lru_cache(maxsize=8)
def _limits(actuation: str, torque_limit_Nm: float | None) -> ActuatorLimits:
    if actuation == "rotors":
        from .models import actuator_model
        from .rotors import allocator

        return ActuatorLimits("rotors", None, allocator(actuator_model("rotors", None, 0.0)))
    if torque_limit_Nm is not None:
        return ActuatorLimits("box", float(torque_limit_Nm))
    return UNLIMITED


#: The paper's scenario: every command is produced.
UNLIMITED = ActuatorLimits()

"""Rotor-level actuation: the X airframe's allocation matrix and the hover mix.

``models/quadrotor_rotors.xml`` has four thrust motors on sites at the rotor positions
p_i = (x_i, y_i, 0) with gear (0 0 1 0 0 s_i c). A thrust vector T (N) gives the body

    [F, tau_x, tau_y, tau_z]^T = A T,   A = [[1, 1, 1, 1], [y_i], [-x_i], [s_i c]],

(F along body z; tau = p_i x (0, 0, T_i) + (0, 0, s_i c T_i)), read from the compiled model,
so the MJCF is the one source of the numbers.

**Allocation** (:func:`allocator`, applied by :func:`quadattitude.plant._kernels.allocate`):
the thrusts are ``T = M u' + s n``, ``M`` the torque columns of ``A^-1`` (zero collective)
and ``n = A^-1 e_F`` the direction that adds collective and no torque (all rotors alike on
this airframe). A torque u is achievable iff some shift s puts every thrust in [0, T_max],
i.e. ``max_i (M u)_i - min_i (M u)_i <= T_max`` here. The rule, each step exact:

1. the collective is free (the ball joint holds the airframe; PX4's ``MC_AIRMODE`` = 2,
   roll/pitch/yaw air-mode, also trades it first): s stays at hover, ``m g``, when it can
   and moves as little as it must otherwise;
2. yaw is given up first: u' = (u_x, u_y, beta u_z) with the largest beta in [0, 1] that is
   achievable (PX4's ``ControlAllocationSequentialDesaturation`` also desaturates yaw
   before roll and pitch);
3. if roll and pitch alone are not achievable they are scaled together, u' = alpha (u_x,
   u_y, 0) with the largest such alpha, then the largest yaw fraction that still fits: the
   direction of the roll-pitch command is kept, so no uncommanded roll or pitch appears.

Authority (x500 numbers: m = 2 kg, 0.175 m, T_max = 8.55 N, c = 0.016 m): roll or pitch
alone reach 2 x 0.175 x T_max = 2.99 N m (two rotors at T_max, two off; 2.55 N m while the
collective stays at hover, each rotor having T_max - m g / 4 = 3.64 N of headroom), yaw
alone 2 c T_max = 0.27 N m, ten times less. ``tests/test_scenarios.py`` checks the rule
against a linear program over the achievable set on a grid of commands.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = ["allocation_matrix", "hover_thrust", "mix", "allocator", "allocate", "rotor_buffers", "GRAVITY"]

#: Standard gravity, m/s^2 (the hover thrust; the model itself has gravity 0).
GRAVITY: float = 9.80665


def allocation_matrix(model: mujoco.MjModel) -> NDArray[np.float64]:
    """A (4, nu): rows (F, tau_x, tau_y, tau_z) in the body frame per newton of each motor."""
    A = np.zeros((4, model.nu))
    for i in range(model.nu):
        site = model.actuator_trnid[i, 0]
        p = model.site_pos[site]
        g = model.actuator_gear[i]
        force = np.array([0.0, 0.0, g[2]])
        torque = np.cross(p, force) + np.array([0.0, 0.0, g[5]])
        A[0, i] = g[2]
        A[1:, i] = torque
    return A


def hover_thrust(model: mujoco.MjModel) -> float:
    """Total thrust m g (N) that holds the airframe at hover: the collective the plant keeps."""
    return float(model.body_mass[model.body("quadrotor").id]) * GRAVITY


def mix(model: mujoco.MjModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(T_hover (4,), M (4, 3))``: thrusts ``T = T_hover + M u`` for a body torque u (N m).

    ``T_hover = A^-1 [m g, 0, 0, 0]`` and ``M`` the last three columns of ``A^-1``.
    """
    A = allocation_matrix(model)
    inv = np.linalg.inv(A)
    return inv[:, 0] * hover_thrust(model), inv[:, 1:]


def allocator(model: mujoco.MjModel) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """``(M (4, 3), n (4,), s_hover, T_max)`` of the allocation rule above.

    ``M`` and ``n`` are the torque and collective columns of ``A^-1``; ``s_hover = m g`` (the
    collective, N, at which ``s n`` is hover); ``T_max`` the common upper end of the motors'
    ``ctrlrange`` (their lower end must be 0). Refused (ValueError) for a model whose motors
    differ or whose collective direction is not positive on every rotor.
    """
    A = allocation_matrix(model)
    inv = np.linalg.inv(A)
    n = np.ascontiguousarray(inv[:, 0])
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    if not (np.all(model.actuator_ctrllimited) and np.all(lo == 0.0) and np.all(hi == hi[0])):
        raise ValueError("the rotor allocator needs motors with ctrlrange [0, T_max], the same T_max for all")
    if not np.all(n > 0):
        raise ValueError(f"the rotor allocator needs a collective direction positive on every rotor, got {n}")
    return np.ascontiguousarray(inv[:, 1:]), n, hover_thrust(model), float(hi[0])


def allocate(model: mujoco.MjModel, torque_cmd: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The thrusts (B, 4) the rule gives for body torques ``torque_cmd`` (B, 3) and the body
    torques (B, 3) they produce (``A[1:] T``); the plant runs the same compiled kernel."""
    from . import _kernels

    u = np.ascontiguousarray(np.atleast_2d(np.asarray(torque_cmd, dtype=float)))
    M, n, s_hover, t_max = allocator(model)
    thrust = np.empty((len(u), 4))
    _kernels.allocate(u, M, n, s_hover, t_max, thrust, np.ones(len(u), dtype=np.bool_), np.zeros(len(u), dtype=np.int64))
    return thrust, thrust @ allocation_matrix(model)[1:].T


def rotor_buffers(model: mujoco.MjModel, batch_size: int) -> tuple[Any, ...]:
    """What :class:`~quadattitude.plant.BatchPlant` keeps to allocate the torque of
    ``batch_size`` vehicles: the hover thrust per rotor, :func:`allocator`'s (M, n, s_hover,
    T_max), a saturation counter per row, the allocation's torque rows transposed (for T (B, 4)
    @ (4, 3)), and the thrust command and thrust buffers (B, rotors)."""
    hover, _ = mix(model)
    return (hover, allocator(model), np.zeros(batch_size, dtype=np.int64), np.ascontiguousarray(allocation_matrix(model)[1:].T),
            np.empty((batch_size, model.nu)), np.empty((batch_size, model.nu)))

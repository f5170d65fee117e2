"""Rotor-level actuation: the X airframe's allocation matrix and the hover mix.

``models/quadrotor_rotors.xml`` has four thrust motors on sites at the rotor positions
p_i = (x_i, y_i, 0) with gear (0 0 1 0 0 s_i c). A thrust vector T (N) gives the body

    [F, tau_x, tau_y, tau_z]^T = A T,   A = [[1, 1, 1, 1], [y_i], [-x_i], [s_i c]],

(F along body z; tau = p_i x (0, 0, T_i) + (0, 0, s_i c T_i)), read from the compiled model,
so the MJCF is the one source of the numbers. The plant holds the collective thrust at hover,
F = m g, and mixes a commanded body torque u to ``T = A^-1 [m g, u]``; MuJoCo clips each
thrust to its ``ctrlrange`` [0, T_max], and the torque the body gets is ``A[1:] T_clipped``.

Authority around hover (x500 numbers: m = 2 kg, 0.175 m, T_max = 8.55 N, c = 0.016 m): each
rotor has T_max - m g / 4 = 3.64 N of headroom, so roll and pitch reach
4 x 0.175 x 3.64 = 2.55 N m alone, yaw only 4 x 0.016 x 3.64 = 0.23 N m, ten times less
(2 c T_max = 0.27 N m at most, with two rotors at T_max and two off, when the clip gives up
the collective).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = ["allocation_matrix", "hover_thrust", "mix", "GRAVITY"]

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

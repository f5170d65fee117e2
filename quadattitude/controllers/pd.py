"""Linear PD on the attitude error: the everyday baseline, without Lee's gyroscopic term."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..so3 import attitude_error_vector
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, K_OMEGA_OPTION, K_R_OPTION, as_batch, register

__all__ = ["PD"]


class PD:
    """U = -k_R e_R - k_Omega Omega, with e_R = vee(R - R^T) / 2 (eq. 2).

    Lee's law (Proposition 1) without the term Omega x I_hat Omega that cancels the
    gyroscopic torque, so it needs no model inertia; near hover, where Omega is small, the
    two agree to second order in |Omega|. It ignores any input delay.

    Parameters
    ----------
    k_R, k_Omega
        Positive attitude and rate gains (N m, N m s/rad).
    """

    def __init__(self, k_R: float = DEFAULT_K_R, k_Omega: float = DEFAULT_K_OMEGA) -> None:
        self.k_R = _validate.gain(k_R, "k_R")
        self.k_Omega = _validate.gain(k_Omega, "k_Omega")

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """PD has no memory: nothing to reset."""

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        return -self.k_R * attitude_error_vector(R) - self.k_Omega * w

    def __repr__(self) -> str:
        return f"PD(k_R={self.k_R:g}, k_Omega={self.k_Omega:g})"


register(
    "pd", PD, options=[K_R_OPTION, K_OMEGA_OPTION], compensates_delay=False,
    summary="linear PD -k_R e_R - k_Omega Omega (Lee without the gyroscopic term); ignores the delay",
)

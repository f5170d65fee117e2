"""Linear PD on the attitude error: the everyday baseline, without Lee's gyroscopic term."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT
from ..so3 import attitude_error_vector
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, K_OMEGA_OPTION, K_R_OPTION, as_batch
from .registry import register
from .integral import DEFAULT_I_LIMIT_NM, DEFAULT_I_ZONE, I_LIMIT_OPTION, I_ZONE_OPTION, I_ZONE_TUNABLE_OPTION, K_I_OPTION, K_I_TUNABLE_OPTION, AttitudeIntegral

__all__ = ["PD"]


class PD:
    """U = -k_R e_R - k_Omega Omega, with e_R = vee(R - R^T) / 2 (eq. 2).

    Lee's law (Proposition 1) without the term Omega x I_hat Omega that cancels the
    gyroscopic torque, so it needs no model inertia; near hover, where Omega is small, the
    two agree to second order in ``|Omega|``. It ignores any input delay.

    Parameters
    ----------
    k_R, k_Omega
        Positive attitude and rate gains (N m, N m s/rad).
    k_I, i_limit_Nm, i_zone, control_dt, actuator_limits
        Integral action, as :class:`~quadattitude.controllers.lee.Lee`'s (off at k_I = 0).
    """

    def __init__(
        self, k_R: float = DEFAULT_K_R, k_Omega: float = DEFAULT_K_OMEGA, k_I: float = 0.0, i_limit_Nm: float = DEFAULT_I_LIMIT_NM,
        control_dt: float = CONTROL_DT, actuator_limits: object = None, i_zone: float = DEFAULT_I_ZONE,
    ) -> None:
        from ..plant.limits import UNLIMITED

        self.k_R = _validate.gain(k_R, "k_R")
        self.k_Omega = _validate.gain(k_Omega, "k_Omega")
        self.integral = AttitudeIntegral(k_I, i_limit_Nm, _validate.control_period(control_dt), actuator_limits or UNLIMITED, i_zone)

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Clear the integral (the PD law itself has no memory)."""
        self.integral.reset()

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        out = -self.k_R * attitude_error_vector(R) - self.k_Omega * w
        return self.integral.torque(R, out) if self.integral.active else out

    def __repr__(self) -> str:
        extra = f", k_I={self.integral.k_I:g}" if self.integral.active else ""
        return f"PD(k_R={self.k_R:g}, k_Omega={self.k_Omega:g}{extra})"


register(
    "pd", PD, options=[K_R_OPTION, K_OMEGA_OPTION, K_I_OPTION, I_LIMIT_OPTION, I_ZONE_OPTION], compensates_delay=False,
    summary="linear PD -k_R e_R - k_Omega Omega (Lee without the gyroscopic term); ignores the delay",
)


def _pd_i_factory(
    k_R: float = DEFAULT_K_R, k_Omega: float = DEFAULT_K_OMEGA, k_I: float = 0.5, i_limit_Nm: float = DEFAULT_I_LIMIT_NM,
    control_dt: float = CONTROL_DT, actuator_limits: object = None, i_zone: float = DEFAULT_I_ZONE,
) -> PD:
    """:class:`PD` with integral action: ``k_I`` defaults to 0.5; it and ``i_zone`` are tuned."""
    return PD(k_R, k_Omega, k_I, i_limit_Nm, control_dt, actuator_limits, i_zone)


register(
    "pd-i", _pd_i_factory, options=[K_R_OPTION, K_OMEGA_OPTION, K_I_TUNABLE_OPTION, I_ZONE_TUNABLE_OPTION, I_LIMIT_OPTION], compensates_delay=False,
    summary="linear PD with integral action -k_I int e_R dt (anti-windup); ignores the delay",
)

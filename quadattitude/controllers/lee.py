"""Lee et al.'s geometric attitude controller (the paper's Proposition 1, with gain k_R)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT, PAPER_INERTIA
from . import _kernels
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, INERTIA_MODEL_OPTION, K_OMEGA_OPTION, K_R_OPTION, as_batch
from .registry import register
from .integral import DEFAULT_I_LIMIT_NM, DEFAULT_I_ZONE, I_LIMIT_OPTION, I_ZONE_OPTION, I_ZONE_TUNABLE_OPTION, K_I_OPTION, K_I_TUNABLE_OPTION, AttitudeIntegral

__all__ = ["Lee"]


class Lee:
    """kappa(R, Omega) = -k_R e_R - k_Omega Omega + Omega x I_hat Omega.

    The paper's Proposition 1 (it writes k_R = 1), with ``e_R = vee(R - R^T) / 2``
    (eq. 2). It stabilises (I, 0) for D = 0 and ignores any input delay.

    Parameters
    ----------
    k_R, k_Omega
        Positive attitude and rate gains (N m, N m s/rad).
    inertia_model
        The controller's model inertia I_hat, principal moments in kg m^2 (default: the
        paper's).
    k_I, i_limit_Nm, i_zone
        Integral action ``-k_I int f e_R dt`` (``quadattitude.controllers.integral``), off
        at ``k_I = 0`` (the default, the law above exactly); its clamp in N m and its zone.
    control_dt, actuator_limits
        The control period (s) the integral sums over, and the vehicle's declared limits its
        anti-windup reads (passed by the harness).
    """

    def __init__(
        self,
        k_R: float = DEFAULT_K_R,
        k_Omega: float = DEFAULT_K_OMEGA,
        inertia_model: ArrayLike | None = None,
        k_I: float = 0.0,
        i_limit_Nm: float = DEFAULT_I_LIMIT_NM,
        control_dt: float = CONTROL_DT,
        actuator_limits: object = None,
        i_zone: float = DEFAULT_I_ZONE,
    ) -> None:
        from ..plant.limits import UNLIMITED

        self.k_R = _validate.gain(k_R, "k_R")
        self.k_Omega = _validate.gain(k_Omega, "k_Omega")
        self.inertia_model = _validate.inertia(PAPER_INERTIA if inertia_model is None else inertia_model, "inertia_model")
        self.integral = AttitudeIntegral(k_I, i_limit_Nm, _validate.control_period(control_dt), actuator_limits or UNLIMITED, i_zone)

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Clear the integral (Lee's law itself has no memory)."""
        self.integral.reset()

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        out = np.empty((len(R), 3))
        _kernels.lee_torque(R, w, self.inertia_model, self.k_R, self.k_Omega, out)
        return self.integral.torque(R, out) if self.integral.active else out

    def __repr__(self) -> str:
        extra = f", k_I={self.integral.k_I:g}" if self.integral.active else ""
        return f"{type(self).__name__}(k_R={self.k_R:g}, k_Omega={self.k_Omega:g}, inertia_model={self.inertia_model.tolist()}{extra})"


register(
    "lee", Lee, options=[K_R_OPTION, K_OMEGA_OPTION, INERTIA_MODEL_OPTION, K_I_OPTION, I_LIMIT_OPTION, I_ZONE_OPTION], compensates_delay=False,
    summary="Lee's geometric controller -k_R e_R - k_Omega Omega + Omega x I_hat Omega (Proposition 1); ignores the delay",
)


def _lee_i_factory(
    k_R: float = DEFAULT_K_R, k_Omega: float = DEFAULT_K_OMEGA, inertia_model: ArrayLike | None = None, k_I: float = 0.5,
    i_limit_Nm: float = DEFAULT_I_LIMIT_NM, control_dt: float = CONTROL_DT, actuator_limits: object = None,
    i_zone: float = DEFAULT_I_ZONE,
) -> Lee:
    """:class:`Lee` with integral action: ``k_I`` defaults to 0.5; it and ``i_zone`` are tuned."""
    return Lee(k_R, k_Omega, inertia_model, k_I, i_limit_Nm, control_dt, actuator_limits, i_zone)


register(
    "lee-i", _lee_i_factory, options=[K_R_OPTION, K_OMEGA_OPTION, K_I_TUNABLE_OPTION, I_ZONE_TUNABLE_OPTION, INERTIA_MODEL_OPTION, I_LIMIT_OPTION],
    compensates_delay=False,
    summary="Lee's controller with integral action -k_I int e_R dt (anti-windup); ignores the delay",
)

"""Lee et al.'s geometric attitude controller (the paper's Proposition 1, with gain k_R)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import PAPER_INERTIA
from . import _kernels
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, INERTIA_MODEL_OPTION, K_OMEGA_OPTION, K_R_OPTION, as_batch, register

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
    """

    def __init__(
        self,
        k_R: float = DEFAULT_K_R,
        k_Omega: float = DEFAULT_K_OMEGA,
        inertia_model: ArrayLike | None = None,
    ) -> None:
        self.k_R = _validate.gain(k_R, "k_R")
        self.k_Omega = _validate.gain(k_Omega, "k_Omega")
        self.inertia_model = _validate.inertia(PAPER_INERTIA if inertia_model is None else inertia_model, "inertia_model")

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Lee has no memory: nothing to reset."""

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        out = np.empty((len(R), 3))
        _kernels.lee_torque(R, w, self.inertia_model, self.k_R, self.k_Omega, out)
        return out

    def __repr__(self) -> str:
        return f"Lee(k_R={self.k_R:g}, k_Omega={self.k_Omega:g}, inertia_model={self.inertia_model.tolist()})"


register(
    "lee", Lee, options=[K_R_OPTION, K_OMEGA_OPTION, INERTIA_MODEL_OPTION], compensates_delay=False,
    summary="Lee's geometric controller -k_R e_R - k_Omega Omega + Omega x I_hat Omega (Proposition 1); ignores the delay",
)

"""Controllers as Gymnasium policies: observations in, actions out."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..controllers import Controller
from .attitude import DEFAULT_TORQUE_SCALE_NM

__all__ = ["ControllerPolicy", "state_from_observation"]


def state_from_observation(observation: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Split observations (..., 12 + 3N) into R (..., 3, 3) and omega_body (..., 3) in rad/s.

    Works for one observation and for a vector env's batch (B, 12 + 3N); any commands in
    flight after entry 12 are ignored.
    """
    obs = np.asarray(observation, dtype=float)
    if obs.ndim < 1 or obs.shape[-1] < 12:
        raise ValueError(f"an attitude observation has at least 12 entries (R row-major, omega_body), got shape {obs.shape}")
    R = np.ascontiguousarray(obs[..., :9].reshape(obs.shape[:-1] + (3, 3)))
    omega_body = np.ascontiguousarray(obs[..., 9:12])
    return R, omega_body




class ControllerPolicy:
    """Drive a quadattitude controller from the attitude env's observations.

    ``policy(obs)`` splits the observation into (R, Omega) (:func:`state_from_observation`),
    asks the controller for its torque U(t) in N m and returns the action
    ``U / torque_scale_Nm``. One observation (12 + 3N,) gives an action (3,); a vector
    env's batch (B, 12 + 3N) gives (B, 3). Call :meth:`reset` at every env reset.

    Parameters
    ----------
    controller
        An object following :class:`~quadattitude.controllers.Controller`: ``Lee(...)``,
        ``Predictor(delay_model=...)``, ...
    torque_scale_Nm
        The env's torque per unit action (``env.unwrapped.torque_scale_Nm``).
    """

    def __init__(self, controller: Controller, torque_scale_Nm: float = DEFAULT_TORQUE_SCALE_NM) -> None:
        if not isinstance(controller, Controller):
            raise ValueError(f"controller must have reset() and __call__(R, omega_body), got {controller!r}")
        self.controller = controller
        self.torque_scale_Nm = _validate.gain(torque_scale_Nm, "torque_scale_Nm")

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Reset the controller (``torque_history`` in N m, as :meth:`Controller.reset`)."""
        self.controller.reset(torque_history)

    def __call__(self, observation: ArrayLike) -> NDArray[np.float64]:
        R, omega_body = state_from_observation(observation)
        single = R.ndim == 2
        torque_Nm = self.controller(R.reshape(-1, 3, 3), omega_body.reshape(-1, 3))
        action = torque_Nm / self.torque_scale_Nm
        return action[0] if single else action

    def __repr__(self) -> str:
        return f"ControllerPolicy({self.controller!r}, torque_scale_Nm={self.torque_scale_Nm:g})"



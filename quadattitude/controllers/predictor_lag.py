"""The predictor whose model also contains a first-order actuator lag (``predictor-lag``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT
from . import _lag_kernels
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, INERTIA_MODEL_OPTION, K_OMEGA_OPTION, K_R_OPTION, Option, as_batch
from .registry import register
from .predictor import DELAY_MODEL_OPTION, Predictor

__all__ = ["PredictorLag"]


class PredictorLag(Predictor):
    """Predictor feedback for a plant whose torque lags the command: eq. (10) plus a' = (u - a) / tau.

    The model state is (R, Omega, a), a the torque the motors produce. The controller keeps
    its estimate of a by running the lag over the commands it knows were applied (its own,
    D_hat old; zero before t = 0, when the motors rest), predicts (R, Omega, a) over the D_hat
    horizon with the commands in flight (``quadattitude.controllers._lag_kernels``, RK4 on
    (Omega, a) with RKMK4 on R, as MuJoCo integrates ``dyntype="filter"`` actuators), and
    applies Lee's law to the predicted (R, Omega). In the loop with the same lag in the
    plant, the closed loop after t = D is the undelayed loop with that lag.

    ``tau_model_s = 0`` is :class:`Predictor` exactly (its own kernel). With
    ``limit_in_model`` (the default) in a scenario with declared actuator limits, the lag acts
    on the torque the limits let through, as the plant's does: the model then runs on the
    kernel of :class:`~quadattitude.controllers.predictor_dob.PredictorDOB` with the observer
    off.

    Parameters
    ----------
    delay_model, k_R, k_Omega, inertia_model, control_dt
        As :class:`Predictor`.
    tau_model_s
        The lag's time constant in the model, s (>= 0).
    limit_in_model, actuator_limits
        Model the scenario's declared actuator limits (default True), and those limits.
    """

    def __init__(
        self,
        delay_model: float | Sequence[float] | NDArray[np.float64],
        k_R: float = DEFAULT_K_R,
        k_Omega: float = DEFAULT_K_OMEGA,
        inertia_model: ArrayLike | None = None,
        control_dt: float = CONTROL_DT,
        tau_model_s: float = 0.05,
        limit_in_model: bool = True,
        actuator_limits: object = None,
    ) -> None:
        super().__init__(delay_model, k_R, k_Omega, inertia_model, control_dt, limit_in_model, actuator_limits)
        self.tau_model_s = _validate.lag_time_constant(tau_model_s, "tau_model_s", self.control_dt)
        self._lag_state: NDArray[np.float64] | None = None
        self._limited_model = None
        if self.limit_in_model and self.limits.limited and self.tau_model_s > 0:  # type: ignore[attr-defined]
            from .predictor_dob import PredictorDOB

            self._limited_model = PredictorDOB(delay_model, k_R, k_Omega, inertia_model, control_dt, 0.0, self.tau_model_s, True, self.limits)

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Forget the episode; the motors start at rest (zero torque)."""
        if torque_history is not None and self.tau_model_s > 0:
            raise ValueError("predictor-lag starts from motors at rest; a torque_history is not supported with tau_model_s > 0")
        super().reset(torque_history)
        self._lag_state = None
        if self._limited_model is not None:
            self._limited_model.reset()

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        if self._limited_model is not None:
            out = self._limited_model(R, omega_body)
            self.R_pred, self.omega_pred = self._limited_model.R_pred, self._limited_model.omega_pred
            return out
        if self.tau_model_s == 0:
            return super().__call__(R, omega_body)
        R, w = as_batch(R, omega_body)
        B = len(R)
        if self._lag_state is None:
            steps = np.full(B, self.horizon_steps, dtype=np.int64) if self._steps is None else self._steps
            if len(steps) != B:
                raise ValueError(f"delay_model has {len(steps)} values, called with a batch of {B}")
            self._lag_steps = np.ascontiguousarray(steps)
            self._lag_hist = np.zeros((B, int(steps.max()) + 1, 3))
            self._lag_state = np.zeros((B, 3))
            self.R_pred = np.empty((B, 3, 3))
            self.omega_pred = np.empty((B, 3))
        elif B != len(self._lag_state):
            raise ValueError(f"batch size changed from {len(self._lag_state)} to {B} without reset()")
        out = np.empty((B, 3))
        _lag_kernels.predictor_lag_step(
            R, w, self._lag_state, self._lag_hist, self._k, self._lag_steps, self.inertia_model, self.control_dt,
            1.0 / self.tau_model_s, self.k_R, self.k_Omega, out, self.R_pred, self.omega_pred,
        )
        self._k += 1
        return out

    def in_flight(self) -> NDArray[np.float64]:
        """The recorded commands still in flight, oldest first, (B, N_hat, 3); one N_hat only."""
        if self._limited_model is not None:
            return self._limited_model.in_flight()
        if self.tau_model_s == 0:
            return super().in_flight()
        if self._lag_state is None:
            raise ValueError("no commands recorded yet: call the controller first")
        if not isinstance(self.horizon_steps, int):
            raise ValueError("in_flight() needs one delay_model for the whole batch")
        N, L = self.horizon_steps, self._lag_hist.shape[1]
        slots = (self._k - N + np.arange(N)) % L
        return self._lag_hist[:, slots].copy()

    @property
    def actuator_estimate(self) -> NDArray[np.float64] | None:
        """The estimated motor torque a (B, 3) at the next control step, N m."""
        if self._limited_model is not None:
            raise ValueError("actuator_estimate: with limit_in_model the lag state is that of the present step, not the next")
        return None if self._lag_state is None else self._lag_state.copy()

    def __repr__(self) -> str:
        return super().__repr__()[:-1] + f", tau_model_s={self.tau_model_s:g})"


def predictor_lag_factory(*, delay: float, control_dt: float = CONTROL_DT, delay_model: float | None = None,
                          actuator_limits: object = None, **options: Any) -> PredictorLag:
    """:class:`PredictorLag` compensating ``delay_model`` (default: the true ``delay``)."""
    return PredictorLag(delay_model=delay if delay_model is None else delay_model, control_dt=control_dt,
                        actuator_limits=actuator_limits, **options)


TAU_MODEL_OPTION = Option(
    "tau_model_s", "float", 0.05, low=0.0, tunable=True, search=(0.001, 0.2),
    doc="the actuator lag's time constant in the model, s (0: the plain predictor; default 0.05, the motor-lag scenario's)",
)
register(
    "predictor-lag", predictor_lag_factory,
    options=[DELAY_MODEL_OPTION, K_R_OPTION, K_OMEGA_OPTION, INERTIA_MODEL_OPTION, TAU_MODEL_OPTION,
             Option("limit_in_model", "bool", True,
                    doc="the lag acts on the torque the scenario's declared actuator limits let through (box clamp or rotor allocation)")],
    compensates_delay=True,
    summary="predictor feedback whose model has a first-order actuator lag tau_model_s (predicts the motor torque too)",
)

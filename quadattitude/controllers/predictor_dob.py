"""The predictor with a disturbance observer (``predictor-dob``), and actuator-aware prediction.

A constant body torque d holds the paper's predictor off (I, 0): its prediction leaves d
out, so it rests where kappa(R_p, Omega_p) = -d, at ``sin(theta - d D^2 / 2I) = (d / k_R)(1 +
k_Omega D / I)`` (10.9 deg for 0.05 N m at D = 0.3 s). :class:`PredictorDOB` estimates d from
the measured rates and the torque it knows acted (:mod:`quadattitude.controllers._dob_kernels`),
predicts with ``u + d_hat`` and cancels d_hat in the law:

    U(t) = kappa(R_p, Omega_p) - d_hat(t),   (R_p, Omega_p) = eq. (10) over D_hat with u + d_hat.

With an exact model and a constant d, d_hat -> d as exp(-lambda t) and the loop after the
observer has settled is the undelayed Lee loop: zero steady attitude error. With d = 0 and
d_hat(0) = 0 it is :class:`~quadattitude.controllers.predictor.Predictor` (to rounding).

**Actuator-aware prediction** (``limit_in_model``): the scenario's declared limits
(:class:`~quadattitude.plant.ActuatorLimits`) turn each command into the torque the
actuators will produce (the box clamp, or the rotors' allocation), and the model integrates
that, so that the prediction and the observer see the torque that will really act. The
motor lag, which no controller is told, is the ``tau_model_s`` option (0: none).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT
from . import _dob_kernels
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, INERTIA_MODEL_OPTION, K_OMEGA_OPTION, K_R_OPTION, Option, as_batch
from .registry import register
from .predictor import DELAY_MODEL_OPTION, Predictor

__all__ = ["PredictorDOB", "DEFAULT_OBSERVER_BANDWIDTH"]

#: Default observer bandwidth, rad/s: the gusty scenarios' gust correlation rate 1 / 0.5 s = 2
#: rad/s times 2.5, so that the estimate follows the gusts' slow part, while the gyro noise it
#: passes stays lambda I sigma = 0.004 N m (ADIS16448 at 1 kHz), a tenth of the 0.05 N m torque.
DEFAULT_OBSERVER_BANDWIDTH: float = 5.0


class PredictorDOB(Predictor):
    """Predictor feedback with a disturbance observer and, optionally, the actuators in its model.

    Parameters
    ----------
    delay_model, k_R, k_Omega, inertia_model, control_dt
        As :class:`~quadattitude.controllers.predictor.Predictor`.
    observer_bandwidth_rad_s
        lambda, rad/s: d_hat's error decays as exp(-lambda t) (0: no observer).
    tau_model_s
        A first-order actuator lag in the model, s (0: none), as ``predictor-lag``'s.
    limit_in_model
        Model the scenario's declared actuator limits (``actuator_limits``).
    actuator_limits
        The scenario's :class:`~quadattitude.plant.ActuatorLimits` (passed by the harness).
    """

    def __init__(
        self,
        delay_model: float | Sequence[float] | NDArray[np.float64],
        k_R: float = DEFAULT_K_R,
        k_Omega: float = DEFAULT_K_OMEGA,
        inertia_model: ArrayLike | None = None,
        control_dt: float = CONTROL_DT,
        observer_bandwidth_rad_s: float = DEFAULT_OBSERVER_BANDWIDTH,
        tau_model_s: float = 0.0,
        limit_in_model: bool = True,
        actuator_limits: object = None,
    ) -> None:
        from ..plant.limits import UNLIMITED

        super().__init__(delay_model, k_R, k_Omega, inertia_model, control_dt)
        self.observer_bandwidth_rad_s = _validate.number(observer_bandwidth_rad_s, "observer_bandwidth_rad_s", low=0.0, high=1e4, unit="rad/s")
        self.tau_model_s = _validate.lag_time_constant(tau_model_s, "tau_model_s", self.control_dt)
        self.limit_in_model = _validate.flag(limit_in_model, "limit_in_model")
        self.limits = actuator_limits or UNLIMITED
        self._gain = 1.0 - math.exp(-self.observer_bandwidth_rad_s * self.control_dt)
        self._d_hat: NDArray[np.float64] | None = None

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Forget the episode: d_hat = 0, the motors at rest; ``torque_history`` as the predictor's (no lag only)."""
        if torque_history is not None and self.tau_model_s > 0:
            raise ValueError("a lagged model starts from motors at rest; a torque_history is not supported with tau_model_s > 0")
        super().reset(torque_history)
        self._d_hat = None

    def _start(self, B: int) -> None:
        steps = np.full(B, self.horizon_steps, dtype=np.int64) if self._steps is None else self._steps
        if len(steps) != B:
            raise ValueError(f"delay_model has {len(steps)} values, called with a batch of {B}")
        self._dob_steps = np.ascontiguousarray(steps)
        L = int(steps.max()) + 1
        self._dob_hist = np.zeros((B, L, 3))
        if self._pending is not None:
            p = self._pending
            if p.ndim == 3 and len(p) != B:
                raise ValueError(f"torque_history was given for a batch of {len(p)}, called with {B}")
            p = np.broadcast_to(p, (B,) + p.shape[-2:]) if p.ndim == 2 else p
            for b in range(B):  # the last m commands were issued at steps -m .. -1: slots (L - m) .. (L - 1)
                m = min(int(steps[b]), p.shape[1])
                for j in range(1, m + 1):
                    self._dob_hist[b, (-j) % L] = p[b, p.shape[1] - j]
        self._d_hat = np.zeros((B, 3))
        self._w_prev = np.zeros((B, 3))
        self._a_prev = np.zeros((B, 3))
        self.R_pred = np.empty((B, 3, 3))
        self.omega_pred = np.empty((B, 3))

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for measured R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        B = len(R)
        if self._d_hat is None:
            self._start(B)
        elif B != len(self._d_hat):
            raise ValueError(f"batch size changed from {len(self._d_hat)} to {B} without reset()")
        out = np.empty((B, 3))
        lagged = self.tau_model_s > 0
        _dob_kernels.dob_predictor_step(
            R, w, self._w_prev, self._a_prev, self._d_hat, self._dob_hist, self._k, self._dob_steps, self.inertia_model,
            self.control_dt, 1.0 / self.tau_model_s if lagged else 0.0, lagged, self._gain, self.k_R, self.k_Omega,
            out, self.R_pred, self.omega_pred,
        )
        acts = self.limits.applied(out) if self.limit_in_model and self.limits.limited else out  # type: ignore[attr-defined]
        self._dob_hist[:, self._k % self._dob_hist.shape[1]] = acts
        self._k += 1
        return out

    @property
    def disturbance_estimate(self) -> NDArray[np.float64] | None:
        """d_hat (B, 3), N m: the body torque the observer attributes to the scenario."""
        return None if self._d_hat is None else self._d_hat.copy()

    def in_flight(self) -> NDArray[np.float64]:
        """The modelled actuator inputs still in flight, oldest first, (B, N_hat, 3); one N_hat only."""
        if self._d_hat is None:
            raise ValueError("no commands recorded yet: call the controller first")
        if not isinstance(self.horizon_steps, int):
            raise ValueError("in_flight() needs one delay_model for the whole batch")
        N, L = self.horizon_steps, self._dob_hist.shape[1]
        return self._dob_hist[:, (self._k - N + np.arange(N)) % L].copy()

    def __repr__(self) -> str:
        return (super().__repr__()[:-1] + f", observer_bandwidth_rad_s={self.observer_bandwidth_rad_s:g}, "
                f"tau_model_s={self.tau_model_s:g}, limit_in_model={self.limit_in_model})")


def predictor_dob_factory(*, delay: float, control_dt: float = CONTROL_DT, delay_model: float | None = None,
                          actuator_limits: object = None, **options: Any) -> PredictorDOB:
    """:class:`PredictorDOB` compensating ``delay_model`` (default: the true ``delay``)."""
    return PredictorDOB(delay_model=delay if delay_model is None else delay_model, control_dt=control_dt,
                        actuator_limits=actuator_limits, **options)


OBSERVER_OPTION = Option(
    "observer_bandwidth_rad_s", "float", DEFAULT_OBSERVER_BANDWIDTH, low=0.0, high=1e4, tunable=True, search=(0.2, 50.0), log=True,
    doc="disturbance observer bandwidth lambda, rad/s: d_hat's error decays as exp(-lambda t) (0: no observer)",
)
TAU_MODEL_DOB_OPTION = Option(
    "tau_model_s", "float", 0.0, low=0.0, tunable=True, search=(0.001, 0.2),
    doc="a first-order actuator lag in the model, s (0: none; the motor-lag and realistic scenarios' motors: 0.05)",
)
LIMIT_IN_MODEL_OPTION = Option(
    "limit_in_model", "bool", True,
    doc="predict with the torque the scenario's declared actuator limits let through (box clamp or rotor allocation)",
)
register(
    "predictor-dob", predictor_dob_factory,
    options=[DELAY_MODEL_OPTION, K_R_OPTION, K_OMEGA_OPTION, INERTIA_MODEL_OPTION, OBSERVER_OPTION, TAU_MODEL_DOB_OPTION, LIMIT_IN_MODEL_OPTION],
    compensates_delay=True,
    summary="predictor feedback with a disturbance observer: predicts with u + d_hat and cancels d_hat; models the declared actuator limits",
)

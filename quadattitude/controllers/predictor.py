"""The paper's predictor-feedback controller (eqs. 7-11, Proposition 5), two readings."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT, PAPER_INERTIA
from . import _kernels
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, as_batch

__all__ = ["Predictor", "PredictorOmega"]


class Predictor:
    """Predictor feedback: Lee's law applied to the state predicted D_hat ahead.

    At each control step the model (eq. 10)

        R' = R hat(p),   I_hat p' = -p x I_hat p + u,   (R, p)(t) = measured (R, Omega)(t)

    is integrated over the delay horizon with the commands still in flight (the
    controller's own record of what it issued in the last D_hat seconds) to the predicted
    ``(R_p, Omega_p) = (R, p)(t + D_hat)``, and the output is
    ``U(t) = kappa(R_p, Omega_p) = -k_R e_R(R_p) - k_Omega Omega_p + Omega_p x I_hat Omega_p``
    (Proposition 5, with the attitude predicted as well as the rate). With an exact model
    (I_hat = I, D_hat = D) the delayed closed loop is, after t = D, the undelayed Lee loop
    shifted by D.

    The integrator is MuJoCo's RK4 with the command held over each period, compiled
    (``_kernels.predictor_torque``); cost is O(D_hat / dt) per step.

    Parameters
    ----------
    delay_model
        D_hat in s, the delay the controller compensates; a whole multiple of ``control_dt``.
    k_R, k_Omega
        Positive gains of kappa.
    inertia_model
        I_hat, principal moments in kg m^2 (default: the paper's).
    control_dt
        Control period in s (default 1 ms, the model's timestep).
    """

    _mode = _kernels._MODE_FULL

    def __init__(
        self,
        delay_model: float,
        k_R: float = DEFAULT_K_R,
        k_Omega: float = DEFAULT_K_OMEGA,
        inertia_model: ArrayLike | None = None,
        control_dt: float = CONTROL_DT,
    ) -> None:
        self.control_dt = _validate.control_period(control_dt)
        self.horizon_steps = _validate.delay_steps(delay_model, self.control_dt, "delay_model")
        self.delay_model = self.horizon_steps * self.control_dt
        self.k_R = _validate.gain(k_R, "k_R")
        self.k_Omega = _validate.gain(k_Omega, "k_Omega")
        self.inertia_model = _validate.inertia(PAPER_INERTIA if inertia_model is None else inertia_model, "inertia_model")
        self._pending: NDArray[np.float64] | None = None
        self._hist: NDArray[np.float64] | None = None
        self._head = 0
        #: Last predicted attitude (B, 3, 3) and rate (B, 3) at t + D_hat, for inspection.
        self.R_pred: NDArray[np.float64] | None = None
        self.omega_pred: NDArray[np.float64] | None = None

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Forget the episode; load the commands issued before t = 0.

        ``torque_history`` is (M, 3) or (B, M, 3) in N m, oldest first, the last entry
        issued at t = -dt. Only the last N_hat = D_hat / dt commands are in the horizon;
        when M < N_hat the older ones are taken as zero.
        """
        self._hist = None
        self._head = 0
        if torque_history is None:
            self._pending = None
            return
        h = np.asarray(torque_history, dtype=float)
        if h.ndim not in (2, 3) or h.shape[-1] != 3:
            raise ValueError(f"torque_history must have shape (M, 3) or (B, M, 3), got {h.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("torque_history must be finite")
        N, M = self.horizon_steps, h.shape[-2]
        aligned = np.zeros(h.shape[:-2] + (N, 3))
        k = min(N, M)
        if k:
            aligned[..., N - k :, :] = h[..., M - k :, :]
        self._pending = aligned

    def _history(self, batch: int) -> NDArray[np.float64]:
        if self._hist is None:
            N = self.horizon_steps
            if self._pending is None:
                self._hist = np.zeros((batch, N, 3))
            elif self._pending.ndim == 2:
                self._hist = np.repeat(self._pending[None], batch, axis=0)
            elif len(self._pending) == batch:
                self._hist = np.array(self._pending, order="C")
            else:
                raise ValueError(f"torque_history was given for a batch of {len(self._pending)}, called with {batch}")
            self.R_pred = np.empty((batch, 3, 3))
            self.omega_pred = np.empty((batch, 3))
        elif len(self._hist) != batch:
            raise ValueError(f"batch size changed from {len(self._hist)} to {batch} without reset()")
        return self._hist

    def in_flight(self) -> NDArray[np.float64]:
        """The recorded commands still in flight, oldest first, (B, N_hat, 3)."""
        if self._hist is None:
            raise ValueError("no commands recorded yet: call the controller first")
        return np.roll(self._hist, -self._head, axis=1)

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for measured R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        hist = self._history(len(R))
        out = np.empty((len(R), 3))
        _kernels.predictor_torque(
            R, w, hist, self._head, self.inertia_model, self.control_dt,
            self.k_R, self.k_Omega, self._mode, out, self.R_pred, self.omega_pred,
        )
        if self.horizon_steps:
            self._head = (self._head + 1) % self.horizon_steps
        return out

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(delay_model={self.delay_model:g}, k_R={self.k_R:g}, "
            f"k_Omega={self.k_Omega:g}, inertia_model={self.inertia_model.tolist()})"
        )


class PredictorOmega(Predictor):
    """The paper-literal reading of Proposition 5: predict Omega only.

    ``U(t) = -k_R e_R(R(t)) - k_Omega P(t) + P(t) x I_hat P(t)``, where P is the rate
    predicted D_hat ahead by eq. (10) and e_R comes from the *current* measured attitude.
    The attitude error is then D_hat old by the time the torque acts, which is what limits
    this reading at long delays (compare it with :class:`Predictor` in the sweep).
    """

    _mode = _kernels._MODE_OMEGA

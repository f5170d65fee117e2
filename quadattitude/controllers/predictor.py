"""The paper's predictor-feedback controller (eqs. 7-11, Proposition 5), two readings."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT, PAPER_INERTIA
from . import _kernels
from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, INERTIA_MODEL_OPTION, K_OMEGA_OPTION, K_R_OPTION, Option, as_batch
from .registry import register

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

    The integrator is MuJoCo 4's RK4 (RKMK4 on the attitude) with the command held over
    each period, compiled (``_kernels.predictor_step``); cost O(D_hat / dt) per step,
    vectorised across the batch.

    Parameters
    ----------
    delay_model
        D_hat in s, the delay the controller compensates: one value, or one per vehicle of
        the batch (length B; the sweep harness batches several delays in one controller).
        Each a whole multiple of ``control_dt``.
    k_R, k_Omega
        Positive gains of kappa.
    inertia_model
        I_hat, principal moments in kg m^2 (default: the paper's).
    control_dt
        Control period in s (default 1 ms, the model's timestep).
    limit_in_model
        Predict with the torque the scenario's declared actuator limits let through
        (``actuator_limits``: the box clamp or the rotors' allocation) instead of the
        command (default False: the paper's model).
    actuator_limits
        The scenario's :class:`~quadattitude.plant.ActuatorLimits` (passed by the harness).
    """

    _mode = _kernels._MODE_FULL

    def __init__(
        self,
        delay_model: float | Sequence[float] | NDArray[np.float64],
        k_R: float = DEFAULT_K_R,
        k_Omega: float = DEFAULT_K_OMEGA,
        inertia_model: ArrayLike | None = None,
        control_dt: float = CONTROL_DT,
        limit_in_model: bool = False,
        actuator_limits: object = None,
    ) -> None:
        from ..plant.limits import UNLIMITED

        self.limit_in_model = _validate.flag(limit_in_model, "limit_in_model")
        self.limits = actuator_limits or UNLIMITED
        self.control_dt = _validate.control_period(control_dt)
        if np.ndim(delay_model) == 0:
            self._steps: NDArray[np.int64] | None = None
            n = _validate.delay_steps(delay_model, self.control_dt, "delay_model")
            self.horizon_steps: int | NDArray[np.int64] = n
            self.delay_model: float | NDArray[np.float64] = n * self.control_dt
        else:
            values = list(np.asarray(delay_model, dtype=object).ravel())
            if not values:
                raise ValueError("delay_model must not be empty")
            steps = np.array([_validate.delay_steps(d, self.control_dt, f"delay_model[{i}]") for i, d in enumerate(values)], dtype=np.int64)
            self._steps = steps
            self.horizon_steps = steps.copy()
            self.delay_model = steps * self.control_dt
        self.k_R = _validate.gain(k_R, "k_R")
        self.k_Omega = _validate.gain(k_Omega, "k_Omega")
        self.inertia_model = _validate.inertia(PAPER_INERTIA if inertia_model is None else inertia_model, "inertia_model")
        self._pending: NDArray[np.float64] | None = None
        self._hist: NDArray[np.float64] | None = None
        self._k = 0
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
        self._k = 0
        if torque_history is None:
            self._pending = None
            return
        h = np.asarray(torque_history, dtype=float)
        if h.ndim not in (2, 3) or h.shape[-1] != 3:
            raise ValueError(f"torque_history must have shape (M, 3) or (B, M, 3), got {h.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("torque_history must be finite")
        self._pending = h

    def _setup(self, batch: int) -> None:
        if self._steps is not None and len(self._steps) != batch:
            raise ValueError(f"delay_model has {len(self._steps)} values, called with a batch of {batch}")
        steps = self._steps if self._steps is not None else np.full(batch, self.horizon_steps, dtype=np.int64)
        L = int(steps.max())
        # vector blocks of up to LANES rows with one horizon each: rows sorted by horizon,
        # history column c holding row order[c], so a block reads contiguous columns
        order = np.argsort(steps, kind="stable").astype(np.int64)
        starts = [0]
        for c in range(1, batch):
            if c - starts[-1] == _kernels.LANES or steps[order[c]] != steps[order[c - 1]]:
                starts.append(c)
        starts.append(batch)
        # LANES spare columns: a block's idle lanes read past its last row
        hist = np.zeros((L, 3, batch + _kernels.LANES))
        if self._pending is not None and L:
            p = self._pending
            if p.ndim == 3 and len(p) != batch:
                raise ValueError(f"torque_history was given for a batch of {len(p)}, called with {batch}")
            p = np.broadcast_to(p, (batch,) + p.shape[-2:]) if p.ndim == 2 else p
            # the last m commands were issued at steps -m .. -1: slots (L - m) .. (L - 1)
            m = min(L, p.shape[1])
            hist[L - m :, :, :batch] = np.transpose(p[order, p.shape[1] - m :, :], (1, 2, 0))
        self._order = order
        self._blocks = np.array(starts, dtype=np.int64)
        self._hist = hist
        self._steps_b = np.ascontiguousarray(steps)
        self._redo = np.zeros(batch, dtype=np.bool_)
        self.R_pred = np.empty((batch, 3, 3))
        self.omega_pred = np.empty((batch, 3))

    def in_flight(self) -> NDArray[np.float64]:
        """The recorded commands still in flight, oldest first, (B, N_hat, 3); one N_hat only."""
        if self._hist is None:
            raise ValueError("no commands recorded yet: call the controller first")
        if not isinstance(self.horizon_steps, int):
            raise ValueError("in_flight() needs one delay_model for the whole batch")
        N, L, B = self.horizon_steps, self._hist.shape[0], len(self._redo)
        slots = (self._k - N + np.arange(N)) % max(L, 1)
        by_column = np.transpose(self._hist[slots][:, :, :B], (2, 0, 1))
        out = np.empty_like(by_column)
        out[self._order] = by_column
        return out

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for measured R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        B = len(R)
        if self._hist is None:
            self._setup(B)
        elif B != len(self._redo):
            raise ValueError(f"batch size changed from {len(self._redo)} to {B} without reset()")
        out = np.empty((B, 3))
        _kernels.predictor_step(
            R, w, self._hist, self._k, self._steps_b, self._order, self._blocks, self.inertia_model, self.control_dt,
            self.k_R, self.k_Omega, self._mode, _kernels.LANES, out, self.R_pred, self.omega_pred, self._redo,
        )
        if self.limit_in_model and self.limits.limited and self._hist.shape[0]:  # type: ignore[attr-defined]
            # the model integrates what the actuators will produce (column c holds row order[c])
            self._hist[self._k % self._hist.shape[0], :, :B] = self.limits.applied(out)[self._order].T  # type: ignore[attr-defined]
        self._k += 1
        return out

    def __repr__(self) -> str:
        d = self.delay_model if isinstance(self.delay_model, float) else self.delay_model.tolist()
        return (
            f"{type(self).__name__}(delay_model={d}, k_R={self.k_R:g}, "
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


#: D_hat, per vehicle in a batch; None means "the true delay" (exact delay knowledge).
DELAY_MODEL_OPTION = Option(
    "delay_model", "float", None, low=0.0, per_vehicle=True,
    doc="the model delay D_hat the predictor compensates, s, a whole number of control periods (None: the true delay D)",
)


def predictor_factory(*, delay: float, control_dt: float = CONTROL_DT, delay_model: float | None = None,
                      actuator_limits: object = None, **options: Any) -> Predictor:
    """:class:`Predictor` compensating ``delay_model`` (default: the true ``delay``)."""
    return Predictor(delay_model=delay if delay_model is None else delay_model, control_dt=control_dt, actuator_limits=actuator_limits, **options)


def predictor_omega_factory(*, delay: float, control_dt: float = CONTROL_DT, delay_model: float | None = None,
                            actuator_limits: object = None, **options: Any) -> PredictorOmega:
    """:class:`PredictorOmega` compensating ``delay_model`` (default: the true ``delay``)."""
    return PredictorOmega(delay_model=delay if delay_model is None else delay_model, control_dt=control_dt,
                          actuator_limits=actuator_limits, **options)


#: Actuator-aware prediction (off by default: the paper's model integrates the command).
LIMIT_IN_MODEL_OPTION = Option(
    "limit_in_model", "bool", False,
    doc="predict with the torque the scenario's declared actuator limits let through (box clamp or rotor allocation); default off, the paper's model",
)
_OPTIONS = [DELAY_MODEL_OPTION, K_R_OPTION, K_OMEGA_OPTION, INERTIA_MODEL_OPTION, LIMIT_IN_MODEL_OPTION]
register(
    "predictor", predictor_factory, options=_OPTIONS, compensates_delay=True,
    summary="predictor feedback kappa(R_p, Omega_p) on the state predicted D_hat ahead (eqs. 10-11, Proposition 5)",
)
register(
    "predictor-omega", predictor_omega_factory, options=_OPTIONS, compensates_delay=True,
    summary="Proposition 5 literally: -k_R e_R(R(t)) - k_Omega P + P x I_hat P, only Omega predicted",
)

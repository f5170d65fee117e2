"""Controllers as Gymnasium policies: observations in, actions out."""

from __future__ import annotations

import copy
import math
from typing import Any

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

    ``policy(obs)`` splits the observation into (R, Omega) (:func:`~quadattitude.env.state_from_observation`),
    asks the controller for its torque U(t) in N m and returns the action
    ``U / torque_scale_Nm``. One observation (12 + 3N,) gives an action (3,); a vector
    env's batch (B, 12 + 3N) gives (B, 3). Call :meth:`reset` at every env reset.

    A batch of observations (a vector env's) drives one copy of the controller per sub-env.
    The sub-envs end at different steps and Gymnasium resets each on its own (autoreset):
    call :meth:`after_step` with each step's ``terminated`` and ``truncated``, and the copy
    of a sub-env that starts a new episode is reset at the right call for the vector env's
    autoreset mode, so a stateful controller (the predictor's record of its commands
    in flight) never carries one episode's commands into the next. Each sub-env then gets
    the actions a single env would (``tests/test_env.py``).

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
        self.torque_scale_Nm = _validate.gain(torque_scale_Nm, "torque_scale_Nm", high=math.inf)
        self._template = copy.deepcopy(controller)
        self._rows: list[Controller] | None = None  # one controller per sub-env of a vector env
        self._reset_after_call: NDArray[np.bool_] | None = None
        self._history: ArrayLike | None = None

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Reset the controller (``torque_history`` in N m, as
        :meth:`quadattitude.controllers.Controller.reset`), and every sub-env's copy."""
        self.controller.reset(torque_history)
        self._history = torque_history
        self._rows = None
        self._reset_after_call = None

    def after_step(self, terminated: ArrayLike, truncated: ArrayLike, autoreset_mode: Any = None) -> None:
        """Tell the policy which sub-envs ended their episode at the step just taken.

        ``autoreset_mode`` is the vector env's ``metadata["autoreset_mode"]`` (Gymnasium's
        ``AutoresetMode``; default ``NEXT_STEP``, Gymnasium's default). ``NEXT_STEP``: the
        next call still sees the ended episode's last observation (the env ignores that
        action and resets), so those sub-envs' controllers are reset after it;
        ``SAME_STEP``: the observation just returned is the new episode's first, so they are
        reset now.
        """
        done = np.logical_or(np.asarray(terminated, dtype=bool), np.asarray(truncated, dtype=bool)).ravel()
        mode = getattr(autoreset_mode, "value", autoreset_mode) or "NextStep"
        if str(mode).lower().replace("_", "") in ("nextstep", "autoresetmode.nextstep"):
            self._reset_after_call = done if self._reset_after_call is None else (self._reset_after_call | done)
        elif str(mode).lower().replace("_", "") in ("samestep", "autoresetmode.samestep"):
            self._reset_rows(done)
        else:
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}")

    def _reset_rows(self, rows: NDArray[np.bool_]) -> None:
        if self._rows is None:
            return  # no sub-env has called yet: the copies will start fresh
        for i in np.flatnonzero(rows):
            self._rows[i] = self._fresh()

    def _fresh(self) -> Controller:
        c = copy.deepcopy(self._template)
        c.reset(self._history)
        return c

    def __call__(self, observation: ArrayLike) -> NDArray[np.float64]:
        R, omega_body = state_from_observation(observation)
        single = R.ndim == 2
        if single:
            torque_Nm = self.controller(R.reshape(-1, 3, 3), omega_body.reshape(-1, 3))
        else:
            B = len(R)
            if self._rows is None:
                self._rows = [self._fresh() for _ in range(B)]
            if len(self._rows) != B:
                raise ValueError(f"the policy drives {len(self._rows)} sub-envs, called with {B} observations")
            torque_Nm = np.concatenate([c(R[i : i + 1], omega_body[i : i + 1]) for i, c in enumerate(self._rows)])
            if self._reset_after_call is not None:
                self._reset_rows(self._reset_after_call)
                self._reset_after_call = None
        action = torque_Nm / self.torque_scale_Nm
        return action[0] if single else action

    def __repr__(self) -> str:
        return f"ControllerPolicy({self.controller!r}, torque_scale_Nm={self.torque_scale_Nm:g})"

"""The delayed closed loop on MuJoCo: one loop for single episodes and batched sweeps.

Control step k at ``t_k = k dt`` reads the measured state ``(R, Omega)(t_k)`` from MuJoCo,
asks the controller for ``U(t_k)``, passes it through the FIFO :class:`DelayLine` and holds
the delayed torque ``U(t_k - D)`` on the body-torque actuators for one physics step. This
is eq. (1), ``I Omega' = -Omega x I Omega + U(t - D)``, with a zero-order hold at 1 ms.

:func:`simulate` runs one episode; :func:`run_batch` runs many at once on
``mujoco.batch.Batch`` (the sweep harness uses it), and :func:`simulate` is a batch of one.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate
from .controllers import Controller, make_controller
from .controllers._kernels import observe, quat_to_matrix
from .delay import DelayLine
from .metrics import DIVERGED_RATE, EpisodeMetrics, episode_metrics, metrics_from_series
from .model import CONTROL_DT, PAPER_INERTIA, PAPER_OMEGA0, PAPER_R0, load_model
from .so3 import attitude_error_angle, matrix_to_quat_wxyz

__all__ = ["Trajectory", "BatchResult", "simulate", "run_batch"]

#: Control steps between two progress callbacks of :func:`run_batch`.
PROGRESS_EVERY: int = 500


@dataclass
class Trajectory:
    """One simulated episode; sample k is time ``t[k]``.

    ``torque_cmd[k]`` is the command issued at ``t[k]`` and ``torque_applied[k]`` the
    torque the body receives over ``[t[k], t[k] + dt)``, i.e. ``torque_cmd[k - N]`` (or
    the pre-history). A diverged episode ends at the sample where it diverged.
    """

    t: NDArray[np.float64]
    R: NDArray[np.float64]
    omega: NDArray[np.float64]
    torque_cmd: NDArray[np.float64]
    torque_applied: NDArray[np.float64]
    delay: float
    control_dt: float
    diverged: bool
    controller: str = ""
    inertia: NDArray[np.float64] = field(default_factory=lambda: PAPER_INERTIA.copy())

    @property
    def attitude_error_deg(self) -> NDArray[np.float64]:
        """theta(t) = arccos((tr R - 1) / 2) in degrees."""
        return np.degrees(attitude_error_angle(self.R))

    def metrics(self) -> EpisodeMetrics:
        """Convergence, settling time, effort, ... (see :mod:`quadattitude.metrics`)."""
        return episode_metrics(self.t, self.R, self.omega, self.torque_applied, self.control_dt, self.diverged)


@dataclass
class BatchResult:
    """Outcome of :func:`run_batch`: per-episode series (B, n + 1) and divergence flags.

    Rows stop at ``end[b]`` (inclusive); later samples of a diverged row repeat nothing
    and are NaN. ``R``, ``omega``, ``torque_cmd`` and ``torque_applied`` are present
    when the run recorded full trajectories.
    """

    t: NDArray[np.float64]
    angle_rad: NDArray[np.float64]
    rate: NDArray[np.float64]
    torque_norm: NDArray[np.float64]
    end: NDArray[np.int64]
    diverged: NDArray[np.bool_]
    control_dt: float
    R: NDArray[np.float64] | None = None
    omega: NDArray[np.float64] | None = None
    torque_cmd: NDArray[np.float64] | None = None
    torque_applied: NDArray[np.float64] | None = None

    def metrics(self, b: int) -> EpisodeMetrics:
        """Metrics of episode ``b``."""
        e = int(self.end[b]) + 1
        return metrics_from_series(
            self.t[:e], self.angle_rad[b, :e], self.rate[b, :e], self.torque_norm[b, :e],
            self.control_dt, bool(self.diverged[b]),
        )


@functools.lru_cache(maxsize=1)
def _base_model() -> mujoco.MjModel:
    return load_model()


def horizon_steps(horizon: float, control_dt: float) -> int:
    """Number of control steps in ``horizon`` s, which must be positive and finite."""
    if isinstance(horizon, bool) or not isinstance(horizon, (int, float, np.floating, np.integer)):
        raise ValueError(f"horizon must be a number of seconds, got {horizon!r}")
    h = float(horizon)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"horizon must be a positive finite number of seconds, got {h!r}")
    return max(1, int(round(h / control_dt)))


def run_batch(
    groups: Sequence[tuple[Controller, ArrayLike]],
    delay: ArrayLike,
    horizon: float,
    R0: ArrayLike,
    omega0: ArrayLike,
    inertia: ArrayLike,
    *,
    torque_history: ArrayLike | None = None,
    control_dt: float = CONTROL_DT,
    record_full: bool = False,
    nthread: int = 1,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Run B delayed closed loops in lockstep on one ``mujoco.batch.Batch``.

    Parameters
    ----------
    groups
        ``(controller, rows)`` pairs: the controller drives the episodes ``rows`` (indices
        into the batch) as one controller batch. Every row belongs to exactly one group.
    delay
        True input delay D in s, (B,) or one value.
    horizon
        Episode length in s.
    R0, omega0, inertia
        Initial attitudes (B, 3, 3), body rates (B, 3) in rad/s, and the plants' principal
        moments (B, 3) in kg m^2. Inputs are trusted: validate at the caller.
    torque_history
        Pre-history U(theta) on [-D, 0), (B, N, 3), shared N; None for zeros.
    record_full
        Keep R, omega and both torques per sample (memory B x n x 21 doubles).
    nthread
        Threads of the MuJoCo batch.
    progress
        Called with the number of episode-steps advanced since its last call, every
        ``PROGRESS_EVERY`` control steps.
    """
    R0 = np.asarray(R0, dtype=float)
    B = len(R0)
    n = horizon_steps(horizon, control_dt)
    delays = np.broadcast_to(np.asarray(delay, dtype=float), (B,))
    line = DelayLine(delays, control_dt=control_dt, n_inputs=3, batch_size=B)
    line.reset(torque_history)

    covered = np.zeros(B, dtype=int)
    group_rows: list[tuple[Controller, slice | NDArray[np.int64]]] = []
    for controller, rows in groups:
        r = np.asarray(rows, dtype=np.int64)
        covered[r] += 1
        # contiguous rows become a slice: the controller then gets views, not copies
        if r.size and np.array_equal(r, np.arange(r[0], r[0] + r.size)):
            group_rows.append((controller, slice(int(r[0]), int(r[0]) + r.size)))
        else:
            group_rows.append((controller, r))
        if torque_history is None:
            controller.reset()
        else:
            controller.reset(np.asarray(torque_history, dtype=float)[r])
    if np.any(covered != 1):
        raise ValueError("every episode must belong to exactly one controller group")

    model = _base_model()
    if abs(model.opt.timestep - control_dt) > 1e-12:
        raise ValueError(f"control_dt {control_dt:g} s must equal the model timestep {model.opt.timestep:g} s")
    sim = mujoco.batch.Batch(model, B, nthread=nthread)
    inertia = np.broadcast_to(np.asarray(inertia, dtype=float), (B, 3))
    if np.any(inertia != model.body_inertia[1]):
        sim.body("quadrotor").inertia = inertia
        sim.set_const()
    qpos = sim.bind("qpos")
    qvel = sim.bind("qvel")
    ctrl = sim.bind("ctrl")
    qpos[:] = matrix_to_quat_wxyz(R0)
    qvel[:] = np.asarray(omega0, dtype=float)

    t = np.arange(n + 1) * control_dt
    angle = np.full((B, n + 1), np.nan)
    rate = np.full((B, n + 1), np.nan)
    tnorm = np.full((B, n + 1), np.nan)
    m = n + 1 if record_full else 0
    R_rec = np.full((B, m, 3, 3), np.nan)
    w_rec = np.full((B, m, 3), np.nan)
    cmd_rec = np.full((B, m, 3), np.nan)
    app_rec = np.full((B, m, 3), np.nan)
    end = np.full(B, n, dtype=np.int64)
    diverged = np.zeros(B, dtype=bool)
    alive = np.ones(B, dtype=bool)
    bad = np.zeros(B, dtype=bool)
    alive_ids: NDArray[np.int32] | None = None  # None: all

    R = np.empty((B, 3, 3))
    w = np.empty((B, 3))
    u_cmd = np.empty((B, 3))
    for k in range(n + 1):
        np.copyto(w, qvel)
        quat_to_matrix(qpos, R)
        for controller, r in group_rows:
            u_cmd[r] = controller(R[r], w[r])
        u_app = line.push(u_cmd)
        nbad = observe(k, R, w, u_cmd, u_app, alive, DIVERGED_RATE, angle, rate, tnorm, R_rec, w_rec, cmd_rec, app_rec, bad)
        if nbad:
            diverged |= bad
            end[bad] = k
            alive &= ~bad
            if not alive.any():
                break
            alive_ids = np.flatnonzero(alive).astype(np.int32)
        if progress is not None and k and k % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY * B)
        if k == n:
            break
        ctrl[:] = u_app
        try:
            sim.step(alive_ids)
        except mujoco.batch.SimulationError as exc:
            # MuJoCo rejected a state: that episode has diverged; the others ran on
            failed = np.zeros(B, dtype=bool)
            failed[exc.ids] = True
            diverged |= failed
            end[failed] = k
            alive &= ~failed
            if not alive.any():
                break
            alive_ids = np.flatnonzero(alive).astype(np.int32)

    out = BatchResult(t=t, angle_rad=angle, rate=rate, torque_norm=tnorm, end=end, diverged=diverged, control_dt=control_dt)
    if record_full:
        out.R, out.omega, out.torque_cmd, out.torque_applied = R_rec, w_rec, cmd_rec, app_rec
    return out


def simulate(
    controller: str | Controller,
    delay: float,
    horizon: float = 10.0,
    *,
    R0: ArrayLike | None = None,
    omega0: ArrayLike | None = None,
    inertia: ArrayLike | None = None,
    torque_history: ArrayLike | None = None,
    control_dt: float = CONTROL_DT,
    **controller_options: Any,
) -> Trajectory:
    """Simulate one episode of the delayed attitude loop (eq. 1) on MuJoCo.

    Parameters
    ----------
    controller
        A registered name (``"lee"``, ``"predictor"``, ``"predictor-omega"``, ...) or an
        object following :class:`~quadattitude.controllers.Controller`.
    delay
        True input delay D in s: finite, >= 0, a whole multiple of ``control_dt``.
    horizon
        Episode length in s (default 10).
    R0, omega0
        Initial attitude (body to world) and body rate in rad/s; default: the paper's
        (section 5), a 90 degree rotation about y and Omega(0) = (0.2, 0.1, 0.5).
    inertia
        The plant's principal moments in kg m^2 (default: the paper's
        diag(0.082, 0.0845, 0.1377)).
    torque_history
        Pre-history U(theta), theta in [-D, 0): (N, 3) in N m, oldest first; zeros if None.
    control_dt
        Control period in s; must equal the MJCF timestep (1 ms).
    **controller_options
        Options for a named controller: ``k_R``, ``k_Omega``, ``inertia_model`` (I_hat)
        and, for the predictors, ``delay_model`` (D_hat, default ``delay``).

    Returns
    -------
    Trajectory
        Arrays t, R, omega, torque_cmd, torque_applied and ``metrics()``.

    Examples
    --------
    >>> traj = simulate("predictor", delay=0.1, k_R=2.0, k_Omega=1.5)
    >>> traj.metrics()["converged"]
    True
    """
    control_dt = _validate.control_period(control_dt)
    n_delay = _validate.delay_steps(delay, control_dt, "delay")
    delay = n_delay * control_dt
    horizon_steps(horizon, control_dt)
    R0 = _validate.rotation(PAPER_R0 if R0 is None else R0, "R0")
    omega0 = _validate.finite_vector(PAPER_OMEGA0 if omega0 is None else omega0, (3,), "omega0")
    plant_inertia = _validate.inertia(PAPER_INERTIA if inertia is None else inertia, "inertia")
    history = None
    if torque_history is not None:
        history = _validate.finite_vector(torque_history, (n_delay, 3), "torque_history")
    if isinstance(controller, str):
        ctrl_obj = make_controller(controller, delay=delay, control_dt=control_dt, **controller_options)
        name = controller
    else:
        if controller_options:
            raise ValueError(
                f"controller options {sorted(controller_options)} apply to a named controller; "
                "configure the controller object itself instead"
            )
        if not isinstance(controller, Controller):
            raise ValueError(f"controller must be a registered name or have reset() and __call__(), got {controller!r}")
        ctrl_obj = controller
        name = repr(controller)
    res = run_batch(
        [(ctrl_obj, [0])], delay, horizon, R0[None], omega0[None], plant_inertia[None],
        torque_history=None if history is None else history[None],
        control_dt=control_dt, record_full=True,
    )
    e = int(res.end[0]) + 1
    assert res.R is not None and res.omega is not None and res.torque_cmd is not None and res.torque_applied is not None
    return Trajectory(
        t=res.t[:e].copy(), R=res.R[0, :e].copy(), omega=res.omega[0, :e].copy(),
        torque_cmd=res.torque_cmd[0, :e].copy(), torque_applied=res.torque_applied[0, :e].copy(),
        delay=delay, control_dt=control_dt, diverged=bool(res.diverged[0]), controller=name,
        inertia=plant_inertia,
    )

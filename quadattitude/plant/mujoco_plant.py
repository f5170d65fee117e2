"""The plant: the only code that touches MuJoCo state during an episode.

:class:`BatchPlant` holds B vehicles of ``models/quadrotor.xml`` on one
``mujoco.batch.Batch`` (bit-identical to a loop of ``mj_step``). One control period is

1. :meth:`~BatchPlant.sense`: read the true state ``(R, Omega)(t_k)`` and the measured one the
   controller sees (the true one plus the IMU errors of the plant's parameters), and stop
   rows whose state diverged;
2. :meth:`~BatchPlant.actuate`: turn the delayed command ``U(t_k - D)`` into what the
   actuators apply over the period (the only ``ctrl`` write of the package; MuJoCo's own
   rule: the command clamped to the actuator's ``ctrlrange`` when it has one) and report it;
3. :meth:`~BatchPlant.step`: one ``mj_step`` of the live rows; a row for which MuJoCo raised
   an error or a warning (it would have replaced the state or the control: ``BADQACC``,
   ``BADCTRL``, a singular inertia, ...) stops at its last accepted state (warnings are read
   by the next ``sense``, in the same compiled pass as the state).

Divergence is decided here and only here: non-finite state, |Omega| above
``PlantParams.diverged_rate_rad_s``, a non-finite applied torque, or any MuJoCo warning or
error. ``end[b]`` is the last valid sample of row b and ``reason(b)`` says why it stopped.
The batched simulator drives B vehicles; the Gymnasium env drives a plant of one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model import CONTROL_DT
from ..so3 import exp_so3
from . import _kernels
from .ending import _CODE_TEXT, _WARNING_NAMES, EndKind, describe
from .models import actuator_model
from .noise import NOISE_CHUNK, next_normals
from .params import PlantParams, episode_seed

__all__ = ["BatchPlant", "NOT_ENDED", "EndKind"]

#: ``end[b]`` of a row that is still running.
NOT_ENDED: int = np.iinfo(np.int64).max


class BatchPlant:
    """B quadrotors of eq. (1) on one MuJoCo batch, one ``mj_step`` per control period.

    Parameters
    ----------
    params
        One :class:`~quadattitude.plant.PlantParams` per vehicle (a single one means a batch of one).
    control_dt
        Control period in s; must equal the MJCF timestep (1 ms, ``models/README.md``).
    nthread
        Threads of the MuJoCo batch.

    Attributes
    ----------
    R, omega_body
        The true state read by the last :meth:`sense`: (B, 3, 3) body-to-world and (B, 3)
        rad/s. Metrics use these.
    end
        (B,) the last valid sample of each row, ``NOT_ENDED`` while it runs.
    alive
        (B,) rows still stepping.
    """

    def __init__(self, params: PlantParams | Sequence[PlantParams], *, control_dt: float = CONTROL_DT, nthread: int = 1) -> None:
        plist = [params] if isinstance(params, PlantParams) else list(params)
        if not plist or not all(isinstance(p, PlantParams) for p in plist):
            raise ValueError("BatchPlant needs one PlantParams per vehicle")
        self.params: tuple[PlantParams, ...] = tuple(plist)
        self.batch_size = B = len(plist)
        keys = {p.actuator_key for p in plist}
        if len(keys) != 1:
            raise ValueError(f"one BatchPlant simulates one actuator model; got torque limits / motor lags {sorted(keys, key=str)}")
        model = actuator_model(*keys.pop())
        if abs(model.opt.timestep - control_dt) > 1e-12:
            raise ValueError(f"control_dt {control_dt:g} s must equal the model timestep {model.opt.timestep:g} s")
        self.model = model
        self.control_dt = float(model.opt.timestep)
        self._sim = sim = mujoco.batch.Batch(model, B, nthread=nthread)
        inertia = np.array([p.inertia for p in plist])
        if np.any(inertia != model.body_inertia[model.body("quadrotor").id]):
            sim.body("quadrotor").inertia = inertia
            sim.set_const()
        self._bound = np.array([p.diverged_rate_rad_s for p in plist])
        self._bound_scalar = float(self._bound[0]) if np.all(self._bound == self._bound[0]) else None
        self._qpos = sim.bind("qpos")
        self._qvel = sim.bind("qvel")
        self._ctrl = sim.bind("ctrl")
        self._act = sim.bind("act") if model.na else None
        self.rotors = plist[0].actuation == "rotors"
        if self.rotors:  # the allocator of plant.rotors, and its buffers
            from .rotors import rotor_buffers

            self._hover, self._alloc, self._no_count, self._alloc_tau_T, self._thrust_cmd, self._thrust = rotor_buffers(model, B)
        self._qfrc = sim.bind("qfrc_applied")
        self._warning = sim.warning  # (B, mjNWARNING, 2): lastinfo, number (live view)
        # MuJoCo's actuator rule for a motor: ctrl clamped to ctrlrange when ctrllimited
        limited = model.actuator_ctrllimited.astype(bool)
        self._lo = np.where(limited, model.actuator_ctrlrange[:, 0], -np.inf)
        self._hi = np.where(limited, model.actuator_ctrlrange[:, 1], np.inf)
        self.R = np.empty((B, 3, 3))
        self.omega_body = np.empty((B, 3))
        # sensors and disturbances: per-row scales (zero where a row has none)
        self._noisy = any(p.noisy for p in plist)
        self._disturbed = any(p.disturbed for p in plist)
        self._sigma_w = np.array([[p.gyro_noise_density / math.sqrt(self.control_dt)] for p in plist])
        self._sigma_R = np.array([[p.attitude_noise_rad] for p in plist])
        self._attitude_noisy = any(p.attitude_noise_rad > 0 for p in plist)
        # a correlated estimate error (attitude_noise_tau_s > 0): first-order Gauss-Markov
        gm = np.array([[p.attitude_noise_rad > 0 and p.attitude_noise_tau_s > 0] for p in plist])
        self._att_gm = gm if gm.any() else None
        att_phi = np.array([[math.exp(-self.control_dt / p.attitude_noise_tau_s) if p.attitude_noise_tau_s > 0 else 0.0] for p in plist])
        self._att_phi = att_phi
        self._att_kick = self._sigma_R * np.sqrt(1.0 - att_phi**2)
        self._bias_sigma = np.array([[p.gyro_bias_sigma] for p in plist])
        self._d_const = np.array([p.disturbance_torque_Nm for p in plist])
        self._gust_sigma = np.array([[p.gust_sigma_Nm] for p in plist])
        phi = np.array([[math.exp(-self.control_dt / p.gust_tau_s) if p.gust_tau_s > 0 else 0.0] for p in plist])
        self._gust_phi = phi
        self._gust_kick = self._gust_sigma * np.sqrt(1.0 - phi**2)
        self.R_measured = self.R if not self._noisy else np.empty((B, 3, 3))
        self.omega_measured = self.omega_body if not self._noisy else np.empty((B, 3))
        self._applied = np.empty((B, 3))
        self._prev_qpos = np.empty_like(self._qpos)
        self._prev_qvel = np.empty_like(self._qvel)
        self._rose = np.zeros(self._warning.shape[:2], dtype=bool)
        self._code = np.zeros(B, dtype=np.int8)
        self._reasons: dict[int, tuple[EndKind, str]] = {}
        self._rows = np.arange(B)
        self.reset(np.tile([1.0, 0.0, 0.0, 0.0], (B, 1)), np.zeros((B, 3)))

    # -- episode ---------------------------------------------------------------------------

    def reset(self, quat_wxyz: ArrayLike, omega_body: ArrayLike, seeds: Sequence[np.random.SeedSequence] | None = None) -> None:
        """Start every row at ``quat_wxyz`` (B, 4), body to world, and ``omega_body`` (B, 3) rad/s.

        ``seeds``: one ``SeedSequence`` per row for its random effects (noise, bias, gusts;
        default :func:`episode_seed(0, b) <quadattitude.plant.episode_seed>`). Each row's
        generator first draws its gyro bias (3 normals), then chunks of
        ``NOISE_CHUNK`` samples x 9 normals (gyro noise, attitude noise, gust). Inputs
        are trusted (validate at the caller); the step count restarts at 0.
        """
        B = self.batch_size
        self.k = 0
        self.saturated_steps = np.zeros(B, dtype=np.int64)  # control periods with an actuator at its limit
        self.end = np.full(B, NOT_ENDED, dtype=np.int64)
        self.alive = np.ones(B, dtype=bool)
        #: (B,) the step count at which each row's episode started (0 after :meth:`reset`)
        self.start = np.zeros(B, dtype=np.int64)
        self._reasons = {}
        self._warn_seen = np.zeros(self._warning.shape[:2], dtype=self._warning.dtype)
        if self._noisy or self._disturbed:
            self._z = np.empty((B, NOISE_CHUNK, 9))
            self._z_at = np.full(B, NOISE_CHUNK, dtype=np.int64)  # each row's next sample: draw on first use
            self._z_sync = True  # every row at the same sample (then one slice serves them all)
            self.gust_Nm = np.zeros((B, 3))
            self.gyro_bias = np.zeros((B, 3))
            self.attitude_error_rad = np.zeros((B, 3)) if self._att_gm is not None else None
        else:
            self.gyro_bias = np.zeros((B, 3))
            self.gust_Nm = np.zeros((B, 3))
            self.attitude_error_rad = None
        self._restart(np.ones(B, dtype=bool), quat_wxyz, omega_body, seeds)

    def reset_rows(self, rows: ArrayLike, quat_wxyz: ArrayLike, omega_body: ArrayLike,
                   seeds: Sequence[np.random.SeedSequence] | None = None) -> None:
        """Start only the rows of the boolean mask ``rows`` (B,) again, the others going on.

        ``quat_wxyz`` (n, 4), ``omega_body`` (n, 3) and ``seeds`` (n) are for those n rows in
        row order. A restarted row runs exactly as after :meth:`reset` with its seed; its
        samples count from ``start[b]`` (the step count now), and ``end[b]`` stays on
        the plant's count. The vector env's autoreset of one sub-env.
        """
        mask = np.asarray(rows, dtype=bool)
        if mask.shape != (self.batch_size,):
            raise ValueError(f"rows must be a boolean mask of shape ({self.batch_size},), got {mask.shape}")
        if not mask.any():
            return
        if self._noisy or self._disturbed:
            self._z_sync = False
        self.saturated_steps[mask] = 0
        self.end[mask] = NOT_ENDED
        self.alive |= mask
        self.start[mask] = self.k
        for i in np.flatnonzero(mask).tolist():
            self._reasons.pop(i, None)
        self._restart(mask, quat_wxyz, omega_body, seeds)

    def _restart(self, mask: NDArray[np.bool_], quat_wxyz: ArrayLike, omega_body: ArrayLike,
                 seeds: Sequence[np.random.SeedSequence] | None) -> None:
        """The state of the rows of ``mask``: MuJoCo's, the motors', the random effects'."""
        every = bool(mask.all())
        ids = np.flatnonzero(mask)
        self._sim.reset(None if every else ids.astype(np.int32), stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[mask] = quat_wxyz
        self._qvel[mask] = omega_body
        self._ctrl[mask] = 0.0
        if self._act is not None:
            # the motors start in equilibrium: zero torque, or the rotors at hover thrust
            self._act[mask] = self._hover if self.rotors else 0.0
        if self._noisy or self._disturbed:
            seq = [episode_seed(0, b) for b in ids.tolist()] if seeds is None else list(seeds)
            if len(seq) != len(ids):
                raise ValueError(f"{len(seq)} seeds for {len(ids)} rows")
            if every:
                self._rngs = [np.random.default_rng(s) for s in seq]
            else:
                for b, s in zip(ids.tolist(), seq):
                    self._rngs[b] = np.random.default_rng(s)
            self.gyro_bias[mask] = self._bias_sigma[mask] * np.array([self._rngs[b].standard_normal(3) for b in ids.tolist()])
            self._z_at[mask] = NOISE_CHUNK  # draw on first use
            z0 = next_normals(self._z, self._z_at, self._z_sync, self._rngs, self._rows, None if every else mask)
            self.gust_Nm[mask] = (self._gust_sigma * z0[:, 6:9])[mask]  # stationary starts
            if self.attitude_error_rad is not None:
                self.attitude_error_rad[mask] = (self._sigma_R * z0[:, 3:6])[mask]
        self._n_alive = int(self.alive.sum())
        self._alive_ids = None if self._n_alive == self.batch_size else np.flatnonzero(self.alive).astype(np.int32)
        self._code[mask] = _kernels.OK
        self._warn_seen[mask] = self._warning[mask, :, 1]

    @property
    def quat_wxyz(self) -> NDArray[np.float64]:
        """The attitudes as unit quaternions (B, 4), scalar first, body to world (a copy of qpos)."""
        return self._qpos.copy()

    @property
    def done(self) -> bool:
        """Whether every row has stopped."""
        return self._n_alive == 0

    @property
    def diverged(self) -> NDArray[np.bool_]:
        """(B,) rows that stopped because they diverged."""
        return self.end != NOT_ENDED

    def end_kind(self, b: int) -> EndKind:
        """Why row b stopped, as an :class:`EndKind` (``RUNNING`` while it runs)."""
        if self.end[b] == NOT_ENDED:
            return EndKind.RUNNING
        if b in self._reasons:
            return self._reasons[b][0]
        return EndKind.RATE_BOUND if int(self._code[b]) == _kernels.RATE_BOUND else EndKind.NON_FINITE

    def end_detail(self, b: int) -> str:
        """The details of row b's end: MuJoCo's warning names or error text, the reason its
        driver gave, the rate bound ('' while it runs)."""
        if self.end[b] == NOT_ENDED:
            return ""
        if b in self._reasons:
            return self._reasons[b][1]
        code = int(self._code[b])
        if code == _kernels.RATE_BOUND:
            return f"{self._bound[b]:g} rad/s"
        return _CODE_TEXT.get(code, "diverged")

    def reason(self, b: int) -> str:
        """Why row b stopped, in words ('' while it runs): the ``reason`` column of a sweep."""
        return describe(self.end_kind(b), self.end_detail(b))

    # -- one control period ----------------------------------------------------------------

    def sense(self, rows: NDArray[np.bool_] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Read the state at t_k; return what the controller measures, (R (B,3,3), omega_body (B,3)).

        ``rows`` (a boolean mask (B,)) senses only those rows, the others keeping what their
        last sense measured and their noise streams where they were: the first sample of rows
        just restarted by :meth:`reset_rows`, while the others have sensed this step already.

        The true state is in ``R`` and ``omega_body``; the measured one (returned,
        also ``R_measured``, ``omega_measured``) adds the IMU errors of the
        :class:`~quadattitude.plant.PlantParams`, and is the true state itself for perfect sensors (do not
        modify the arrays). Rows whose state is non-finite or
        spins faster than the bound stop at this sample; rows for which MuJoCo warned
        during the last :meth:`step` (it replaced their state or control) get the state
        before that step back and stop at the previous sample.
        """
        bound = self._bound_scalar
        if bound is not None:
            nbad = _kernels.sense(
                self._qpos, self._qvel, self.R, self.omega_body, self.alive, bound, self._code,
                self._prev_qpos, self._prev_qvel, self._warning, self._warn_seen, self._rose,
            )
        else:  # pragma: no cover - per-row bounds, rare
            nbad = 0
            for b in range(self.batch_size):
                row = slice(b, b + 1)
                nbad += _kernels.sense(
                    self._qpos[row], self._qvel[row], self.R[row], self.omega_body[row], self.alive[row],
                    float(self._bound[b]), self._code[row], self._prev_qpos[row], self._prev_qvel[row],
                    self._warning[row], self._warn_seen[row], self._rose[row],
                )
        if rows is not None and (self._noisy or self._disturbed):
            kept = (self._zk.copy(), self.R_measured.copy(), self.omega_measured.copy(),
                    None if self.attitude_error_rad is None else self.attitude_error_rad.copy())
        if self._noisy or self._disturbed:
            self._zk = next_normals(self._z, self._z_at, self._z_sync, self._rngs, self._rows, rows)
        if self._noisy:
            # the IMU: gyro = Omega + bias + white noise; attitude estimate = R exp(hat(n))
            z = self._zk
            np.add(self.omega_body, self.gyro_bias, out=self.omega_measured)
            self.omega_measured += self._sigma_w * z[:, 0:3]
            if self._att_gm is not None:  # the correlated error n_k, then n_{k+1}
                n = self.attitude_error_rad
                white = self._sigma_R * z[:, 3:6]
                np.matmul(self.R, exp_so3(np.where(self._att_gm, n, white)), out=self.R_measured)
                self.attitude_error_rad = self._att_phi * n + self._att_kick * z[:, 3:6]
            elif self._attitude_noisy:
                np.matmul(self.R, exp_so3(self._sigma_R * z[:, 3:6]), out=self.R_measured)
            else:
                np.copyto(self.R_measured, self.R)
        if rows is not None and (self._noisy or self._disturbed):
            others = ~rows
            for now, before in zip((self._zk, self.R_measured, self.omega_measured, self.attitude_error_rad), kept):
                if before is not None:
                    now[others] = before[others]
        if nbad:
            bad = self._code != _kernels.OK
            rejected = bad & self.alive & (self._code == _kernels.MUJOCO_WARNING)
            for i in np.flatnonzero(rejected).tolist():
                self._reasons[i] = (EndKind.MUJOCO_WARNING, ", ".join(_WARNING_NAMES[w] for w in np.flatnonzero(self._rose[i])))
            # a rejected step ends the row at the sample before it (its state is restored)
            self._stop(rejected, at=self.k - 1)
            self._stop(bad)
        return self.R_measured, self.omega_measured

    def actuate(self, torque_cmd: NDArray[np.float64]) -> NDArray[np.float64]:
        """Command the body torques ``torque_cmd`` (B, 3) in N m; return what is applied.

        The returned array (B, 3) is the torque the actuators exert, by MuJoCo's rule: the
        command clamped to ``ctrlrange`` when the plant has a torque limit, held over the
        period; with a motor lag, the motors' state ``act`` at t_k (the lag then moves it
        toward the clamped command during the step). It is the plant's buffer, valid until
        the next call. A row with a non-finite command stops here (MuJoCo would zero it and
        warn). Disturbance torques, if any, are set here too (``qfrc_applied``, body frame)
        and are not part of the returned torque.
        """
        if self.rotors:
            # the allocator (plant.rotors): collective free, yaw given up first, roll-pitch
            # direction kept; the thrusts are inside ctrlrange, which MuJoCo still applies
            M, n, s_hover, t_max = self._alloc
            _kernels.allocate(torque_cmd, M, n, s_hover, t_max, self._thrust_cmd, self.alive, self.saturated_steps)
            if _kernels.actuate(self._thrust_cmd, self._ctrl, self._thrust, self._lo, self._hi, self.alive, self._code, self._no_count):
                self._stop(self._code != _kernels.OK)
            thrust = self._act if self._act is not None else self._thrust
            # the body torque they give, T (B, 4) @ A (4, 3) summed rotor by rotor: the same
            # sum for a row whatever the batch size (a BLAS matmul orders it by the batch's)
            A = self._alloc_tau_T
            np.multiply(thrust[:, 0:1], A[0], out=self._applied)
            for j in range(1, A.shape[0]):
                self._applied += thrust[:, j : j + 1] * A[j]
        else:
            if _kernels.actuate(torque_cmd, self._ctrl, self._applied, self._lo, self._hi, self.alive, self._code, self.saturated_steps):
                self._stop(self._code != _kernels.OK)
            if self._act is not None:
                np.copyto(self._applied, self._act)  # the motors' torque at t_k (act, N m)
        if self._disturbed:
            np.add(self._d_const, self.gust_Nm, out=self._qfrc)
            self.gust_Nm = self._gust_phi * self.gust_Nm + self._gust_kick * self._zk[:, 6:9]
        return self._applied

    def step(self) -> None:
        """Advance the live rows by one control period (one ``mj_step``).

        Rows for which MuJoCo raised an error keep their state and stop at the current
        sample; a warning (MuJoCo replaced the state or the control) is detected by the
        next :meth:`sense`, which gives the row back the state before this step.
        """
        if self.done:
            return
        try:
            self._sim.step(self._alive_ids)
        except mujoco.batch.SimulationError as exc:
            # those rows kept the state they had before the call
            mask = np.zeros(self.batch_size, dtype=bool)
            for i in np.asarray(exc.ids).tolist():
                self._code[i] = _kernels.MUJOCO_ERROR
                self._reasons[i] = (EndKind.MUJOCO_ERROR, self._sim.error(i).strip())
                mask[i] = True
            self._stop(mask)
        # warnings (MuJoCo replaced a state or a control) are read by the next sense()
        self.k += 1

    def stop(self, rows: NDArray[np.bool_], reason: str) -> None:
        """End the live ``rows`` (B,) at the current sample for ``reason`` (a controller that
        raised or returned a malformed command): they count as diverged, with that reason."""
        for i in np.flatnonzero(rows & self.alive).tolist():
            self._reasons[i] = (EndKind.STOPPED, reason)
        self._stop(rows)

    def _stop(self, rows: NDArray[np.bool_], at: int | None = None) -> None:
        newly = rows & self.alive
        self.end[newly] = self.k if at is None else at
        self.alive &= ~newly
        self._n_alive = int(self.alive.sum())
        self._alive_ids = np.flatnonzero(self.alive).astype(np.int32)

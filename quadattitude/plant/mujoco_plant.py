"""The plant: the only code that touches MuJoCo state during an episode.

:class:`BatchPlant` holds B vehicles of ``models/quadrotor.xml`` on one
``mujoco.batch.Batch`` (bit-identical to a loop of ``mj_step``). One control period is

1. :meth:`~BatchPlant.sense`: read the true state ``(R, Omega)(t_k)`` and the measured one the
   controller sees (identical today: perfect sensors), and stop rows whose state diverged;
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

import functools
from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model import CONTROL_DT, load_model
from . import _kernels
from .params import PlantParams

__all__ = ["BatchPlant", "NOT_ENDED"]

#: ``end[b]`` of a row that is still running.
NOT_ENDED: int = np.iinfo(np.int64).max

_WARNING_NAMES = [name for name, w in sorted(mujoco.mjtWarning.__members__.items(), key=lambda kv: int(kv[1])) if name != "mjNWARNING"]
_CODE_TEXT = {
    _kernels.NONFINITE_STATE: "non-finite state",
    _kernels.NONFINITE_TORQUE: "non-finite torque",
}


@functools.lru_cache(maxsize=1)
def _base_model() -> mujoco.MjModel:
    return load_model()


class BatchPlant:
    """B quadrotors of eq. (1) on one MuJoCo batch, one ``mj_step`` per control period.

    Parameters
    ----------
    params
        One :class:`PlantParams` per vehicle (a single one means a batch of one).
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
        (B,) the last valid sample of each row, :data:`NOT_ENDED` while it runs.
    alive
        (B,) rows still stepping.
    """

    def __init__(self, params: PlantParams | Sequence[PlantParams], *, control_dt: float = CONTROL_DT, nthread: int = 1) -> None:
        plist = [params] if isinstance(params, PlantParams) else list(params)
        if not plist or not all(isinstance(p, PlantParams) for p in plist):
            raise ValueError("BatchPlant needs one PlantParams per vehicle")
        self.params: tuple[PlantParams, ...] = tuple(plist)
        self.batch_size = B = len(plist)
        model = _base_model()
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
        self._warning = sim.warning  # (B, mjNWARNING, 2): lastinfo, number (live view)
        # MuJoCo's actuator rule for a motor: ctrl clamped to ctrlrange when ctrllimited
        limited = model.actuator_ctrllimited.astype(bool)
        self._lo = np.where(limited, model.actuator_ctrlrange[:, 0], -np.inf)
        self._hi = np.where(limited, model.actuator_ctrlrange[:, 1], np.inf)
        self.R = np.empty((B, 3, 3))
        self.omega_body = np.empty((B, 3))
        self._applied = np.empty((B, 3))
        self._prev_qpos = np.empty_like(self._qpos)
        self._prev_qvel = np.empty_like(self._qvel)
        self._rose = np.zeros(self._warning.shape[:2], dtype=bool)
        self._code = np.zeros(B, dtype=np.int8)
        self._reasons: dict[int, str] = {}
        self.reset(np.tile([1.0, 0.0, 0.0, 0.0], (B, 1)), np.zeros((B, 3)))

    # -- episode ---------------------------------------------------------------------------

    def reset(self, quat_wxyz: ArrayLike, omega_body: ArrayLike) -> None:
        """Start every row at ``quat_wxyz`` (B, 4), body to world, and ``omega_body`` (B, 3) rad/s.

        Inputs are trusted (validate at the caller); the step count restarts at 0.
        """
        self._sim.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[:] = quat_wxyz
        self._qvel[:] = omega_body
        self._ctrl[:] = 0.0
        self.k = 0
        self.end = np.full(self.batch_size, NOT_ENDED, dtype=np.int64)
        self.alive = np.ones(self.batch_size, dtype=bool)
        self._n_alive = self.batch_size
        self._alive_ids: NDArray[np.int32] | None = None  # None: all rows
        self._code[:] = _kernels.OK
        self._reasons = {}
        self._warn_seen = np.ascontiguousarray(self._warning[:, :, 1])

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

    def reason(self, b: int) -> str:
        """Why row b stopped ('' while it runs)."""
        if self.end[b] == NOT_ENDED:
            return ""
        if b in self._reasons:
            return self._reasons[b]
        code = int(self._code[b])
        if code == _kernels.RATE_BOUND:
            return f"|Omega| > {self._bound[b]:g} rad/s"
        return _CODE_TEXT.get(code, "diverged")

    # -- one control period ----------------------------------------------------------------

    def sense(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Read the state at t_k; return what the controller measures, (R (B,3,3), omega_body (B,3)).

        The true state is in :attr:`R` and :attr:`omega_body`; sensors are perfect, so the
        measured arrays are those (do not modify them). Rows whose state is non-finite or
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
        if nbad:
            bad = self._code != _kernels.OK
            rejected = bad & self.alive & (self._code == _kernels.MUJOCO_WARNING)
            for i in np.flatnonzero(rejected).tolist():
                self._reasons[i] = "MuJoCo warning " + ", ".join(_WARNING_NAMES[w] for w in np.flatnonzero(self._rose[i]))
            # a rejected step ends the row at the sample before it (its state is restored)
            self._stop(rejected, at=self.k - 1)
            self._stop(bad)
        return self.R, self.omega_body

    def actuate(self, torque_cmd: NDArray[np.float64]) -> NDArray[np.float64]:
        """Command the body torques ``torque_cmd`` (B, 3) in N m; return what is applied.

        The returned array (B, 3) is the torque the actuators exert over this period, by
        MuJoCo's rule (clamped to ``ctrlrange`` when the MJCF limits it); it is the plant's
        buffer, valid until the next call. A row with a non-finite applied torque stops
        here (MuJoCo would zero it and warn).
        """
        if _kernels.actuate(torque_cmd, self._ctrl, self._applied, self._lo, self._hi, self.alive, self._code):
            self._stop(self._code != _kernels.OK)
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
                self._reasons[i] = f"MuJoCo error: {self._sim.error(i).strip()}"
                mask[i] = True
            self._stop(mask)
        # warnings (MuJoCo replaced a state or a control) are read by the next sense()
        self.k += 1

    # -- internals -------------------------------------------------------------------------

    def _stop(self, rows: NDArray[np.bool_], at: int | None = None) -> None:
        newly = rows & self.alive
        self.end[newly] = self.k if at is None else at
        self.alive &= ~newly
        self._n_alive = int(self.alive.sum())
        self._alive_ids = np.flatnonzero(self.alive).astype(np.int32)

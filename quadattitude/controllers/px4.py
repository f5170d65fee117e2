"""``px4``: the cascade most flying multicopters run, after PX4's attitude and rate controllers.

**Attitude loop** (PX4 ``AttitudeControl::update``, the classic form without the reference
model): with the setpoint q_d = identity and the attitude q (body to world, wxyz),

* the reduced setpoint ``q_red = shortest_arc(e_z, e_z_d) * q`` (tilt first; ``e_z`` the body
  z axis in the world frame, ``e_z_d = (0, 0, 1)``; ``q_red = q_d`` in the 180 deg corner case);
* the yaw mix ``q_mix = canonical(q_red^-1 q_d)``, ``q_d' = q_red * (cos(w acos q_mix,w), 0, 0,
  sin(w asin q_mix,z))`` with the yaw weight w = ``MC_YAW_WEIGHT`` = 0.4;
* the error ``eq = 2 imag(canonical(q^-1 q_d'))`` and the rate setpoint ``Omega_sp = eq * (P,
  P, P_yaw / w)``, constrained to the rate limits (``MC_ROLLRATE_MAX`` = ``MC_PITCHRATE_MAX``
  = 220 deg/s, ``MC_YAWRATE_MAX`` = 200 deg/s).

**Rate loop** (PX4 ``RateControl::update``) on the gyro low-passed at ``IMU_GYRO_CUTOFF`` = 40
Hz (PX4's second-order Butterworth ``LowPassFilter2p``), derivative on the measurement:

    U = K_P (Omega_sp - Omega_f) + U_I - K_D alpha_f,

``alpha_f`` the finite difference of Omega_f low-passed at ``IMU_DGYRO_CUTOFF`` = 20 Hz (a
first-order ``AlphaFilter``); U limited to the vehicle's authority per axis. The integrator
``U_I += i_factor K_I e dt``, ``i_factor = max(0, 1 - (e / 400 deg/s)^2)``, clamped to
``MC_*R_INT_LIM`` = 0.3 of the normalised torque, and an axis's error counts only with the
sign that unsaturates it while the vehicle's allocation cuts that axis (PX4's
``_control_allocator_saturation_positive/negative``). PX4's 2 Hz yaw-torque low-pass
(``MC_YAW_TQ_CUTOFF``) is left out.

**Defaults derived from PX4's published defaults** (``mc_att_control_params.c``,
``mc_rate_control_params.c``; the x500 SITL airframe ``4001_gz_x500`` overrides none): attitude
P 6.5 / 6.5 / 2.8 1/s; rate P 0.15 / 0.15 / 0.2, I 0.2 / 0.2 / 0.1, D 0.003 / 0.003 / 0, in
PX4's normalised torque. PX4's allocator (``ControlAllocationPseudoInverse::
updateControlAllocationMatrixScale``) scales a quad X so that one unit of roll or pitch moves
each rotor by 1/sqrt(2) of its thrust range and one unit of yaw by all of it: with the x500's
rotors (0.175 m, T_max = 8.55 N, moment constant 0.016 m) one unit is 2 sqrt(2) 0.175 x 8.55 =
4.232 N m about roll and pitch and 4 x 0.016 x 8.55 = 0.547 N m about yaw. PX4's gains are
tuned for the x500 (``x500_base/model.sdf``: I = 0.0217, 0.0217, 0.040 kg m^2); this vehicle
has the paper's inertia (0.082, 0.0845, 0.1377), so the physical gains are scaled by I_paper /
I_x500 (3.78, 3.90, 3.44), which keeps the x500's loop bandwidths:

    K_P = (2.402, 2.476, 0.377) N m s/rad,  K_I = (3.203, 3.301, 0.188) N m/rad,
    K_D = (0.0481, 0.0495, 0) N m s^2/rad,  |U_I| <= 0.3 x (4.232, 4.232, 0.547) = (1.27, 1.27, 0.164) N m.

The tunable options scale these as PX4's own ``MC_*RATE_K`` do (``rate_k`` on roll and pitch's
K_P, K_I, K_D, ``yaw_rate_k`` on yaw's, which PX4 also tunes apart: at the defaults yaw's rate
loop closes at K_P / I = 2.7 rad/s, below its attitude P of 2.8 1/s) and set the attitude P
of roll and pitch (``att_p``; yaw keeps PX4's ratio 2.8 / 6.5) and the integrator (``rate_i_k``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT, PAPER_INERTIA
from ..so3 import matrix_to_quat_wxyz
from .base import Option, as_batch
from .registry import register

__all__ = ["PX4", "PX4_RATE_P", "PX4_RATE_I", "PX4_RATE_D", "PX4_INT_LIMIT_NM", "TORQUE_PER_UNIT_NM", "X500_INERTIA"]

#: PX4 defaults, normalised torque per rad/s (MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P) and
#: per rad (..._I) and per rad/s^2 (..._D); attitude P in 1/s; rate limits in deg/s.
_RATE_P_NORM = np.array([0.15, 0.15, 0.2])
_RATE_I_NORM = np.array([0.2, 0.2, 0.1])
_RATE_D_NORM = np.array([0.003, 0.003, 0.0])
_INT_LIM_NORM = 0.3
ATT_P_DEFAULT: float = 6.5
YAW_P_DEFAULT: float = 2.8
YAW_WEIGHT: float = 0.4
RATE_MAX_DEG_S = np.array([220.0, 220.0, 200.0])
#: x500 rotors (PX4 Gazebo x500: 0.175 m arms, 8.55 N, moment constant 0.016 m): N m per unit
#: of PX4's normalised roll, pitch, yaw torque.
TORQUE_PER_UNIT_NM = np.array([2.0 * math.sqrt(2.0) * 0.175 * 8.55, 2.0 * math.sqrt(2.0) * 0.175 * 8.55, 4.0 * 0.016 * 8.55])
#: The x500's principal moments (PX4-gazebo-models x500_base/model.sdf), kg m^2.
X500_INERTIA = np.array([0.0216667, 0.0216667, 0.04])
_SCALE = np.asarray(PAPER_INERTIA, dtype=float) / X500_INERTIA
#: The physical gains at this vehicle's inertia (module docstring).
PX4_RATE_P = _RATE_P_NORM * TORQUE_PER_UNIT_NM * _SCALE
PX4_RATE_I = _RATE_I_NORM * TORQUE_PER_UNIT_NM * _SCALE
PX4_RATE_D = _RATE_D_NORM * TORQUE_PER_UNIT_NM * _SCALE
PX4_INT_LIMIT_NM = _INT_LIM_NORM * TORQUE_PER_UNIT_NM
GYRO_CUTOFF_HZ: float = 40.0
DGYRO_CUTOFF_HZ: float = 20.0
_I_FACTOR_RATE = math.radians(400.0)


def _qmul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton products a * b of (B, 4) wxyz quaternions."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=1)


def _inv(q: NDArray[np.float64]) -> NDArray[np.float64]:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _canonical(q: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.where(q[:, :1] < 0.0, -q, q)


def _shortest_arc(src: NDArray[np.float64], dst: NDArray[np.float64]) -> NDArray[np.float64]:
    """PX4's ``Quaternion(src, dst)``: the shortest rotation taking src to dst, (B, 4)."""
    cr = np.cross(src, dst)
    dt = np.sum(src * dst, axis=1)
    w = dt + np.sqrt(np.sum(src * src, axis=1) * np.sum(dst * dst, axis=1))
    q = np.column_stack([w, cr])
    corner = (np.linalg.norm(cr, axis=1) < 1e-5) & (dt < 0.0)
    for b in np.flatnonzero(corner):  # opposite vectors: half a turn about an axis normal to src
        a = np.abs(src[b])
        if a[0] < a[1]:
            axis = np.eye(3)[0 if a[0] < a[2] else 2]
        else:
            axis = np.eye(3)[1 if a[1] < a[2] else 2]
        q[b] = np.concatenate([[0.0], np.cross(src[b], axis)])
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def attitude_rate_setpoint(R: NDArray[np.float64], att_p: float, yaw_p: float = YAW_P_DEFAULT, yaw_weight: float = YAW_WEIGHT,
                           rate_max_rad_s: NDArray[np.float64] = np.radians(RATE_MAX_DEG_S)) -> NDArray[np.float64]:
    """PX4's attitude law toward the identity: the rate setpoint (B, 3), rad/s (module docstring)."""
    q = matrix_to_quat_wxyz(R).reshape(-1, 4)
    B = len(q)
    qd = np.tile([1.0, 0.0, 0.0, 0.0], (B, 1))
    e_z = R[:, :, 2]
    e_z_d = np.tile([0.0, 0.0, 1.0], (B, 1))
    q_red = _shortest_arc(e_z, e_z_d)
    corner = (np.abs(q_red[:, 1]) > 1.0 - 1e-5) | (np.abs(q_red[:, 2]) > 1.0 - 1e-5)
    q_red = np.where(corner[:, None], qd, _qmul(q_red, q))
    q_mix = _canonical(_qmul(_inv(q_red), qd))
    mw = np.clip(q_mix[:, 0], -1.0, 1.0)
    mz = np.clip(q_mix[:, 3], -1.0, 1.0)
    yaw = np.column_stack([np.cos(yaw_weight * np.arccos(mw)), np.zeros(B), np.zeros(B), np.sin(yaw_weight * np.arcsin(mz))])
    qd = _qmul(q_red, yaw)
    eq = 2.0 * _canonical(_qmul(_inv(q), qd))[:, 1:]
    gain = np.array([att_p, att_p, yaw_p / yaw_weight if yaw_weight > 1e-4 else yaw_p])
    return np.clip(eq * gain, -rate_max_rad_s, rate_max_rad_s)


def _butterworth2(cutoff_hz: float, sample_hz: float) -> tuple[float, float, float, float, float]:
    """PX4's ``LowPassFilter2p`` coefficients (b0, b1, b2, a1, a2)."""
    fr = sample_hz / cutoff_hz
    ohm = math.tan(math.pi / fr)
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    return b0, 2.0 * b0, b0, 2.0 * (ohm * ohm - 1.0) / c, (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c


class PX4:
    """PX4's multicopter attitude (P on the quaternion error) and rate (PID) cascade.

    Parameters
    ----------
    att_p
        Attitude P of roll and pitch, 1/s (MC_ROLL_P = MC_PITCH_P = 6.5); yaw's is
        ``att_p x 2.8 / 6.5``.
    rate_k, yaw_rate_k
        Multipliers of the roll-pitch and the yaw rate loop's K_P, K_I and K_D (PX4's
        MC_ROLLRATE_K = MC_PITCHRATE_K and MC_YAWRATE_K; 1: the defaults of the module docstring).
    rate_i_k
        Further multiplier of K_I.
    control_dt
        Control period, s (the filters' and the integrator's step).
    actuator_limits
        The vehicle's declared limits: the torque is limited to the authority per axis, and
        the integrator's anti-windup reads the allocation's cuts.
    """

    def __init__(self, att_p: float = ATT_P_DEFAULT, rate_k: float = 1.0, rate_i_k: float = 1.0,
                 control_dt: float = CONTROL_DT, actuator_limits: object = None, yaw_rate_k: float = 1.0) -> None:
        from ..plant.limits import UNLIMITED

        self.att_p = _validate.gain(att_p, "att_p")
        self.rate_k = _validate.gain(rate_k, "rate_k")
        self.yaw_rate_k = _validate.gain(yaw_rate_k, "yaw_rate_k")
        self.rate_i_k = _validate.gain(rate_i_k, "rate_i_k")
        self.control_dt = _validate.control_period(control_dt)
        self.limits = actuator_limits or UNLIMITED
        k = np.array([self.rate_k, self.rate_k, self.yaw_rate_k])  # MC_ROLLRATE_K = MC_PITCHRATE_K, MC_YAWRATE_K
        self.k_p = k * PX4_RATE_P
        self.k_i = k * self.rate_i_k * PX4_RATE_I
        self.k_d = k * PX4_RATE_D
        self.authority = np.array(self.limits.authority_Nm)  # type: ignore[attr-defined]
        self._lpf = _butterworth2(GYRO_CUTOFF_HZ, 1.0 / self.control_dt)
        self._alpha = self.control_dt / (self.control_dt + 1.0 / (2.0 * math.pi * DGYRO_CUTOFF_HZ))
        self.reset()

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Zero the integrator and restart the filters at the next sample (PX4 resets them when armed)."""
        self._int: NDArray[np.float64] | None = None

    def _start(self, w: NDArray[np.float64]) -> None:
        b0, b1, b2, _, _ = self._lpf
        B = len(w)
        self._int = np.zeros((B, 3))
        d = w / (b0 + b1 + b2)  # LowPassFilter2p::reset(sample): the output starts at the sample
        self._d1 = d.copy()
        self._d2 = d.copy()
        self._w_prev = w.copy()
        self._accel = np.zeros((B, 3))

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for measured R (B, 3, 3) and omega_body (B, 3) in rad/s."""
        R, w = as_batch(R, omega_body)
        if self._int is None or len(self._int) != len(R):
            self._start(w)
        b0, b1, b2, a1, a2 = self._lpf
        d0 = w - a1 * self._d1 - a2 * self._d2
        w_f = b0 * d0 + b1 * self._d1 + b2 * self._d2
        self._d2, self._d1 = self._d1, d0
        self._accel += self._alpha * ((w_f - self._w_prev) / self.control_dt - self._accel)
        self._w_prev = w_f
        rate_sp = attitude_rate_setpoint(R, self.att_p, YAW_P_DEFAULT * self.att_p / ATT_P_DEFAULT)
        err = rate_sp - w_f
        u = np.clip(self.k_p * err + self._int - self.k_d * self._accel, -self.authority, self.authority)
        # anti-windup: where the allocation cuts an axis, only the error that unsaturates it counts
        cut = u - self.limits.applied(u)  # type: ignore[attr-defined]
        e = np.where(cut > 1e-9, np.minimum(err, 0.0), np.where(cut < -1e-9, np.maximum(err, 0.0), err))
        i_factor = np.maximum(0.0, 1.0 - (e / _I_FACTOR_RATE) ** 2)
        self._int = np.clip(self._int + i_factor * self.k_i * e * self.control_dt, -PX4_INT_LIMIT_NM, PX4_INT_LIMIT_NM)
        return u

    def __repr__(self) -> str:
        return f"PX4(att_p={self.att_p:g}, rate_k={self.rate_k:g}, yaw_rate_k={self.yaw_rate_k:g}, rate_i_k={self.rate_i_k:g})"


register(
    "px4", PX4,
    options=[
        Option("att_p", "float", ATT_P_DEFAULT, low=0.0, low_open=True, high=1e6, tunable=True, search=(0.5, 30.0), log=True,
               doc="attitude P of roll and pitch, 1/s (PX4 MC_ROLL_P = 6.5; yaw keeps MC_YAW_P / MC_ROLL_P = 2.8 / 6.5)"),
        Option("rate_k", "float", 1.0, low=0.0, low_open=True, high=1e6, tunable=True, search=(0.05, 5.0), log=True,
               doc="multiplier of the roll and pitch rate PID's K_P, K_I, K_D (PX4 MC_ROLLRATE_K = MC_PITCHRATE_K; 1: PX4's defaults scaled to this inertia)"),
        Option("yaw_rate_k", "float", 1.0, low=0.0, low_open=True, high=1e6, tunable=True, search=(0.05, 20.0), log=True,
               doc="multiplier of the yaw rate PID's gains (PX4 MC_YAWRATE_K; yaw's rate loop is PX4's slowest: 2.7 rad/s at 1)"),
        Option("rate_i_k", "float", 1.0, low=0.0, low_open=True, high=1e6, tunable=True, search=(0.05, 20.0), log=True,
               doc="further multiplier of the rate integrator's K_I"),
    ],
    compensates_delay=False,
    summary="PX4's cascade: quaternion-error P to a limited rate setpoint, rate PID with integrator limit and D on the measurement; ignores the delay",
)

"""Compiled helpers of the plant: the quaternion -> matrix map, the state check, the recorder.

They run once per control step on the whole batch, so they are fused loops that allocate
nothing. ``quat_to_matrix`` is the arithmetic of :func:`quadattitude.so3.quat_wxyz_to_matrix`
(``tests/test_so3.py`` ties the two); the env and the batched simulator both read the state
through :func:`sense`, so their R is bit for bit the same.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._compiled import use_packaged_cache

use_packaged_cache()  # before the first @njit(cache=True): find the wheel's compiled kernels

#: Reason codes written by the kernels and the plant (``BatchPlant.reason`` turns them into text).
OK = 0
NONFINITE_STATE = 1
RATE_BOUND = 2
NONFINITE_TORQUE = 3
MUJOCO_WARNING = 4
MUJOCO_ERROR = 5


@njit(cache=True, inline="always")
def _quat_row(q, b, out):  # pragma: no cover - compiled
    qw = q[b, 0]
    qx = q[b, 1]
    qy = q[b, 2]
    qz = q[b, 3]
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw /= n
    qx /= n
    qy /= n
    qz /= n
    out[b, 0, 0] = 1.0 - 2.0 * (qy * qy + qz * qz)
    out[b, 0, 1] = 2.0 * (qx * qy - qw * qz)
    out[b, 0, 2] = 2.0 * (qx * qz + qw * qy)
    out[b, 1, 0] = 2.0 * (qx * qy + qw * qz)
    out[b, 1, 1] = 1.0 - 2.0 * (qx * qx + qz * qz)
    out[b, 1, 2] = 2.0 * (qy * qz - qw * qx)
    out[b, 2, 0] = 2.0 * (qx * qz - qw * qy)
    out[b, 2, 1] = 2.0 * (qy * qz + qw * qx)
    out[b, 2, 2] = 1.0 - 2.0 * (qx * qx + qy * qy)


@njit(cache=True)
def quat_to_matrix(quat_wxyz, out):  # pragma: no cover - compiled
    """Rotation matrices out (B,3,3) of unit quaternions quat_wxyz (B,4), normalised first."""
    for b in range(quat_wxyz.shape[0]):
        _quat_row(quat_wxyz, b, out)


@njit(cache=True)
def sense(qpos, qvel, R, omega, alive, bound, code, qpos_prev, qvel_prev, counts, seen, rose):  # pragma: no cover - compiled
    """Read the true state of the live rows and flag the ones that diverged; return how many.

    First, MuJoCo's verdict on the step just taken: a live row whose warning counters
    (``counts``, the batch's (B, mjNWARNING, 2) array of lastinfo, number) rose above
    ``seen`` had its state or control replaced, so it gets back the state of the previous
    call (``qpos_prev``, ``qvel_prev``), code MUJOCO_WARNING and ``rose[b, w]`` per warning.
    Then R (B,3,3) from the quaternions qpos (B,4) and omega (B,3) = qvel; a row whose state
    is non-finite (NONFINITE_STATE) or spins faster than ``bound`` (RATE_BOUND) is flagged.
    The state read is kept in qpos_prev / qvel_prev for the next call.
    """
    nbad = 0
    for b in range(qpos.shape[0]):
        if not alive[b]:
            continue
        rejected = False
        for w in range(counts.shape[1]):
            c = counts[b, w, 1]
            rose[b, w] = c > seen[b, w]
            rejected = rejected or rose[b, w]
            seen[b, w] = c
        if rejected:
            for i in range(4):
                qpos[b, i] = qpos_prev[b, i]
            for i in range(3):
                qvel[b, i] = qvel_prev[b, i]
        else:
            for i in range(4):
                qpos_prev[b, i] = qpos[b, i]
            for i in range(3):
                qvel_prev[b, i] = qvel[b, i]
        _quat_row(qpos, b, R)
        w0 = qvel[b, 0]
        w1 = qvel[b, 1]
        w2 = qvel[b, 2]
        omega[b, 0] = w0
        omega[b, 1] = w1
        omega[b, 2] = w2
        wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        tr = R[b, 0, 0] + R[b, 1, 1] + R[b, 2, 2]
        if rejected:
            code[b] = MUJOCO_WARNING
            nbad += 1
        elif not math.isfinite(tr) or not math.isfinite(wn):
            code[b] = NONFINITE_STATE
            nbad += 1
        elif not wn <= bound:
            code[b] = RATE_BOUND
            nbad += 1
    return nbad


@njit(cache=True)
def actuate(u_cmd, ctrl, applied, lo, hi, alive, code, saturated):  # pragma: no cover - compiled
    """ctrl = applied = u_cmd clamped to [lo, hi] per actuator (MuJoCo's ctrlrange rule).

    Live rows whose applied torque is not finite are flagged NONFINITE_TORQUE; returns how
    many. ``saturated[b]`` counts the calls in which any actuator of live row b was clamped.
    Unlimited actuators have lo = -inf, hi = inf.
    """
    nbad = 0
    for b in range(u_cmd.shape[0]):
        finite = True
        clamped = False
        for i in range(u_cmd.shape[1]):
            u = u_cmd[b, i]
            if u < lo[i]:
                u = lo[i]
                clamped = True
            elif u > hi[i]:
                u = hi[i]
                clamped = True
            ctrl[b, i] = u
            applied[b, i] = u
            finite = finite and math.isfinite(u)
        if alive[b] and clamped:
            saturated[b] += 1
        if alive[b] and not finite:
            code[b] = NONFINITE_TORQUE
            nbad += 1
    return nbad


@njit(cache=True, inline="always")
def _largest_scale(a, b, n, t_max):  # pragma: no cover - compiled
    """The largest beta in [0, 1] for which the zero-collective thrusts ``a + beta b`` (4,)
    can be shifted along the null direction ``n`` (> 0) into ``[0, t_max]``; -1 when even
    beta = 0 cannot. Feasible iff ``(a_j + beta b_j) / n_j - (a_i + beta b_i) / n_i <=
    t_max / n_j`` for every pair (i, j): linear in beta, so the bound is exact."""
    beta = 1.0
    for i in range(4):
        for j in range(4):
            const = a[j] / n[j] - a[i] / n[i]
            slope = b[j] / n[j] - b[i] / n[i]
            room = t_max / n[j] - const
            if room < -1e-12:
                return -1.0
            if slope > 0.0 and slope * beta > room:
                beta = max(room, 0.0) / slope
    return beta


@njit(cache=True)
def allocate(u_cmd, M, n, s_hover, t_max, thrust, alive, saturated):  # pragma: no cover - compiled
    """Rotor thrusts (B, 4) for body torques u_cmd (B, 3): exact sequential desaturation.

    ``M`` (4, 3) maps a torque to zero-collective thrusts, ``n`` (4,) > 0 is the thrust
    direction that adds collective and no torque, ``s_hover`` the multiple of ``n`` that
    gives the hover collective, ``t_max`` each rotor's thrust limit. Priorities, each
    reached exactly: (1) the collective is free (the attitude joint holds the airframe), so
    it moves off hover before any torque is lost; (2) yaw is given up first: the largest
    fraction of the commanded yaw that fits beside the full roll and pitch; (3) if roll and
    pitch alone do not fit, they are scaled together (their direction kept, so no
    uncommanded axis) to the largest fraction that fits, with what yaw then still fits.
    ``saturated[b]`` counts the calls in which a live row's torque had to be reduced.
    """
    a = np.empty(4)
    b = np.empty(4)
    z = np.zeros(4)
    for r in range(u_cmd.shape[0]):
        tx = u_cmd[r, 0]
        ty = u_cmd[r, 1]
        tz = u_cmd[r, 2]
        if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz)):
            for i in range(4):
                thrust[r, i] = tx + ty + tz  # non-finite: the plant's check stops the row
            continue
        for i in range(4):
            a[i] = M[i, 0] * tx + M[i, 1] * ty
            b[i] = M[i, 2] * tz
        beta = _largest_scale(a, b, n, t_max)
        reduced = False
        if beta < 0.0:  # roll and pitch alone do not fit: scale them, then what yaw fits
            alpha = _largest_scale(z, a, n, t_max)
            for i in range(4):
                a[i] *= alpha
            beta = _largest_scale(a, b, n, t_max)
            if beta < 0.0:
                beta = 0.0
            reduced = True
        if beta < 1.0:
            reduced = True
        lo = -1e300
        hi = 1e300
        for i in range(4):
            t0 = a[i] + beta * b[i]
            lo = max(lo, -t0 / n[i])
            hi = min(hi, (t_max - t0) / n[i])
        s = min(max(s_hover, lo), hi)
        for i in range(4):
            t = a[i] + beta * b[i] + s * n[i]
            thrust[r, i] = min(max(t, 0.0), t_max)  # rounding only: the shift put it inside
        if alive[r] and reduced:
            saturated[r] += 1


@njit(cache=True)
def record(k, R, omega, u_cmd, u_app, end, angle, rate, tnorm, R_rec, w_rec, cmd_rec, app_rec):  # pragma: no cover - compiled
    """Record sample k of the rows still running at k (``end[b] >= k``).

    Series: error angle arccos((tr R - 1) / 2), |Omega|, |U_applied|. Full records are
    written when R_rec has k's slot (pass (B, 0, 3, 3)-shaped arrays to skip them).
    """
    full = R_rec.shape[1] > k
    for b in range(R.shape[0]):
        if end[b] < k:
            continue
        tr = R[b, 0, 0] + R[b, 1, 1] + R[b, 2, 2]
        c = 0.5 * (tr - 1.0)
        if c > 1.0:
            c = 1.0
        elif c < -1.0:
            c = -1.0
        angle[b, k] = math.acos(c)
        rate[b, k] = math.sqrt(omega[b, 0] ** 2 + omega[b, 1] ** 2 + omega[b, 2] ** 2)
        tnorm[b, k] = math.sqrt(u_app[b, 0] ** 2 + u_app[b, 1] ** 2 + u_app[b, 2] ** 2)
        if full:
            for i in range(3):
                w_rec[b, k, i] = omega[b, i]
                cmd_rec[b, k, i] = u_cmd[b, i]
                app_rec[b, k, i] = u_app[b, i]
                for j in range(3):
                    R_rec[b, k, i, j] = R[b, i, j]


@njit(cache=True)
def env_readout(R_meas, w_meas, R, w, u_app, high, torque_cap, rate_cap, rate_weight, torque_weight, rows, obs, out, total):  # pragma: no cover - compiled
    """The Gymnasium envs' per-step readout and reward of every row b with ``rows[b]`` in one
    call (numpy's calls on small arrays cost more than their arithmetic; the single env is a
    batch of one, the vector env a batch of its sub-envs, so both read out and reward alike).

    ``obs[b]`` (B, 12): the measured R (row-major) and Omega, an entry outside
    ``[-high, high]`` clipped into it (NaN to 0, as ``np.nan_to_num`` then ``np.clip``).
    ``out[b]`` (B, 6): tr R of the true state (the diagonal summed in order, as ``np.trace``),
    |Omega|, |min(|u|, cap)| for the applied torque ``u_app[b]`` (a non-finite entry counted
    as the cap), then the reward's terms ``w r^2`` (r = min(|Omega|, rate_cap), rate_cap for a
    non-finite rate) and ``c t^2`` (t = min(|u|, torque_cap)) and the reward
    ``-(min(Psi, 2) + w r^2 + c t^2)`` with ``Psi = (3 - tr R) / 2`` (the env's doc), which is
    also added to ``total[b]``. A NaN Psi stays NaN. Rows with ``rows[b]`` False are left as
    they are.
    """
    for b in range(obs.shape[0]):
        if not rows[b]:
            continue
        for i in range(3):
            for j in range(3):
                obs[b, 3 * i + j] = R_meas[b, i, j]
            obs[b, 9 + i] = w_meas[b, i]
        for i in range(12):
            x = obs[b, i]
            h = high[i]
            if not abs(x) <= h:  # also a NaN
                if x != x:
                    x = 0.0
                obs[b, i] = min(max(x, -h), h)
        tr = R[b, 0, 0] + R[b, 1, 1] + R[b, 2, 2]
        rate = math.sqrt(w[b, 0] * w[b, 0] + w[b, 1] * w[b, 1] + w[b, 2] * w[b, 2])
        s = 0.0
        for i in range(3):
            u = u_app[b, i]
            a = min(abs(u), torque_cap) if math.isfinite(u) else torque_cap
            s += a * a
        tnorm = math.sqrt(s)
        r = (rate_cap if rate_cap < rate else rate) if math.isfinite(rate) else rate_cap
        cost_rate = rate_weight * r * r
        t = torque_cap if torque_cap < tnorm else tnorm
        cost_torque = torque_weight * (t * t)
        psi = 0.5 * (3.0 - tr)
        p = 2.0 if 2.0 < psi else psi  # Python's min(psi, 2.0): a NaN stays NaN
        reward = -(p + cost_rate + cost_torque)
        out[b, 0] = tr
        out[b, 1] = rate
        out[b, 2] = tnorm
        out[b, 3] = cost_rate
        out[b, 4] = cost_torque
        out[b, 5] = reward
        total[b] += reward


def warm_up() -> None:
    """Compile (or load from cache) every plant kernel once."""
    q = np.array([[1.0, 0.0, 0.0, 0.0]])
    w = np.zeros((1, 3))
    R = np.empty((1, 3, 3))
    alive = np.ones(1, dtype=np.bool_)
    code = np.zeros(1, dtype=np.int8)
    quat_to_matrix(q, R)
    counts = np.zeros((1, 2, 2), dtype=np.int32)
    # MuJoCo's bound qpos/qvel/ctrl are contiguous for some models and strided views for
    # others: compile both layouts, so that a run never compiles what the wheel lacks
    q_view, w_view = np.zeros((1, 8))[:, ::2], np.zeros((1, 6))[:, ::2]
    q_view[:, 0] = 1.0
    for qpos, qvel in ((q, w), (q_view, w_view)):
        sense(qpos, qvel, R, w.copy(), alive, 1.0, code, q.copy(), w.copy(), counts, np.zeros((1, 2), dtype=np.int32), np.zeros((1, 2), dtype=np.bool_))
    inf = np.full(3, np.inf)
    for ctrl in (w.copy(), w_view):
        actuate(w, ctrl, w.copy(), -inf, inf, alive, code, np.zeros(1, dtype=np.int64))
    allocate(w, np.zeros((4, 3)), np.ones(4), 1.0, 2.0, np.empty((1, 4)), alive, np.zeros(1, dtype=np.int64))
    end = np.zeros(1, dtype=np.int64)
    s = np.empty((1, 1))
    record(0, R, w, w, w, end, s, s.copy(), s.copy(), np.empty((1, 1, 3, 3)), np.empty((1, 1, 3)), np.empty((1, 1, 3)), np.empty((1, 1, 3)))
    env_readout(R, w, R, w, np.zeros((1, 3)), np.ones(12), 1.0, 1.0, 0.1, 0.1, alive, np.empty((1, 12)), np.empty((1, 6)), np.zeros(1))

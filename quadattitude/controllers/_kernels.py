"""Compiled kernels of the controllers: the feedback law kappa and the predictor's horizon.

All kernels loop over a batch (leading dimension); the horizon loop allocates nothing
(a block's lane states live in small arrays allocated once per call). The horizon integrator is the one MuJoCo 4's RK4
applies to the plant (``mj_RungeKutta``; changelog commit 9a7f240f0): classical RK4 on
Euler's equation ``I_hat Omega' = -Omega x I_hat Omega + u`` (eq. 10) with u held over each
control period, and the Runge-Kutta-Munthe-Kaas (RKMK4) update of the attitude,
``q <- q * exp(theta)`` with ``theta = h sum_i b_i k_i`` and the stage directions
``k_i = dexp^-1_{-theta_i}(Omega_i)`` (exact inverse of the right-trivialised
differential of exp). An exact model therefore predicts the plant's state to rounding.
"""


from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._compiled import use_packaged_cache

use_packaged_cache()  # before the first @njit(cache=True): find the wheel's compiled kernels

from ._lie_kernels import _CONTRACT, _SERIES_MAX, _quat_step, _rk4_rates, _rkmk_theta  # noqa: E402

_MODE_FULL = 0  # predict R and Omega (the "predictor")
_MODE_OMEGA = 1  # kappa on (measured R, predicted Omega) ("predictor-omega")


@njit(cache=True)
def _lee_law(R, w0, w1, w2, I, k_R, k_O, out, b):  # pragma: no cover - compiled
    """kappa(R, Omega) = -k_R e_R - k_Omega Omega + Omega x I Omega (Proposition 1, eq. 2)."""
    e0 = 0.5 * (R[2, 1] - R[1, 2])
    e1 = 0.5 * (R[0, 2] - R[2, 0])
    e2 = 0.5 * (R[1, 0] - R[0, 1])
    L0 = I[0] * w0
    L1 = I[1] * w1
    L2 = I[2] * w2
    out[b, 0] = -k_R * e0 - k_O * w0 + (w1 * L2 - w2 * L1)
    out[b, 1] = -k_R * e1 - k_O * w1 + (w2 * L0 - w0 * L2)
    out[b, 2] = -k_R * e2 - k_O * w2 + (w0 * L1 - w1 * L0)


@njit(cache=True)
def lee_torque(R, omega, inertia, k_R, k_Omega, out):  # pragma: no cover - compiled
    """Lee's torque for a batch: R (B,3,3), omega (B,3), inertia (3,) -> out (B,3)."""
    for b in range(R.shape[0]):
        _lee_law(R[b], omega[b, 0], omega[b, 1], omega[b, 2], inertia, k_R, k_Omega, out, b)



#: Rows per vector block of the batched predictor (AVX-512 holds 8 doubles).
LANES = 8
@njit(cache=True, fastmath=_CONTRACT)
def _quat_from_matrix(R):  # pragma: no cover - compiled
    # Shepperd's method: the largest candidate first, accurate near 180 degrees
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        return 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    if R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(max(1.0 + R[0, 0] - R[1, 1] - R[2, 2], 0.0))
        return (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    if R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(max(1.0 + R[1, 1] - R[0, 0] - R[2, 2], 0.0))
        return (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    s = 2.0 * math.sqrt(max(1.0 + R[2, 2] - R[0, 0] - R[1, 1], 0.0))
    return (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s


@njit(cache=True, fastmath=_CONTRACT)
def _write_prediction(R, b, full, qw, qx, qy, qz, w0, w1, w2, R_pred, omega_pred):  # pragma: no cover - compiled
    Rp = R_pred[b]
    if full:
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw /= n
        qx /= n
        qy /= n
        qz /= n
        Rp[0, 0] = 1.0 - 2.0 * (qy * qy + qz * qz)
        Rp[0, 1] = 2.0 * (qx * qy - qw * qz)
        Rp[0, 2] = 2.0 * (qx * qz + qw * qy)
        Rp[1, 0] = 2.0 * (qx * qy + qw * qz)
        Rp[1, 1] = 1.0 - 2.0 * (qx * qx + qz * qz)
        Rp[1, 2] = 2.0 * (qy * qz - qw * qx)
        Rp[2, 0] = 2.0 * (qx * qz - qw * qy)
        Rp[2, 1] = 2.0 * (qy * qz + qw * qx)
        Rp[2, 2] = 1.0 - 2.0 * (qx * qx + qy * qy)
    else:
        for i in range(3):
            for k in range(3):
                Rp[i, k] = R[b, i, k]
    omega_pred[b, 0] = w0
    omega_pred[b, 1] = w1
    omega_pred[b, 2] = w2


@njit(cache=True, fastmath=_CONTRACT)
def _predict_row_exact(R, omega, hist, k, N, b, col, inertia, h, R_pred, omega_pred):  # pragma: no cover - compiled
    """Prediction of row b (history column col) over its N commands in flight, with the
    closed forms where the series of :func:`_predict_series` are out of range (|Omega| of
    order 100 rad/s)."""
    I0, I1, I2 = inertia[0], inertia[1], inertia[2]
    J0, J1, J2 = 1.0 / I0, 1.0 / I1, 1.0 / I2
    L = hist.shape[0]
    w0, w1, w2 = omega[b, 0], omega[b, 1], omega[b, 2]
    qw, qx, qy, qz = _quat_from_matrix(R[b])
    for j in range(N):
        slot = (k - N + j) % L
        u0, u1, u2 = hist[slot, 0, col], hist[slot, 1, col], hist[slot, 2, col]
        v0, v1, v2, x0, x1, x2, y0, y1, y2, n0, n1, n2 = _rk4_rates(w0, w1, w2, u0, u1, u2, I0, I1, I2, J0, J1, J2, h)
        p0, p1, p2, _ = _rkmk_theta(w0, w1, w2, v0, v1, v2, x0, x1, x2, y0, y1, y2, h, True)
        qw, qx, qy, qz, _ = _quat_step(qw, qx, qy, qz, p0, p1, p2, True)
        w0, w1, w2 = n0, n1, n2
    _write_prediction(R, b, N > 0, qw, qx, qy, qz, w0, w1, w2, R_pred, omega_pred)


@njit(cache=True, fastmath=_CONTRACT)
def _predict_series(R, omega, hist, k, steps, order, blocks, inertia, h, lanes, R_pred, omega_pred, redo):  # pragma: no cover - compiled
    """Prediction of every row, LANES rows at a time, by the series forms; flags ``redo``.

    History column c holds row ``order[c]``; block i is columns ``blocks[i]:blocks[i+1]``
    (at most ``lanes``; the caller groups equal horizons). A block runs max(N_b) steps; row
    b joins at step max(N_b) - N_b, so it sees exactly its own commands (the history is
    aligned on the controller's step counter k).
    Inactive lanes step with h = 0. Only the Taylor-series forms are used, so
    the lane loop has no branches and LLVM vectorises it; a row whose stages left their
    range (|theta|^2 >= _SERIES_MAX) is flagged for :func:`_predict_row_exact`. The lane
    body is written out flat on purpose: numba's calls (even inlined) returning tuples
    keep LLVM from vectorising it, at a 4x cost. Its arithmetic is that of _rk4_rates,
    _rkmk_theta and _quat_step, operation for operation.
    """
    L = hist.shape[0]
    I0 = inertia[0]
    I1 = inertia[1]
    I2 = inertia[2]
    J0 = 1.0 / I0
    J1 = 1.0 / I1
    J2 = 1.0 / I2
    h_ = h
    hh_ = 0.5 * h
    h6_ = h / 6.0
    c12 = 1.0 / 12.0
    c720 = 1.0 / 720.0
    c30240 = 1.0 / 30240.0
    c1209600 = 1.0 / 1209600.0
    e24 = 1.0 / 24.0
    e720 = 1.0 / 720.0
    e40320 = 1.0 / 40320.0
    s6 = 1.0 / 6.0
    s120 = 1.0 / 120.0
    s5040 = 1.0 / 5040.0
    s362880 = 1.0 / 362880.0
    W0 = np.empty(lanes)
    W1 = np.empty(lanes)
    W2 = np.empty(lanes)
    QW = np.empty(lanes)
    QX = np.empty(lanes)
    QY = np.empty(lanes)
    QZ = np.empty(lanes)
    start = np.empty(lanes, dtype=np.int64)
    big = np.empty(lanes)
    for bi in range(len(blocks) - 1):
        b0 = blocks[bi]  # first history column of the block
        nb = blocks[bi + 1] - b0  # rows in this block
        # a lone row runs alone (scalar); otherwise all lanes run, padding lanes idle.
        # lanes is a runtime value, so that LLVM vectorises the loop rather than unrolls it
        nl = 1 if nb == 1 else lanes
        nblk = 0
        for l in range(nb):
            nblk = max(nblk, steps[order[b0 + l]])
        for l in range(nl):
            big[l] = 0.0
            if l < nb:
                b = order[b0 + l]
                W0[l] = omega[b, 0]
                W1[l] = omega[b, 1]
                W2[l] = omega[b, 2]
                QW[l], QX[l], QY[l], QZ[l] = _quat_from_matrix(R[b])
                start[l] = nblk - steps[b]
            else:
                W0[l] = 0.0
                W1[l] = 0.0
                W2[l] = 0.0
                QW[l], QX[l], QY[l], QZ[l] = 1.0, 0.0, 0.0, 0.0
                start[l] = nblk
        for i in range(nblk):
            U = hist[(k - nblk + i) % L]
            for l in range(nl):
                # an inactive lane steps with h = 0, which leaves its state bit for bit
                # unchanged (w + 0 * ..., q * exp(0)); one select instead of seven keeps
                # the loop vectorised (a select per output costs 4x here)
                act = i >= start[l]
                h = h_ if act else 0.0
                hh = hh_ if act else 0.0
                h6 = h6_ if act else 0.0
                w0 = W0[l]
                w1 = W1[l]
                w2 = W2[l]
                u0 = U[0, b0 + l]
                u1 = U[1, b0 + l]
                u2 = U[2, b0 + l]
                # RK4 on I Omega' = u - Omega x I Omega (_rk4_rates)
                a0 = (u0 - (w1 * (I2 * w2) - w2 * (I1 * w1))) * J0
                a1 = (u1 - (w2 * (I0 * w0) - w0 * (I2 * w2))) * J1
                a2 = (u2 - (w0 * (I1 * w1) - w1 * (I0 * w0))) * J2
                v0 = w0 + hh * a0
                v1 = w1 + hh * a1
                v2 = w2 + hh * a2
                b0_ = (u0 - (v1 * (I2 * v2) - v2 * (I1 * v1))) * J0
                b1 = (u1 - (v2 * (I0 * v0) - v0 * (I2 * v2))) * J1
                b2 = (u2 - (v0 * (I1 * v1) - v1 * (I0 * v0))) * J2
                x0 = w0 + hh * b0_
                x1 = w1 + hh * b1
                x2 = w2 + hh * b2
                c0 = (u0 - (x1 * (I2 * x2) - x2 * (I1 * x1))) * J0
                c1 = (u1 - (x2 * (I0 * x0) - x0 * (I2 * x2))) * J1
                c2 = (u2 - (x0 * (I1 * x1) - x1 * (I0 * x0))) * J2
                y0 = w0 + h * c0
                y1 = w1 + h * c1
                y2 = w2 + h * c2
                d0 = (u0 - (y1 * (I2 * y2) - y2 * (I1 * y1))) * J0
                d1 = (u1 - (y2 * (I0 * y0) - y0 * (I2 * y2))) * J1
                d2 = (u2 - (y0 * (I1 * y1) - y1 * (I0 * y0))) * J2
                # RKMK4 directions k_i = dexp^-1_{-theta_i}(Omega_i) (_rkmk_theta, _dexpinv)
                t0 = hh * w0
                t1 = hh * w1
                t2 = hh * w2
                q2 = t0 * t0 + t1 * t1 + t2 * t2
                m2 = q2
                cc = c12 + q2 * (c720 + q2 * (c30240 + q2 * c1209600))
                p0 = t1 * v2 - t2 * v1
                p1 = t2 * v0 - t0 * v2
                p2 = t0 * v1 - t1 * v0
                k10 = v0 + 0.5 * p0 + cc * (t1 * p2 - t2 * p1)
                k11 = v1 + 0.5 * p1 + cc * (t2 * p0 - t0 * p2)
                k12 = v2 + 0.5 * p2 + cc * (t0 * p1 - t1 * p0)
                t0 = hh * k10
                t1 = hh * k11
                t2 = hh * k12
                q2 = t0 * t0 + t1 * t1 + t2 * t2
                m2 = q2 if q2 > m2 else m2
                cc = c12 + q2 * (c720 + q2 * (c30240 + q2 * c1209600))
                p0 = t1 * x2 - t2 * x1
                p1 = t2 * x0 - t0 * x2
                p2 = t0 * x1 - t1 * x0
                k20 = x0 + 0.5 * p0 + cc * (t1 * p2 - t2 * p1)
                k21 = x1 + 0.5 * p1 + cc * (t2 * p0 - t0 * p2)
                k22 = x2 + 0.5 * p2 + cc * (t0 * p1 - t1 * p0)
                t0 = h * k20
                t1 = h * k21
                t2 = h * k22
                q2 = t0 * t0 + t1 * t1 + t2 * t2
                m2 = q2 if q2 > m2 else m2
                cc = c12 + q2 * (c720 + q2 * (c30240 + q2 * c1209600))
                p0 = t1 * y2 - t2 * y1
                p1 = t2 * y0 - t0 * y2
                p2 = t0 * y1 - t1 * y0
                k30 = y0 + 0.5 * p0 + cc * (t1 * p2 - t2 * p1)
                k31 = y1 + 0.5 * p1 + cc * (t2 * p0 - t0 * p2)
                k32 = y2 + 0.5 * p2 + cc * (t0 * p1 - t1 * p0)
                r0 = h6 * (w0 + 2.0 * k10 + 2.0 * k20 + k30)
                r1 = h6 * (w1 + 2.0 * k11 + 2.0 * k21 + k31)
                r2 = h6 * (w2 + 2.0 * k12 + 2.0 * k22 + k32)
                # q <- q * exp(theta) (_quat_step, _exp_series)
                hs = 0.25 * (r0 * r0 + r1 * r1 + r2 * r2)
                m2 = 4.0 * hs if 4.0 * hs > m2 else m2
                ch = 1.0 - hs * (0.5 - hs * (e24 - hs * (e720 - hs * e40320)))
                sh = 0.5 * (1.0 - hs * (s6 - hs * (s120 - hs * (s5040 - hs * s362880))))
                e1 = sh * r0
                e2 = sh * r1
                e3 = sh * r2
                qw = QW[l]
                qx = QX[l]
                qy = QY[l]
                qz = QZ[l]
                QW[l] = qw * ch - qx * e1 - qy * e2 - qz * e3
                QX[l] = qw * e1 + qx * ch + qy * e3 - qz * e2
                QY[l] = qw * e2 - qx * e3 + qy * ch + qz * e1
                QZ[l] = qw * e3 + qx * e2 - qy * e1 + qz * ch
                big[l] = m2 if m2 > big[l] else big[l]
                W0[l] = w0 + h6 * (a0 + 2.0 * b0_ + 2.0 * c0 + d0)
                W1[l] = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
                W2[l] = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        for l in range(nb):
            b = order[b0 + l]
            redo[b] = big[l] >= _SERIES_MAX
            if not redo[b]:
                _write_prediction(R, b, steps[b] > 0, QW[l], QX[l], QY[l], QZ[l], W0[l], W1[l], W2[l], R_pred, omega_pred)


@njit(cache=True, fastmath=_CONTRACT)
def predictor_step(R, omega, hist, k, steps, order, blocks, inertia, h, k_R, k_Omega, mode, lanes, out, R_pred, omega_pred, redo):  # pragma: no cover - compiled
    """One control step of the predictor for a batch (eq. 10, Proposition 5).

    ``hist`` (L, 3, B + LANES) holds the controller's own commands by the step that issued
    them: slot ``s % L`` has the command of step s, L = max(N_b); column c is row
    ``order[c]``, and ``blocks`` groups columns into vector blocks (see _predict_series). At step k row b's
    commands in flight are those of steps k - N_b ... k - 1. The model is integrated over
    them from the measured (R, omega) to the predicted state at t + D_hat (written to
    ``R_pred``/``omega_pred``); kappa is applied to it (mode 0) or to (measured R,
    predicted Omega) (mode 1); the torque goes to ``out`` and into slot ``k % L``.
    """
    B = R.shape[0]
    L = hist.shape[0]
    if L > 0:
        _predict_series(R, omega, hist, k, steps, order, blocks, inertia, h, lanes, R_pred, omega_pred, redo)
    else:
        redo[:B] = True
    for c in range(B):
        b = order[c]
        if redo[b]:
            _predict_row_exact(R, omega, hist, k, steps[b], b, c, inertia, h, R_pred, omega_pred)
    if mode == _MODE_OMEGA:
        R_pred[:B] = R
    for b in range(B):
        _lee_law(R_pred[b], omega_pred[b, 0], omega_pred[b, 1], omega_pred[b, 2], inertia, k_R, k_Omega, out, b)
    if L > 0:
        s = k % L
        for c in range(B):
            b = order[c]
            hist[s, 0, c] = out[b, 0]
            hist[s, 1, c] = out[b, 1]
            hist[s, 2, c] = out[b, 2]


def warm_up() -> None:
    """Compile (or load from cache) every kernel once, outside any timed region."""
    R = np.eye(3)[None].copy()
    w = np.zeros((1, 3))
    inertia = np.ones(3)
    out = np.zeros((1, 3))
    lee_torque(R, w, inertia, 1.0, 1.0, out)
    steps = np.array([2], dtype=np.int64)
    for mode in (_MODE_FULL, _MODE_OMEGA):
        hist = np.zeros((2, 3, 1 + LANES))
        order = np.zeros(1, dtype=np.int64)
        blocks = np.array([0, 1], dtype=np.int64)
        predictor_step(R, w, hist, 0, steps, order, blocks, inertia, 1e-3, 1.0, 1.0, mode, LANES, out, R.copy(), w.copy(), np.zeros(1, dtype=np.bool_))

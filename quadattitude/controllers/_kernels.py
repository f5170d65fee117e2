"""Compiled kernels of the controllers: the feedback law kappa and the predictor's horizon.

All kernels loop over a batch (leading dimension) and keep each state in scalars, so
the horizon loop allocates nothing. The horizon integrator is the one MuJoCo 4's RK4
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

_MODE_FULL = 0  # predict R and Omega (the "predictor")
_MODE_OMEGA = 1  # predict Omega only; e_R from the measured R ("predictor-omega")


@njit(cache=True, inline="always")
def _rate_dot(w0, w1, w2, u0, u1, u2, I0, I1, I2, J0, J1, J2):  # pragma: no cover - compiled
    # Omega' = I^-1 (u - Omega x I Omega), I diagonal (principal axes), J = 1 / I:
    # a multiply instead of a divide keeps the latency-bound stage chain short
    c0 = w1 * (I2 * w2) - w2 * (I1 * w1)
    c1 = w2 * (I0 * w0) - w0 * (I2 * w2)
    c2 = w0 * (I1 * w1) - w1 * (I0 * w0)
    return (u0 - c0) * J0, (u1 - c1) * J1, (u2 - c2) * J2


@njit(cache=True, inline="always")
def _dexpinv(t0, t1, t2, w0, w1, w2):  # pragma: no cover - compiled
    # dexp^-1_{-theta}(w) = w + theta x w / 2 + c(|theta|) theta x (theta x w),
    # c(n) = (1 - (n/2) cot(n/2)) / n^2; its series is exact to rounding for n^2 < 0.01
    n2 = t0 * t0 + t1 * t1 + t2 * t2
    if n2 < 0.01:
        c = 1.0 / 12.0 + n2 * (1.0 / 720.0 + n2 * (1.0 / 30240.0 + n2 * (1.0 / 1209600.0)))
    else:
        n = math.sqrt(n2)
        c = (1.0 - 0.5 * n / math.tan(0.5 * n)) / n2
    x0 = t1 * w2 - t2 * w1
    x1 = t2 * w0 - t0 * w2
    x2 = t0 * w1 - t1 * w0
    y0 = t1 * x2 - t2 * x1
    y1 = t2 * x0 - t0 * x2
    y2 = t0 * x1 - t1 * x0
    return w0 + 0.5 * x0 + c * y0, w1 + 0.5 * x1 + c * y1, w2 + 0.5 * x2 + c * y2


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


@njit(cache=True)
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


@njit(cache=True)
def predictor_torque(R, omega, hist, head, inertia, h, k_R, k_Omega, mode, out, R_pred, omega_pred):  # pragma: no cover - compiled
    """One control step of the predictor for a batch (eq. 10, Proposition 5).

    From the measured (R, omega) integrate the model over the N = hist.shape[1] commands in
    flight (``hist[b, (head + j) % N]`` is applied j steps from now) to the predicted state
    at t + D_hat, write it to ``R_pred``/``omega_pred``, apply kappa to it (mode 0) or to
    (measured R, predicted Omega) (mode 1), write the torque to ``out`` and record it in
    ``hist[b, head]``, the slot of the command that leaves the horizon now.
    """
    B = R.shape[0]
    N = hist.shape[1]
    I0 = inertia[0]
    I1 = inertia[1]
    I2 = inertia[2]
    J0 = 1.0 / I0
    J1 = 1.0 / I1
    J2 = 1.0 / I2
    hh = 0.5 * h
    h6 = h / 6.0
    for b in range(B):
        w0 = omega[b, 0]
        w1 = omega[b, 1]
        w2 = omega[b, 2]
        if mode == _MODE_FULL:
            qw, qx, qy, qz = _quat_from_matrix(R[b])
        else:
            qw, qx, qy, qz = 1.0, 0.0, 0.0, 0.0
        for j in range(N):
            slot = head + j
            if slot >= N:
                slot -= N
            u0 = hist[b, slot, 0]
            u1 = hist[b, slot, 1]
            u2 = hist[b, slot, 2]
            a0, a1, a2 = _rate_dot(w0, w1, w2, u0, u1, u2, I0, I1, I2, J0, J1, J2)
            v0 = w0 + hh * a0
            v1 = w1 + hh * a1
            v2 = w2 + hh * a2
            b0, b1, b2 = _rate_dot(v0, v1, v2, u0, u1, u2, I0, I1, I2, J0, J1, J2)
            x0 = w0 + hh * b0
            x1 = w1 + hh * b1
            x2 = w2 + hh * b2
            c0, c1, c2 = _rate_dot(x0, x1, x2, u0, u1, u2, I0, I1, I2, J0, J1, J2)
            y0 = w0 + h * c0
            y1 = w1 + h * c1
            y2 = w2 + h * c2
            d0, d1, d2 = _rate_dot(y0, y1, y2, u0, u1, u2, I0, I1, I2, J0, J1, J2)
            if mode == _MODE_FULL:
                # RKMK4 attitude: stage directions k_i at theta_i = h sum_j a_ij k_j
                m0, m1, m2 = _dexpinv(hh * w0, hh * w1, hh * w2, v0, v1, v2)
                n0, n1, n2 = _dexpinv(hh * m0, hh * m1, hh * m2, x0, x1, x2)
                o0, o1, o2 = _dexpinv(h * n0, h * n1, h * n2, y0, y1, y2)
                p0 = h6 * (w0 + 2.0 * m0 + 2.0 * n0 + o0)
                p1 = h6 * (w1 + 2.0 * m1 + 2.0 * n1 + o1)
                p2 = h6 * (w2 + 2.0 * m2 + 2.0 * n2 + o2)
                hs = 0.25 * (p0 * p0 + p1 * p1 + p2 * p2)  # (angle / 2)^2
                if hs < 0.0025:
                    # |angle / 2| < 0.05: Taylor series of cos x and sin(x) / (2x), exact to
                    # rounding (next terms < 1e-19); cheaper than libm on the hot path
                    c = 1.0 - hs * (0.5 - hs * (1.0 / 24.0 - hs * (1.0 / 720.0 - hs * (1.0 / 40320.0))))
                    s = 0.5 * (1.0 - hs * (1.0 / 6.0 - hs * (1.0 / 120.0 - hs * (1.0 / 5040.0 - hs * (1.0 / 362880.0)))))
                else:
                    half = math.sqrt(hs)
                    c = math.cos(half)
                    s = 0.5 * math.sin(half) / half
                r1 = s * p0
                r2 = s * p1
                r3 = s * p2
                nw = qw * c - qx * r1 - qy * r2 - qz * r3
                nx = qw * r1 + qx * c + qy * r3 - qz * r2
                ny = qw * r2 - qx * r3 + qy * c + qz * r1
                nz = qw * r3 + qx * r2 - qy * r1 + qz * c
                qw, qx, qy, qz = nw, nx, ny, nz
            w0 = w0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
            w1 = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            w2 = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        Rp = R_pred[b]
        if mode == _MODE_FULL:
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
        _lee_law(Rp, w0, w1, w2, inertia, k_R, k_Omega, out, b)
        if N > 0:
            hist[b, head, 0] = out[b, 0]
            hist[b, head, 1] = out[b, 1]
            hist[b, head, 2] = out[b, 2]


def warm_up() -> None:
    """Compile (or load from cache) every kernel once, outside any timed region."""
    R = np.eye(3)[None].copy()
    w = np.zeros((1, 3))
    inertia = np.ones(3)
    out = np.zeros((1, 3))
    lee_torque(R, w, inertia, 1.0, 1.0, out)
    for mode in (_MODE_FULL, _MODE_OMEGA):
        predictor_torque(R, w, np.zeros((1, 2, 3)), 0, inertia, 1e-3, 1.0, 1.0, mode, out, R.copy(), w.copy())


@njit(cache=True)
def quat_to_matrix(quat_wxyz, out):  # pragma: no cover - compiled
    """Rotation matrices out (B,3,3) of unit quaternions quat_wxyz (B,4), normalised first."""
    for b in range(quat_wxyz.shape[0]):
        qw = quat_wxyz[b, 0]
        qx = quat_wxyz[b, 1]
        qy = quat_wxyz[b, 2]
        qz = quat_wxyz[b, 3]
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
def observe(k, R, omega, u_cmd, u_app, alive, bound, angle, rate, tnorm, R_rec, w_rec, cmd_rec, app_rec, bad):  # pragma: no cover - compiled
    """Record sample k of the live rows and flag rows that diverged; return how many.

    Series: error angle arccos((tr R - 1) / 2), |Omega|, |U_applied|. Full records are
    written when R_rec has k's slot (pass (0, 0, 3, 3)-shaped arrays to skip them). A row
    diverges when its state is non-finite or |Omega| > bound.
    """
    full = R_rec.shape[1] > k
    nbad = 0
    for b in range(R.shape[0]):
        bad[b] = False
        if not alive[b]:
            continue
        tr = R[b, 0, 0] + R[b, 1, 1] + R[b, 2, 2]
        c = 0.5 * (tr - 1.0)
        if c > 1.0:
            c = 1.0
        elif c < -1.0:
            c = -1.0
        wn = math.sqrt(omega[b, 0] ** 2 + omega[b, 1] ** 2 + omega[b, 2] ** 2)
        angle[b, k] = math.acos(c)
        rate[b, k] = wn
        tnorm[b, k] = math.sqrt(u_app[b, 0] ** 2 + u_app[b, 1] ** 2 + u_app[b, 2] ** 2)
        if full:
            for i in range(3):
                w_rec[b, k, i] = omega[b, i]
                cmd_rec[b, k, i] = u_cmd[b, i]
                app_rec[b, k, i] = u_app[b, i]
                for j in range(3):
                    R_rec[b, k, i, j] = R[b, i, j]
        if not (wn <= bound and math.isfinite(tr)):  # NaN fails the comparison
            bad[b] = True
            nbad += 1
    return nbad

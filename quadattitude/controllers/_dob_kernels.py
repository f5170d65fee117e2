"""Compiled kernel of the disturbance-observer predictor (``predictor-dob``), per vehicle.

The model is eq. (10) with an additive body torque d and, optionally, MuJoCo's first-order
actuator lag (``dyntype="filter"`` under RK4, as :mod:`quadattitude.controllers._lag_kernels`):

    R' = R hat(Omega),   I Omega' = -Omega x I Omega + a + d,   a' = (u - a) / tau   (a = u without a lag),

integrated by classical RK4 on (Omega, a) with u and d held over each period and the
attitude by RKMK4 (:mod:`quadattitude.controllers._kernels`): with an exact model the one-step
prediction equals the plant's step to rounding.

**Observer.** At each call k, the model steps once from the previous measurement
(Omega_{k-1}, the modelled a_{k-1}) with the input that acted then (the command of step
k - 1 - N, through the declared limits when the controller models them) plus d_hat; the
innovation ``I (Omega_k - Omega_hat_k) / h`` is then exactly ``d - d_hat`` for a constant d
and an exact model, and ``d_hat += g (innovation)`` with ``g = 1 - exp(-lambda h)`` makes the
error decay as ``exp(-lambda t)`` at the samples (a first-order observer of bandwidth lambda
rad/s; ``g = 0``: no observer, d_hat stays 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._compiled import use_packaged_cache

use_packaged_cache()  # before the first @njit(cache=True): find the wheel's compiled kernels

from ._kernels import _lee_law, _quat_from_matrix, _write_prediction
from ._lie_kernels import _CONTRACT, _quat_step, _rate_dot, _rkmk_theta

__all__ = ["dob_predictor_step", "warm_up"]


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _stage(w0, w1, w2, s0, s1, s2, u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2):  # pragma: no cover - compiled
    # (Omega', a') at one RK4 stage: the torque on the body is a + d (lag) or u + d
    if lagged:
        da0, da1, da2 = (u0 - s0) * inv_tau, (u1 - s1) * inv_tau, (u2 - s2) * inv_tau
        t0, t1, t2 = s0 + d0, s1 + d1, s2 + d2
    else:
        da0, da1, da2 = 0.0, 0.0, 0.0
        t0, t1, t2 = u0 + d0, u1 + d1, u2 + d2
    dw0, dw1, dw2 = _rate_dot(w0, w1, w2, t0, t1, t2, I0, I1, I2, J0, J1, J2)
    return dw0, dw1, dw2, da0, da1, da2


@njit(cache=True, fastmath=_CONTRACT)
def dob_predictor_step(R, omega, w_prev, a_prev, d_hat, hist, k, steps, inertia, h, inv_tau, lagged, gain, k_R, k_Omega,
                       out, R_pred, omega_pred):  # pragma: no cover - compiled
    """Observer update, prediction over steps[b] periods with u + d_hat, and the law.

    ``hist`` (B, L, 3) holds, in slot s % L, the modelled actuator input of the command
    issued at step s (the caller writes it after this call); row b's in flight are those of
    steps k - N_b .. k - 1. ``w_prev``, ``a_prev`` (B, 3): the measured rate and the modelled
    actuator torque at t_{k-1}, replaced here by those at t_k. ``d_hat`` (B, 3) is advanced
    by the observer. ``out`` = kappa(R_p, Omega_p) - d_hat (N m).
    """
    I0, I1, I2 = inertia[0], inertia[1], inertia[2]
    J0, J1, J2 = 1.0 / I0, 1.0 / I1, 1.0 / I2
    L = hist.shape[1]
    hh = 0.5 * h
    h6 = h / 6.0
    for b in range(R.shape[0]):
        N = steps[b]
        d0, d1, d2 = d_hat[b, 0], d_hat[b, 1], d_hat[b, 2]
        s0, s1, s2 = a_prev[b, 0], a_prev[b, 1], a_prev[b, 2]
        if k > 0:
            # one model step from t_{k-1} with what acted then: Omega_hat_k and a_k
            slot = (k - 1 - N) % L
            u0, u1, u2 = hist[b, slot, 0], hist[b, slot, 1], hist[b, slot, 2]
            w0, w1, w2 = w_prev[b, 0], w_prev[b, 1], w_prev[b, 2]
            k10, k11, k12, l10, l11, l12 = _stage(w0, w1, w2, s0, s1, s2, u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            k20, k21, k22, l20, l21, l22 = _stage(w0 + hh * k10, w1 + hh * k11, w2 + hh * k12, s0 + hh * l10, s1 + hh * l11, s2 + hh * l12,
                                                  u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            k30, k31, k32, l30, l31, l32 = _stage(w0 + hh * k20, w1 + hh * k21, w2 + hh * k22, s0 + hh * l20, s1 + hh * l21, s2 + hh * l22,
                                                  u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            k40, k41, k42, l40, l41, l42 = _stage(w0 + h * k30, w1 + h * k31, w2 + h * k32, s0 + h * l30, s1 + h * l31, s2 + h * l32,
                                                  u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            e0 = w0 + h6 * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
            e1 = w1 + h6 * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
            e2 = w2 + h6 * (k12 + 2.0 * k22 + 2.0 * k32 + k42)
            s0 = s0 + h6 * (l10 + 2.0 * l20 + 2.0 * l30 + l40)
            s1 = s1 + h6 * (l11 + 2.0 * l21 + 2.0 * l31 + l41)
            s2 = s2 + h6 * (l12 + 2.0 * l22 + 2.0 * l32 + l42)
            if gain > 0.0:
                g = gain / h
                d0 = d0 + g * I0 * (omega[b, 0] - e0)
                d1 = d1 + g * I1 * (omega[b, 1] - e1)
                d2 = d2 + g * I2 * (omega[b, 2] - e2)
                d_hat[b, 0], d_hat[b, 1], d_hat[b, 2] = d0, d1, d2
        a_prev[b, 0], a_prev[b, 1], a_prev[b, 2] = s0, s1, s2
        w0, w1, w2 = omega[b, 0], omega[b, 1], omega[b, 2]
        w_prev[b, 0], w_prev[b, 1], w_prev[b, 2] = w0, w1, w2
        qw, qx, qy, qz = _quat_from_matrix(R[b])
        for j in range(N):
            slot = (k - N + j) % L
            u0, u1, u2 = hist[b, slot, 0], hist[b, slot, 1], hist[b, slot, 2]
            dw0, dw1, dw2, da0, da1, da2 = _stage(w0, w1, w2, s0, s1, s2, u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            v0, v1, v2 = w0 + hh * dw0, w1 + hh * dw1, w2 + hh * dw2
            c0, c1, c2 = s0 + hh * da0, s1 + hh * da1, s2 + hh * da2
            ew0, ew1, ew2, ea0, ea1, ea2 = _stage(v0, v1, v2, c0, c1, c2, u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            x0, x1, x2 = w0 + hh * ew0, w1 + hh * ew1, w2 + hh * ew2
            c0, c1, c2 = s0 + hh * ea0, s1 + hh * ea1, s2 + hh * ea2
            fw0, fw1, fw2, fa0, fa1, fa2 = _stage(x0, x1, x2, c0, c1, c2, u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            y0, y1, y2 = w0 + h * fw0, w1 + h * fw1, w2 + h * fw2
            c0, c1, c2 = s0 + h * fa0, s1 + h * fa1, s2 + h * fa2
            gw0, gw1, gw2, ga0, ga1, ga2 = _stage(y0, y1, y2, c0, c1, c2, u0, u1, u2, d0, d1, d2, lagged, inv_tau, I0, I1, I2, J0, J1, J2)
            p0, p1, p2, _ = _rkmk_theta(w0, w1, w2, v0, v1, v2, x0, x1, x2, y0, y1, y2, h, True)
            qw, qx, qy, qz, _ = _quat_step(qw, qx, qy, qz, p0, p1, p2, True)
            w0 = w0 + h6 * (dw0 + 2.0 * ew0 + 2.0 * fw0 + gw0)
            w1 = w1 + h6 * (dw1 + 2.0 * ew1 + 2.0 * fw1 + gw1)
            w2 = w2 + h6 * (dw2 + 2.0 * ew2 + 2.0 * fw2 + gw2)
            s0 = s0 + h6 * (da0 + 2.0 * ea0 + 2.0 * fa0 + ga0)
            s1 = s1 + h6 * (da1 + 2.0 * ea1 + 2.0 * fa1 + ga1)
            s2 = s2 + h6 * (da2 + 2.0 * ea2 + 2.0 * fa2 + ga2)
        _write_prediction(R, b, N > 0, qw, qx, qy, qz, w0, w1, w2, R_pred, omega_pred)
        _lee_law(R_pred[b], w0, w1, w2, inertia, k_R, k_Omega, out, b)
        out[b, 0] -= d0
        out[b, 1] -= d1
        out[b, 2] -= d2


def warm_up() -> None:
    """Compile (or load from cache) the kernel once."""
    R = np.eye(3)[None].copy()
    w = np.zeros((1, 3))
    for lagged in (False, True):
        dob_predictor_step(R, w, w.copy(), w.copy(), w.copy(), np.zeros((1, 3, 3)), 1, np.array([2], dtype=np.int64), np.ones(3),
                           1e-3, 20.0, lagged, 0.01, 1.0, 1.0, np.zeros((1, 3)), R.copy(), w.copy())

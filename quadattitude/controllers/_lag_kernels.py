"""Compiled kernel of the lag-aware predictor: eq. (10) with a first-order actuator lag.

The model is MuJoCo's own for ``dyntype="filter"`` under RK4: the state (R, Omega, a), the
torque the motors produce a (the actuator state ``act``), and

    R' = R hat(Omega),   I Omega' = -Omega x I Omega + a,   a' = (u - a) / tau,

integrated by classical RK4 on (Omega, a) with u held over each period, and the attitude by
the RKMK4 update of :mod:`quadattitude.controllers._kernels` with the same stage rates. With
tau_model = tau and an exact inertia and delay it predicts the plant's state to rounding.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._compiled import use_packaged_cache

use_packaged_cache()  # before the first @njit(cache=True): find the wheel's compiled kernels

from ._kernels import _lee_law, _quat_from_matrix, _write_prediction
from ._lie_kernels import _CONTRACT, _quat_step, _rate_dot, _rkmk_theta

__all__ = ["predictor_lag_step", "warm_up"]


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _lag_dot(a, u, inv_tau):  # pragma: no cover - compiled
    return (u - a) * inv_tau


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _a_rk4(a, u, inv_tau, h):  # pragma: no cover - compiled
    # RK4 of the decoupled linear a' = (u - a) / tau, stage by stage as in the joint step
    hh = 0.5 * h
    k1 = _lag_dot(a, u, inv_tau)
    k2 = _lag_dot(a + hh * k1, u, inv_tau)
    k3 = _lag_dot(a + hh * k2, u, inv_tau)
    k4 = _lag_dot(a + h * k3, u, inv_tau)
    return a + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True, fastmath=_CONTRACT)
def predictor_lag_step(R, omega, a_hat, hist, k, steps, inertia, h, inv_tau, k_R, k_Omega, out, R_pred, omega_pred):  # pragma: no cover - compiled
    """Torque out (B, 3) = kappa of the state predicted steps[b] periods ahead, then record it.

    ``hist`` (B, L, 3) holds the commands issued at steps s in slot s % L; row b's in-flight
    commands are those of steps k - N_b .. k - 1. ``a_hat`` (B, 3) is the actuator state at
    t_k; it is advanced here by the command applied during step k (the one of step k - N_b,
    or the new one when N_b = 0), so that it is the state at t_{k+1} for the next call.
    """
    I0, I1, I2 = inertia[0], inertia[1], inertia[2]
    J0, J1, J2 = 1.0 / I0, 1.0 / I1, 1.0 / I2
    L = hist.shape[1]
    hh = 0.5 * h
    h6 = h / 6.0
    for b in range(R.shape[0]):
        N = steps[b]
        w0, w1, w2 = omega[b, 0], omega[b, 1], omega[b, 2]
        s0, s1, s2 = a_hat[b, 0], a_hat[b, 1], a_hat[b, 2]
        qw, qx, qy, qz = _quat_from_matrix(R[b])
        for j in range(N):
            slot = (k - N + j) % L
            u0, u1, u2 = hist[b, slot, 0], hist[b, slot, 1], hist[b, slot, 2]
            # stage 1
            da0, da1, da2 = _lag_dot(s0, u0, inv_tau), _lag_dot(s1, u1, inv_tau), _lag_dot(s2, u2, inv_tau)
            dw0, dw1, dw2 = _rate_dot(w0, w1, w2, s0, s1, s2, I0, I1, I2, J0, J1, J2)
            # stage 2
            v0, v1, v2 = w0 + hh * dw0, w1 + hh * dw1, w2 + hh * dw2
            c0, c1, c2 = s0 + hh * da0, s1 + hh * da1, s2 + hh * da2
            ea0, ea1, ea2 = _lag_dot(c0, u0, inv_tau), _lag_dot(c1, u1, inv_tau), _lag_dot(c2, u2, inv_tau)
            ew0, ew1, ew2 = _rate_dot(v0, v1, v2, c0, c1, c2, I0, I1, I2, J0, J1, J2)
            # stage 3
            x0, x1, x2 = w0 + hh * ew0, w1 + hh * ew1, w2 + hh * ew2
            d0, d1, d2 = s0 + hh * ea0, s1 + hh * ea1, s2 + hh * ea2
            fa0, fa1, fa2 = _lag_dot(d0, u0, inv_tau), _lag_dot(d1, u1, inv_tau), _lag_dot(d2, u2, inv_tau)
            fw0, fw1, fw2 = _rate_dot(x0, x1, x2, d0, d1, d2, I0, I1, I2, J0, J1, J2)
            # stage 4
            y0, y1, y2 = w0 + h * fw0, w1 + h * fw1, w2 + h * fw2
            e0, e1, e2 = s0 + h * fa0, s1 + h * fa1, s2 + h * fa2
            ga0, ga1, ga2 = _lag_dot(e0, u0, inv_tau), _lag_dot(e1, u1, inv_tau), _lag_dot(e2, u2, inv_tau)
            gw0, gw1, gw2 = _rate_dot(y0, y1, y2, e0, e1, e2, I0, I1, I2, J0, J1, J2)
            p0, p1, p2, _ = _rkmk_theta(w0, w1, w2, v0, v1, v2, x0, x1, x2, y0, y1, y2, h, True)
            qw, qx, qy, qz, _ = _quat_step(qw, qx, qy, qz, p0, p1, p2, True)
            w0 = w0 + h6 * (dw0 + 2.0 * ew0 + 2.0 * fw0 + gw0)
            w1 = w1 + h6 * (dw1 + 2.0 * ew1 + 2.0 * fw1 + gw1)
            w2 = w2 + h6 * (dw2 + 2.0 * ew2 + 2.0 * fw2 + gw2)
            s0 = s0 + h6 * (da0 + 2.0 * ea0 + 2.0 * fa0 + ga0)
            s1 = s1 + h6 * (da1 + 2.0 * ea1 + 2.0 * fa1 + ga1)
            s2 = s2 + h6 * (da2 + 2.0 * ea2 + 2.0 * fa2 + ga2)
            if j == 0:  # the actuator state at t_{k+1}: what the command of step k - N did
                a_hat[b, 0], a_hat[b, 1], a_hat[b, 2] = s0, s1, s2
        _write_prediction(R, b, N > 0, qw, qx, qy, qz, w0, w1, w2, R_pred, omega_pred)
        _lee_law(R_pred[b], w0, w1, w2, inertia, k_R, k_Omega, out, b)
        hist[b, k % L, 0], hist[b, k % L, 1], hist[b, k % L, 2] = out[b, 0], out[b, 1], out[b, 2]
        if N == 0:
            for i in range(3):
                a_hat[b, i] = _a_rk4(a_hat[b, i], out[b, i], inv_tau, h)


def warm_up() -> None:
    """Compile (or load from cache) the kernel once."""
    R = np.eye(3)[None].copy()
    w = np.zeros((1, 3))
    predictor_lag_step(R, w, w.copy(), np.zeros((1, 3, 3)), 0, np.array([2], dtype=np.int64), np.ones(3), 1e-3, 20.0, 1.0, 1.0,
                       np.zeros((1, 3)), R.copy(), w.copy())

"""The inline pieces of the predictor's horizon integrator (:mod:`quadattitude.controllers._kernels`):
RK4 on Euler's equation and the Runge-Kutta-Munthe-Kaas update of the attitude on the unit
quaternions, with the series forms of dexp^-1 and of the exponential near zero. Every
function is ``inline="always"``: numba copies it into the kernels that call it (here, the
lag's and the observer's), so it is never compiled or cached on its own.
"""

from __future__ import annotations

import math

from numba import njit

from .._compiled import use_packaged_cache

use_packaged_cache()  # before the first @njit(cache=True)

#: Numba's fast-math licence for the predictor's horizon: LLVM may fuse a multiply and an
#: add into one FMA (one rounding instead of two), nothing else; NaN and infinity keep their
#: IEEE meaning, so a diverging state stays detectable. A prediction then differs from the
#: unfused arithmetic by rounding (~1e-16), and a horizon step runs about 1.4x faster for
#: one vehicle and 1.2x per vehicle in a batch of 8 (``benchmarks/perf_sweep.py --against``). Lee's law kappa is not fused:
#: it is cheap, and unfused Lee episodes are the plain IEEE arithmetic of eq. (2).
_CONTRACT = {"contract"}


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _rate_dot(w0, w1, w2, u0, u1, u2, I0, I1, I2, J0, J1, J2):  # pragma: no cover - compiled
    # Omega' = I^-1 (u - Omega x I Omega), I diagonal (principal axes), J = 1 / I:
    # a multiply instead of a divide keeps the latency-bound stage chain short
    c0 = w1 * (I2 * w2) - w2 * (I1 * w1)
    c1 = w2 * (I0 * w0) - w0 * (I2 * w2)
    c2 = w0 * (I1 * w1) - w1 * (I0 * w0)
    return (u0 - c0) * J0, (u1 - c1) * J1, (u2 - c2) * J2


# |theta|^2 below which the dexp^-1 coefficient and the quaternion exponential are taken
# from their Taylor series, which are exact to rounding there (next terms < 1e-19). Every
# stage of a step satisfies it while h |Omega| < 0.1, i.e. |Omega| < 100 rad/s at 1 ms.
_SERIES_MAX = 0.01


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _c_series(n2):  # pragma: no cover - compiled
    # c(n) = (1 - (n/2) cot(n/2)) / n^2 = 1/12 + n^2/720 + n^4/30240 + n^6/1209600 + ...
    return 1.0 / 12.0 + n2 * (1.0 / 720.0 + n2 * (1.0 / 30240.0 + n2 * (1.0 / 1209600.0)))


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _c_exact(n2):  # pragma: no cover - compiled
    if n2 < _SERIES_MAX:
        return _c_series(n2)
    n = math.sqrt(n2)
    return (1.0 - 0.5 * n / math.tan(0.5 * n)) / n2


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _exp_series(hs):  # pragma: no cover - compiled
    # hs = (angle / 2)^2: cos(angle / 2) and sin(angle / 2) / angle by their Taylor series
    c = 1.0 - hs * (0.5 - hs * (1.0 / 24.0 - hs * (1.0 / 720.0 - hs * (1.0 / 40320.0))))
    s = 0.5 * (1.0 - hs * (1.0 / 6.0 - hs * (1.0 / 120.0 - hs * (1.0 / 5040.0 - hs * (1.0 / 362880.0)))))
    return c, s


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _exp_exact(hs):  # pragma: no cover - compiled
    if 4.0 * hs < _SERIES_MAX:
        return _exp_series(hs)
    half = math.sqrt(hs)
    return math.cos(half), 0.5 * math.sin(half) / half


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _dexpinv(t0, t1, t2, w0, w1, w2, c):  # pragma: no cover - compiled
    # dexp^-1_{-theta}(w) = w + theta x w / 2 + c(|theta|) theta x (theta x w)
    x0 = t1 * w2 - t2 * w1
    x1 = t2 * w0 - t0 * w2
    x2 = t0 * w1 - t1 * w0
    y0 = t1 * x2 - t2 * x1
    y1 = t2 * x0 - t0 * x2
    y2 = t0 * x1 - t1 * x0
    return w0 + 0.5 * x0 + c * y0, w1 + 0.5 * x1 + c * y1, w2 + 0.5 * x2 + c * y2


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _rk4_rates(w0, w1, w2, u0, u1, u2, I0, I1, I2, J0, J1, J2, h):  # pragma: no cover - compiled
    """Stage rates v, x, y and the new rate of one RK4 step of Euler's equation."""
    hh = 0.5 * h
    h6 = h / 6.0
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
    n0 = w0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
    n1 = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    n2 = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    return v0, v1, v2, x0, x1, x2, y0, y1, y2, n0, n1, n2


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _rkmk_theta(w0, w1, w2, v0, v1, v2, x0, x1, x2, y0, y1, y2, h, exact):  # pragma: no cover - compiled
    """RKMK4 increment theta = h sum b_i k_i and the largest |theta_i|^2 it met."""
    hh = 0.5 * h
    h6 = h / 6.0
    t0 = hh * w0
    t1 = hh * w1
    t2 = hh * w2
    q2 = t0 * t0 + t1 * t1 + t2 * t2
    big = q2
    m0, m1, m2 = _dexpinv(t0, t1, t2, v0, v1, v2, _c_exact(q2) if exact else _c_series(q2))
    t0 = hh * m0
    t1 = hh * m1
    t2 = hh * m2
    q2 = t0 * t0 + t1 * t1 + t2 * t2
    big = max(big, q2)
    n0, n1, n2 = _dexpinv(t0, t1, t2, x0, x1, x2, _c_exact(q2) if exact else _c_series(q2))
    t0 = h * n0
    t1 = h * n1
    t2 = h * n2
    q2 = t0 * t0 + t1 * t1 + t2 * t2
    big = max(big, q2)
    o0, o1, o2 = _dexpinv(t0, t1, t2, y0, y1, y2, _c_exact(q2) if exact else _c_series(q2))
    p0 = h6 * (w0 + 2.0 * m0 + 2.0 * n0 + o0)
    p1 = h6 * (w1 + 2.0 * m1 + 2.0 * n1 + o1)
    p2 = h6 * (w2 + 2.0 * m2 + 2.0 * n2 + o2)
    return p0, p1, p2, big


@njit(cache=True, inline="always", fastmath=_CONTRACT)
def _quat_step(qw, qx, qy, qz, p0, p1, p2, exact):  # pragma: no cover - compiled
    """q * exp(theta) for the rotation vector theta = p; also |theta|^2."""
    hs = 0.25 * (p0 * p0 + p1 * p1 + p2 * p2)  # (angle / 2)^2
    c, s = _exp_exact(hs) if exact else _exp_series(hs)
    r1 = s * p0
    r2 = s * p1
    r3 = s * p2
    nw = qw * c - qx * r1 - qy * r2 - qz * r3
    nx = qw * r1 + qx * c + qy * r3 - qz * r2
    ny = qw * r2 - qx * r3 + qy * c + qz * r1
    nz = qw * r3 + qx * r2 - qy * r1 + qz * c
    return nw, nx, ny, nz, 4.0 * hs

"""Rotation-group helpers on SO(3), in the paper's conventions (section 2).

``R`` is the rotation from the body frame to the inertial frame, so a body-frame vector
``v_body`` is ``R @ v_body`` in the world frame, and ``R' = R hat(Omega)`` with Omega the
body-frame angular velocity (eq. 1). Quaternions are scalar-first ``quat_wxyz``, as in MuJoCo.

Every function accepts a single element or a batch with leading dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "hat",
    "vee",
    "exp_so3",
    "attitude_error_vector",
    "psi",
    "attitude_error_angle",
    "quat_wxyz_to_matrix",
    "matrix_to_quat_wxyz",
    "project_to_so3",
]


def hat(v: ArrayLike) -> NDArray[np.float64]:
    """Skew-symmetric matrix of ``v`` (..., 3): ``hat(a) @ b == cross(a, b)`` (section 2.1)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def vee(S: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`hat` for a skew-symmetric ``S`` (..., 3, 3)."""
    S = np.asarray(S, dtype=float)
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def exp_so3(phi: ArrayLike) -> NDArray[np.float64]:
    """Rotation ``exp(hat(phi))`` for a rotation vector ``phi`` (..., 3) in rad (Rodrigues)."""
    phi = np.asarray(phi, dtype=float)
    angle = np.linalg.norm(phi, axis=-1)[..., None, None]
    K = hat(phi)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    # Taylor series below 1e-8 rad: sin(a)/a = 1 - a^2/6, (1 - cos a)/a^2 = 1/2 - a^2/24.
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def attitude_error_vector(R: ArrayLike) -> NDArray[np.float64]:
    """The attitude error ``e_R = vee(R - R^T) / 2`` (eq. 2), (..., 3).

    ``|e_R| = sin(theta)`` for a rotation by ``theta``: zero at the identity and at every
    rotation by 180 degrees.
    """
    R = np.asarray(R, dtype=float)
    return 0.5 * vee(R - np.swapaxes(R, -1, -2))


def psi(R: ArrayLike) -> NDArray[np.float64]:
    """The configuration error ``Psi = tr(I - R) / 2`` (section 2.2), in [0, 2]."""
    R = np.asarray(R, dtype=float)
    return 0.5 * (3.0 - np.trace(R, axis1=-2, axis2=-1))


def attitude_error_angle(R: ArrayLike) -> NDArray[np.float64]:
    """Rotation angle of ``R`` from the identity, ``arccos((tr R - 1) / 2)``, in rad, [0, pi]."""
    R = np.asarray(R, dtype=float)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arccos(np.clip(c, -1.0, 1.0))


def quat_wxyz_to_matrix(quat_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a (not necessarily unit) quaternion ``quat_wxyz`` (..., 4)."""
    q = np.asarray(quat_wxyz, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat_wxyz(R: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion ``quat_wxyz`` (..., 4) of a rotation matrix, with ``w >= 0``.

    Shepperd's method: the largest of the four candidate components is computed from the
    diagonal, so the result stays accurate near 180 degrees.
    """
    R = np.asarray(R, dtype=float)
    batch = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    tr = np.trace(Rf, axis1=-2, axis2=-1)
    cand = np.stack([tr, Rf[:, 0, 0], Rf[:, 1, 1], Rf[:, 2, 2]], axis=-1)
    pick = np.argmax(cand, axis=-1)
    q = np.empty((Rf.shape[0], 4))
    for i in range(Rf.shape[0]):
        m = Rf[i]
        k = pick[i]
        if k == 0:
            s = 2.0 * np.sqrt(max(1.0 + tr[i], 0.0))
            q[i] = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
        elif k == 1:
            s = 2.0 * np.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
            q[i] = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
        elif k == 2:
            s = 2.0 * np.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 0.0))
            q[i] = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 0.0))
            q[i] = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q[q[:, 0] < 0] *= -1.0
    return q.reshape(batch + (4,))


def project_to_so3(M: ArrayLike) -> NDArray[np.float64]:
    """Nearest rotation to ``M`` (..., 3, 3) in the Frobenius norm (SVD, det +1)."""
    M = np.asarray(M, dtype=float)
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones(M.shape[:-2] + (3,))
    D[..., 2] = d
    return (U * D[..., None, :]) @ Vt

"""SO(3) helpers against independent formulas (scipy's Rotation), near 0 and 180 degrees."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from quadattitude import so3

vec3 = st.lists(st.floats(-10, 10, allow_nan=False), min_size=3, max_size=3).map(np.array)
# rotation vectors with angles up to pi, including the neighbourhood of pi
rotvec = st.tuples(
    st.lists(st.floats(-1, 1, allow_nan=False), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3),
    st.floats(0.0, np.pi),
).map(lambda a: np.array(a[0]) / np.linalg.norm(a[0]) * a[1])


@given(vec3, vec3)
def test_hat_is_cross_product_and_vee_inverts_it(a, b):
    np.testing.assert_allclose(so3.hat(a) @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_array_equal(so3.vee(so3.hat(a)), a)
    np.testing.assert_array_equal(so3.hat(a), -so3.hat(a).T)


@given(rotvec)
@settings(max_examples=200)
def test_exp_matches_scipy(phi):
    np.testing.assert_allclose(so3.exp_so3(phi), Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)


def test_exp_small_angle_branch_is_continuous():
    for angle in (0.0, 1e-12, 1e-9, 1e-8 * (1 - 1e-9), 1e-8 * (1 + 1e-9), 1e-6):
        phi = np.array([angle, -2 * angle, 0.5 * angle])
        np.testing.assert_allclose(so3.exp_so3(phi), Rotation.from_rotvec(phi).as_matrix(), atol=1e-15)


@given(rotvec)
@settings(max_examples=200)
def test_error_vector_psi_and_angle_against_axis_angle(phi):
    # independent side: for R = exp(theta n), e_R = sin(theta) n, Psi = 1 - cos(theta)
    R = Rotation.from_rotvec(phi).as_matrix()
    theta = np.linalg.norm(phi)
    n = phi / theta if theta > 0 else np.zeros(3)
    np.testing.assert_allclose(so3.attitude_error_vector(R), np.sin(theta) * n, atol=1e-12)
    np.testing.assert_allclose(so3.psi(R), 1 - np.cos(theta), atol=1e-12)
    # arccos loses precision near 0 and pi (derivative unbounded): compare via cos
    np.testing.assert_allclose(np.cos(so3.attitude_error_angle(R)), np.cos(theta), atol=1e-12)


def test_error_functions_at_180_degrees():
    for axis in np.eye(3):
        R = Rotation.from_rotvec(np.pi * axis).as_matrix()
        np.testing.assert_allclose(so3.attitude_error_vector(R), 0.0, atol=1e-15)
        assert so3.psi(R) == pytest.approx(2.0, abs=1e-15)
        assert so3.attitude_error_angle(R) == pytest.approx(np.pi, abs=1e-7)


@given(rotvec)
@settings(max_examples=200)
def test_quaternion_round_trip_matches_scipy_with_sign_ambiguity(phi):
    R = Rotation.from_rotvec(phi).as_matrix()
    q = so3.matrix_to_quat_wxyz(R)
    q_scipy = Rotation.from_matrix(R).as_quat()  # xyzw
    q_scipy = np.roll(q_scipy, 1)
    # q and -q are the same rotation
    assert min(np.abs(q - q_scipy).max(), np.abs(q + q_scipy).max()) < 1e-9
    np.testing.assert_allclose(so3.quat_wxyz_to_matrix(q), R, atol=1e-12)
    assert q[0] >= 0


def test_batched_shapes():
    phis = np.random.default_rng(0).normal(size=(5, 4, 3))
    Rs = so3.exp_so3(phis)
    assert Rs.shape == (5, 4, 3, 3)
    assert so3.attitude_error_vector(Rs).shape == (5, 4, 3)
    assert so3.matrix_to_quat_wxyz(Rs).shape == (5, 4, 4)
    np.testing.assert_allclose(so3.quat_wxyz_to_matrix(so3.matrix_to_quat_wxyz(Rs)), Rs, atol=1e-12)


def test_project_to_so3_recovers_rotation():
    R = Rotation.from_rotvec([0.3, -1.2, 2.0]).as_matrix()
    noisy = R + 1e-4 * np.random.default_rng(1).normal(size=(3, 3))
    P = so3.project_to_so3(noisy)
    np.testing.assert_allclose(P.T @ P, np.eye(3), atol=1e-12)
    assert np.linalg.det(P) == pytest.approx(1.0)
    assert np.abs(P - R).max() < 1e-3

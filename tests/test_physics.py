"""Fidelity of the MuJoCo plant: model facts, torque-free invariants, eq. (1) itself."""

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import quadattitude as qa
from quadattitude.so3 import hat, matrix_to_quat_wxyz, quat_wxyz_to_matrix


class Zero:
    """A controller that never pushes: torque-free motion."""

    def reset(self, torque_history=None):
        pass

    def __call__(self, R, omega_body):
        return np.zeros((len(R), 3))


class Constant(Zero):
    def __init__(self, torque):
        self.torque = np.asarray(torque, dtype=float)

    def __call__(self, R, omega_body):
        return np.tile(self.torque, (len(R), 1))


def test_model_facts_are_pinned():
    m = qa.load_model()
    assert (m.nq, m.nv, m.nu, m.nbody, m.njnt) == (4, 3, 3, 2, 1)
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_BALL
    np.testing.assert_array_equal(m.body_inertia[1], [0.082, 0.0845, 0.1377])
    np.testing.assert_array_equal(m.body_ipos[1], [0, 0, 0])
    np.testing.assert_array_equal(m.body_iquat[1], [1, 0, 0, 0])
    assert m.opt.timestep == qa.CONTROL_DT == 0.001
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    np.testing.assert_array_equal(m.opt.gravity, 0.0)
    np.testing.assert_array_equal(m.actuator_gear[:, 3:], np.eye(3))
    np.testing.assert_array_equal(m.actuator_gear[:, :3], 0.0)
    assert not m.actuator_ctrllimited.any()
    names = [m.sensor(i).name for i in range(m.nsensor)]
    assert names == ["gyro", "orientation"]
    scene = qa.load_model(scene=True)
    assert (scene.nq, scene.nv, scene.nu) == (4, 3, 3)
    np.testing.assert_array_equal(scene.body_inertia[1], m.body_inertia[1])


def test_sensors_report_the_state_and_actuators_are_body_torques():
    m = qa.load_model()
    d = mujoco.MjData(m)
    R = quat_wxyz_to_matrix([0.3, -0.5, 0.7, 0.2])
    d.qpos[:] = matrix_to_quat_wxyz(R)
    d.qvel[:] = [0.4, -1.1, 2.0]
    d.ctrl[:] = [0.3, -0.2, 0.5]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.sensor("gyro").data, d.qvel, atol=1e-14)
    q = d.sensor("orientation").data
    assert min(np.abs(q - d.qpos).max(), np.abs(q + d.qpos).max()) < 1e-14
    # eq. (1): I Omega' = -Omega x I Omega + U, torques about the body axes
    I = m.body_inertia[1]
    expected = (d.ctrl - np.cross(d.qvel, I * d.qvel)) / I
    np.testing.assert_allclose(d.qacc, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("omega0", [[0.2, 0.1, 0.5], [0.05, 4.0, 0.05], [3.0, -2.0, 6.0]])
def test_torque_free_motion_conserves_energy_and_world_angular_momentum(omega0):
    # [0.05, 4, 0.05] spins near the intermediate axis: the tumbling (Dzhanibekov) case
    traj = qa.simulate(Zero(), delay=0.0, horizon=10.0, omega0=omega0)
    I = qa.PAPER_INERTIA
    energy = 0.5 * np.einsum("ni,i,ni->n", traj.omega, I, traj.omega)
    momentum = np.einsum("nij,nj->ni", traj.R, I * traj.omega)
    # RK4 at 1 ms: local error O(h^5 |Omega|^5); the measured drift over 10 s is 1e-13
    # (energy) and 3e-12 (momentum) relative at |Omega| = 7 rad/s. 1e-9 leaves margin for
    # platform rounding and is 7 orders below explicit Euler's 3e-2 energy drift here.
    assert np.abs(energy / energy[0] - 1).max() < 1e-9
    assert np.abs(momentum - momentum[0]).max() / np.linalg.norm(momentum[0]) < 1e-9
    assert not traj.diverged


def test_plant_matches_an_independent_high_accuracy_solution_of_eq1():
    torque = np.array([0.05, -0.03, 0.02])
    traj = qa.simulate(Constant(torque), delay=0.0, horizon=2.0, omega0=[1.0, -0.5, 2.0])
    I = qa.PAPER_INERTIA

    def rhs(_, x):
        R = x[:9].reshape(3, 3)
        w = x[9:]
        return np.concatenate([(R @ hat(w)).ravel(), (torque - np.cross(w, I * w)) / I])

    x0 = np.concatenate([qa.PAPER_R0.ravel(), [1.0, -0.5, 2.0]])
    sol = solve_ivp(rhs, (0, 2.0), x0, method="DOP853", rtol=1e-12, atol=1e-13, t_eval=traj.t[::100])
    # the reference is accurate to ~1e-11; RK4's global error at h = 1 ms is ~1e-11 here
    np.testing.assert_allclose(traj.R[::100].reshape(-1, 9), sol.y[:9].T, atol=1e-9)
    np.testing.assert_allclose(traj.omega[::100], sol.y[9:].T, atol=1e-9)

"""The paper's claims, the predictor's exactness, and the simulate() API."""

import numpy as np
import pytest

import quadattitude as qa
from quadattitude.sim.metrics import CONVERGED_ANGLE_DEG, CONVERGED_RATE

PAPER_DELAYS = [0.05, 0.1, 0.2, 0.3]


@pytest.mark.parametrize("delay", PAPER_DELAYS)
def test_predictor_converges_to_identity_within_5s(delay):
    """The mission's claim: (R, Omega) -> (I, 0) within 5 s from the paper's initial condition."""
    traj = qa.simulate("predictor", delay=delay, k_R=2.0, k_Omega=1.5)
    m = traj.metrics()
    assert m["converged"] and not m["diverged"]
    assert m["settling_time"] < 5.0
    # and it stays there: the last 5 s are inside the convergence box
    tail = traj.t >= 5.0
    assert traj.attitude_error_deg[tail].max() < CONVERGED_ANGLE_DEG
    assert np.linalg.norm(traj.omega[tail], axis=1).max() < CONVERGED_RATE
    np.testing.assert_allclose(traj.R[-1], np.eye(3), atol=1e-3)


def test_lee_with_the_same_gains_fails_at_100ms():
    m = qa.simulate("lee", delay=0.1, k_R=2.0, k_Omega=1.5).metrics()
    assert not m["converged"]
    assert m["settling_time"] is None
    # it fails by growing oscillation, past the divergence bound, well inside 10 s
    assert m["diverged"] and m["end_time"] < 10.0


def test_lee_converges_without_delay_and_within_its_margin():
    assert qa.lee_delay_margin(2.0, 1.5).min() > 0.05
    for delay in (0.0, 0.05):
        assert qa.simulate("lee", delay=delay).metrics()["converged"]


@pytest.mark.parametrize("delay", [0.05, 0.3])
def test_exact_predictor_is_the_undelayed_lee_loop_shifted_by_D(delay):
    """With I_hat = I and D_hat = D, the loop after t = D is undelayed Lee from x(D).

    The predictor integrates the same equations with the same scheme as MuJoCo's RK4
    (RKMK4 on the attitude), so the two differ only by floating-point rounding: the
    operation order differs and the attitude passes through matrix <-> quaternion
    conversions. Over 10^4 steps that accumulates to ~1e-15; 1e-12 is the bound.
    """
    N = round(delay / qa.CONTROL_DT)
    delayed = qa.simulate("predictor", delay=delay, horizon=6.0)
    undelayed = qa.simulate("lee", delay=0.0, horizon=6.0 - delay, R0=delayed.R[N], omega0=delayed.omega[N])
    assert len(undelayed.t) == len(delayed.t) - N
    np.testing.assert_allclose(delayed.t[N:] - delay, undelayed.t, atol=1e-12)
    np.testing.assert_allclose(delayed.R[N:], undelayed.R, rtol=0, atol=1e-12)
    np.testing.assert_allclose(delayed.omega[N:], undelayed.omega, rtol=0, atol=1e-12)
    np.testing.assert_allclose(delayed.torque_applied[N:], undelayed.torque_applied, rtol=0, atol=1e-12)


@pytest.mark.parametrize("controller", ["lee", "predictor", "predictor-omega"])
def test_applied_torque_is_the_command_shifted_by_N_with_prehistory(controller):
    delay = 0.02
    N = round(delay / qa.CONTROL_DT)
    history = np.random.default_rng(3).normal(scale=0.1, size=(N, 3))
    traj = qa.simulate(controller, delay=delay, horizon=0.5, torque_history=history)
    expected = np.concatenate([history, traj.torque_cmd])[: len(traj.t)]
    np.testing.assert_array_equal(traj.torque_applied, expected)


def test_prehistory_is_known_to_the_predictor():
    """A non-zero U(theta) is in flight at t = 0; the exact predictor still compensates it."""
    delay = 0.05
    N = round(delay / qa.CONTROL_DT)
    history = np.tile([0.2, -0.1, 0.05], (N, 1))
    delayed = qa.simulate("predictor", delay=delay, horizon=3.0, torque_history=history)
    undelayed = qa.simulate("lee", delay=0.0, horizon=3.0 - delay, R0=delayed.R[N], omega0=delayed.omega[N])
    np.testing.assert_allclose(delayed.omega[N:], undelayed.omega, atol=1e-12)


def test_trajectory_shapes_and_units():
    traj = qa.simulate("predictor", delay=0.1, horizon=2.0)
    n = 2001
    assert traj.t.shape == (n,) and traj.R.shape == (n, 3, 3) and traj.omega.shape == (n, 3)
    assert traj.torque_cmd.shape == traj.torque_applied.shape == (n, 3)
    assert traj.t[-1] == pytest.approx(2.0)
    # R passes through MuJoCo's quat_wxyz: equal to rounding
    np.testing.assert_allclose(traj.R[0], qa.PAPER_R0, atol=1e-15)
    np.testing.assert_array_equal(traj.omega[0], qa.PAPER_OMEGA0)
    assert traj.attitude_error_deg[0] == pytest.approx(90.0)


def test_inertia_mismatch_changes_the_plant_not_the_controller():
    nominal = qa.simulate("predictor", delay=0.1, horizon=3.0)
    heavy = qa.simulate("predictor", delay=0.1, horizon=3.0, inertia=1.3 * qa.PAPER_INERTIA)
    # the first D the torque is the (zero) pre-history, so both coast identically ...
    N = 100
    I = qa.PAPER_INERTIA
    L_nominal = np.einsum("nij,nj->ni", nominal.R[:N], I * nominal.omega[:N])
    np.testing.assert_allclose(L_nominal - L_nominal[0], 0.0, atol=1e-12)
    # (a uniformly scaled inertia leaves torque-free Euler equations unchanged)
    np.testing.assert_allclose(heavy.omega[:N], nominal.omega[:N], atol=1e-12)
    # ... then the same commands act on a 30 % heavier body: the rates must differ
    assert np.abs(nominal.omega - heavy.omega).max() > 1e-2
    np.testing.assert_array_equal(nominal.torque_applied[:N], 0.0)


def test_diverging_episode_is_a_result_not_an_exception():
    traj = qa.simulate("lee", delay=0.3, horizon=10.0)
    m = traj.metrics()
    assert m.diverged and not m.converged
    assert np.isfinite(traj.omega).all()
    assert traj.t[-1] == m.end_time < 10.0
    assert np.linalg.norm(traj.omega[-1]) > qa.sim.metrics.DIVERGED_RATE


def test_metrics_definitions():
    traj = qa.simulate("predictor", delay=0.1)
    m = traj.metrics()
    theta = traj.attitude_error_deg
    rate = np.linalg.norm(traj.omega, axis=1)
    ok = (theta < 1.0) & (rate < 0.01)
    k = np.flatnonzero(traj.t == m.settling_time)[0]
    assert ok[k:].all() and not ok[k - 1]
    assert m.final_angle_deg == pytest.approx(theta[-1])
    assert m.max_angle_deg == pytest.approx(theta.max())
    torque = np.linalg.norm(traj.torque_applied, axis=1)
    assert m.peak_torque == pytest.approx(torque.max())
    assert m.effort == pytest.approx(np.sum(torque[:-1] ** 2) * 0.001)
    assert set(m.as_dict()) == set(m.keys())
    with pytest.raises(KeyError, match="not a metric"):
        m["settle"]


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(delay=-0.1), "delay must be >= 0 s"),
        (dict(delay=float("nan")), "delay must be finite"),
        (dict(delay=0.1005), "nearest valid delays: 0.1 s and 0.101 s"),
        (dict(delay=0.1, horizon=0.0), "horizon must be a positive finite"),
        (dict(delay=0.1, inertia=[0.1, 0.1, 0.5]), "triangle inequality"),
        (dict(delay=0.1, inertia=[0.1, 0.0, 0.1]), "positive and finite"),
        (dict(delay=0.1, R0=2 * np.eye(3)), "R0 must be a rotation matrix"),
        (dict(delay=0.1, omega0=[0.0, np.inf, 0.0]), "omega0 must be finite"),
        (dict(delay=0.1, k_R=0.0), "predictor.k_R must be in (0, 1e+06], got 0.0"),
        (dict(delay=0.1, torque_history=np.zeros((99, 3))), "torque_history must have shape (100, 3)"),
        (dict(delay=0.1, delay_model=0.3333), "delay_model = 0.3333 s is not a whole multiple"),
    ],
)
def test_bad_simulate_input_raises_clear_value_error(kwargs, fragment):
    with pytest.raises(ValueError) as info:
        qa.simulate("predictor", **kwargs)
    assert fragment in str(info.value)


def test_controller_object_with_options_is_rejected():
    with pytest.raises(ValueError, match="apply to a named controller"):
        qa.simulate(qa.Lee(), delay=0.0, k_R=1.0)
    with pytest.raises(ValueError, match="registered name or have reset"):
        qa.simulate(object(), delay=0.0)

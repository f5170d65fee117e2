"""Controllers: the laws as written in the paper, batching, the registry, bad input."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import quadattitude as qa
from quadattitude.controllers import Controller
from quadattitude.so3 import attitude_error_vector

rng = np.random.default_rng(7)
Rs = Rotation.random(6, random_state=3).as_matrix()
ws = rng.normal(size=(6, 3))


def test_lee_is_proposition_1_with_gain():
    I_hat = np.array([0.1, 0.2, 0.25])
    lee = qa.Lee(k_R=2.5, k_Omega=0.7, inertia_model=I_hat)
    expected = -2.5 * attitude_error_vector(Rs) - 0.7 * ws + np.cross(ws, I_hat * ws)
    np.testing.assert_allclose(lee(Rs, ws), expected, atol=1e-13)


def test_single_state_is_a_batch_of_one():
    lee = qa.Lee()
    out = lee(Rs[0], ws[0])
    assert out.shape == (1, 3)
    np.testing.assert_array_equal(out[0], lee(Rs, ws)[0])


@pytest.mark.parametrize("cls", [qa.Predictor, qa.PredictorOmega])
def test_predictor_with_zero_horizon_is_lee(cls):
    p = cls(delay_model=0.0, k_R=1.3, k_Omega=0.9)
    np.testing.assert_allclose(p(Rs, ws), qa.Lee(k_R=1.3, k_Omega=0.9)(Rs, ws), atol=1e-15)


def test_predictor_omega_uses_measured_attitude_and_predicted_rate():
    D = 0.02
    full, lit = qa.Predictor(D), qa.PredictorOmega(D)
    hist = rng.normal(size=(6, 20, 3))
    full.reset(hist)
    lit.reset(hist)
    u_full, u_lit = full(Rs, ws), lit(Rs, ws)
    # same rate prediction (the rate equation does not involve R)
    np.testing.assert_allclose(full.omega_pred, lit.omega_pred, atol=1e-14)
    P = lit.omega_pred
    I = qa.PAPER_INERTIA
    expected_lit = -qa.DEFAULT_K_R * attitude_error_vector(Rs) - qa.DEFAULT_K_OMEGA * P + np.cross(P, I * P)
    np.testing.assert_allclose(u_lit, expected_lit, atol=1e-13)
    expected_full = -qa.DEFAULT_K_R * attitude_error_vector(full.R_pred) - qa.DEFAULT_K_OMEGA * P + np.cross(P, I * P)
    np.testing.assert_allclose(u_full, expected_full, atol=1e-13)
    assert np.abs(u_full - u_lit).max() > 1e-3


def test_predictor_records_its_commands_in_flight():
    p = qa.Predictor(0.003)
    outs = [p(Rs, ws)[:, 0] for _ in range(4)]
    # after 4 calls with a 3-step horizon, the last three commands are in flight
    np.testing.assert_array_equal(p.in_flight()[:, :, 0].T, np.array(outs[1:]))


def test_predictor_history_alignment():
    p = qa.Predictor(0.003)
    p.reset(np.arange(15.0).reshape(5, 3))  # five commands: only the last three are in flight
    p(Rs[:1], ws[:1])
    np.testing.assert_array_equal(p.in_flight()[0, :2], [[9.0, 10.0, 11.0], [12.0, 13.0, 14.0]])
    p.reset(np.ones((1, 3)))  # one command: the two older ones are zero
    p(Rs[:1], ws[:1])
    np.testing.assert_array_equal(p.in_flight()[0, :2], [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])


def test_batch_size_change_without_reset_is_an_error():
    p = qa.Predictor(0.002)
    p(Rs, ws)
    with pytest.raises(ValueError, match="batch size changed from 6 to 2"):
        p(Rs[:2], ws[:2])
    p.reset()
    assert p(Rs[:2], ws[:2]).shape == (2, 3)


def test_registry_builds_named_controllers_and_accepts_user_ones():
    assert {"lee", "predictor", "predictor-omega"} <= set(qa.available_controllers())
    p = qa.make_controller("predictor", delay=0.05, k_R=3.0)
    assert isinstance(p, qa.Predictor) and p.delay_model == pytest.approx(0.05) and p.k_R == 3.0
    p = qa.make_controller("predictor", delay=0.05, delay_model=0.1)
    assert p.horizon_steps == 100

    class Damper:
        def __init__(self, *, delay, control_dt, gain=1.0):
            self.gain = gain

        def reset(self, torque_history=None):
            pass

        def __call__(self, R, omega_body):
            return -self.gain * np.asarray(omega_body).reshape(-1, 3)

    qa.register("test-damper", Damper, overwrite=True)
    assert isinstance(qa.make_controller("test-damper", delay=0.0, control_dt=0.001, gain=2.0), Controller)
    traj = qa.simulate("test-damper", delay=0.0, horizon=1.0, gain=0.5)
    assert np.linalg.norm(traj.omega[-1]) < np.linalg.norm(traj.omega[0])
    with pytest.raises(ValueError, match="already registered"):
        qa.register("test-damper", Damper)


@pytest.mark.parametrize(
    "build, fragment",
    [
        (lambda: qa.Lee(k_R=-1.0), "k_R must be a positive finite number, got -1.0"),
        (lambda: qa.Lee(k_Omega=float("nan")), "k_Omega must be a positive finite number"),
        (lambda: qa.Lee(k_R="2"), "k_R must be a positive number"),
        (lambda: qa.Lee(inertia_model=[0.1, 0.1, 0.3]), "triangle inequality"),
        (lambda: qa.Lee(inertia_model=[0.1, -0.1, 0.1]), "positive and finite"),
        (lambda: qa.Lee(inertia_model=[0.1, 0.1]), "shape"),
        (lambda: qa.Predictor(delay_model=-0.1), "delay_model must be >= 0 s"),
        (lambda: qa.Predictor(delay_model=0.0005), "nearest valid delays: 0 s and 0.001 s"),
        (lambda: qa.make_controller("nope", delay=0.1), "unknown controller 'nope'; registered: "),
        (lambda: qa.make_controller("lee", delay=0.1, k_Rr=1.0), "controller 'lee' has no option 'k_Rr'; its options: k_R"),
    ],
)
def test_bad_controller_input_raises_clear_value_error(build, fragment):
    with pytest.raises(ValueError) as info:
        build()
    assert fragment in str(info.value)


def test_bad_state_shapes_are_rejected():
    with pytest.raises(ValueError, match=r"expected R \(B, 3, 3\)"):
        qa.Lee()(np.eye(3)[None], np.zeros((2, 3)))


@pytest.mark.parametrize("cls", [qa.Predictor, qa.PredictorOmega])
def test_vectorised_batch_equals_row_by_row_bit_for_bit(cls):
    """The batched kernel (8-lane blocks, per-row horizons) = the scalar kernel per row."""
    delays = [0.0, 0.003, 0.05, 0.05, 0.3, 0.12, 0.001, 0.2, 0.25, 0.07, 0.3]
    B = len(delays)
    R = Rotation.random(B, random_state=5).as_matrix()
    w = np.random.default_rng(5).normal(size=(B, 3))
    hist = np.random.default_rng(6).normal(scale=0.2, size=(B, 300, 3))
    batched = cls(delay_model=delays)
    batched.reset(hist)
    singles = [cls(delay_model=d) for d in delays]
    for b, s in enumerate(singles):
        s.reset(hist[b])
    for _ in range(5):  # several steps, so the recorded commands enter the horizons
        u = batched(R, w)
        for b, s in enumerate(singles):
            np.testing.assert_array_equal(u[b], s(R[b], w[b])[0])
            np.testing.assert_array_equal(batched.omega_pred[b], s.omega_pred[0])
            np.testing.assert_array_equal(batched.R_pred[b], s.R_pred[0])


def test_large_rates_leave_the_series_range_and_take_the_exact_path():
    """|Omega| > 100 rad/s: the batch falls back to closed forms, still equal to one row."""
    w = np.array([[150.0, -80.0, 120.0]] * 3)
    R = Rotation.random(3, random_state=1).as_matrix()
    batched, single = qa.Predictor(0.01), qa.Predictor(0.01)
    u = batched(R, w)
    np.testing.assert_array_equal(u[1], single(R[1], w[1])[0])
    assert batched._redo.all()
    # and the exact path is the MuJoCo plant: compare with a 10-step MuJoCo rollout
    import mujoco

    from quadattitude.so3 import matrix_to_quat_wxyz, quat_wxyz_to_matrix

    m = qa.load_model()
    d = mujoco.MjData(m)
    d.qpos[:] = matrix_to_quat_wxyz(R[0])
    d.qvel[:] = w[0]
    for _ in range(10):
        mujoco.mj_step(m, d)  # zero torque, as the predictor's (zero) history
    np.testing.assert_allclose(batched.omega_pred[0], d.qvel, atol=1e-9)
    np.testing.assert_allclose(batched.R_pred[0], quat_wxyz_to_matrix(d.qpos), atol=1e-9)


def test_per_row_delay_model_must_match_the_batch():
    p = qa.Predictor(delay_model=[0.01, 0.02])
    with pytest.raises(ValueError, match="delay_model has 2 values, called with a batch of 3"):
        p(Rs[:3], ws[:3])
    with pytest.raises(ValueError, match=r"delay_model\[1\] = 0.0105 s is not a whole multiple"):
        qa.Predictor(delay_model=[0.01, 0.0105])


def test_pd_is_its_law_and_lee_minus_the_gyroscopic_term():
    rng = np.random.default_rng(4)
    R = qa.so3.exp_so3(rng.normal(size=(16, 3)))
    w = rng.normal(size=(16, 3))
    pd = qa.make_controller("pd", k_R=1.7, k_Omega=0.6)
    expected = -1.7 * qa.so3.attitude_error_vector(R) - 0.6 * w
    np.testing.assert_allclose(pd(R, w), expected, rtol=0, atol=1e-14)
    lee = qa.Lee(k_R=1.7, k_Omega=0.6)
    np.testing.assert_allclose(lee(R, w) - pd(R, w), np.cross(w, qa.PAPER_INERTIA * w), rtol=0, atol=1e-13)
    spec = qa.controller_spec("pd")
    assert [o.name for o in spec.options] == ["k_R", "k_Omega", "k_I", "i_limit_Nm", "i_zone"] and not spec.compensates_delay
    assert spec.option("k_I").default == 0.0 and not spec.option("k_I").tunable  # the paper's law unless asked

"""The entries that address what a scenario contains: integral action, PX4's cascade, the
disturbance-observer predictor, and prediction through the declared actuator limits.

Closed forms: a constant body torque d holds Lee's loop at sin(theta) = |d| / k_R and the
paper's predictor at sin(theta - d D^2 / 2I) = (d / k_R)(1 + k_Omega D / I); integral action
and the observer remove it; the observer's error decays as exp(-lambda t); an exact model that
knows the actuators predicts the plant's state D ahead to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadattitude as qa
from quadattitude.controllers import make_controller
from quadattitude.controllers.px4 import PX4_RATE_I, PX4_RATE_P, attitude_rate_setpoint
from quadattitude.plant import BatchPlant, Scenario, scenario
from quadattitude.plant.limits import ActuatorLimits
from quadattitude.sim import run_batch
from quadattitude.so3 import exp_so3

CONST = Scenario(name="const", disturbance_torque_Nm=(0.05, 0.0, 0.0))


class Recorder:
    """A controller wrapper that keeps an attribute of the wrapped one after every call."""

    def __init__(self, controller, attribute):
        self.controller, self.attribute, self.log = controller, attribute, []

    def reset(self, torque_history=None):
        self.controller.reset(torque_history)

    def __call__(self, R, omega):
        u = self.controller(R, omega)
        self.log.append(np.array(getattr(self.controller, self.attribute), copy=True))
        return u


@pytest.mark.slow
def test_a_constant_torque_holds_lee_and_the_predictor_at_their_closed_forms():
    d, k_R, k_O, D, I = 0.05, 2.0, 1.5, 0.3, 0.082
    lee = qa.simulate("lee", delay=0.05, scenario=CONST, horizon=30.0).metrics()["final_angle_deg"]
    assert lee == pytest.approx(math.degrees(math.asin(d / k_R)), abs=1e-6)
    pred = qa.simulate("predictor", delay=D, scenario=CONST, horizon=20.0).metrics()["final_angle_deg"]
    theta = math.asin((d / k_R) * (1 + k_O * D / I)) + d * D**2 / (2 * I)
    assert pred == pytest.approx(math.degrees(theta), abs=2e-3)  # 10.907 deg
    # the lag-aware predictor in a lagged scenario: at rest the motors produce the command, the same closed form
    lagged = Scenario(name="const-lag", motor_tau_s=0.05, disturbance_torque_Nm=(d, 0.0, 0.0))
    lag = qa.simulate("predictor-lag", delay=D, scenario=lagged, horizon=20.0).metrics()["final_angle_deg"]
    assert lag == pytest.approx(math.degrees(theta), abs=2e-3)


@pytest.mark.slow
def test_predictor_dob_has_no_steady_error_under_a_constant_torque():
    for D in (0.1, 0.3):
        m = qa.simulate("predictor-dob", delay=D, scenario=CONST, horizon=20.0).metrics()
        assert m["converged"] and m["final_angle_deg"] < 0.01  # the target: < 0.1 deg (the predictor: 10.9 deg at 0.3 s)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["lee-i", "pd-i"])
def test_integral_action_removes_the_steady_error(name):
    scenario = Scenario(name="const3", disturbance_torque_Nm=(0.05, 0.02, -0.03))
    m = qa.simulate(name, delay=0.05, scenario=scenario, horizon=40.0).metrics()
    assert m["final_angle_deg"] < 1e-3  # without it: asin(0.0616 / 2) = 1.766 deg
    base = qa.simulate(name.removesuffix("-i"), delay=0.05, scenario=scenario, horizon=40.0).metrics()
    assert base["final_angle_deg"] == pytest.approx(math.degrees(math.asin(math.sqrt(0.05**2 + 0.02**2 + 0.03**2) / 2)), abs=1e-6)


@pytest.mark.parametrize("name", ["lee", "pd"])
def test_k_I_zero_is_the_law_without_integral_digit_for_digit(name):
    a = qa.simulate(name, delay=0.1, scenario="gusty", seed=3)
    b = qa.simulate(name, delay=0.1, scenario="gusty", seed=3, k_I=0.0)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.torque_cmd, b.torque_cmd)


def test_the_integrator_holds_while_the_command_saturates_and_is_clamped():
    box = ActuatorLimits("box", 0.1)
    R = exp_so3(np.array([[0.5, 0.0, 0.0], [0.01, 0.0, 0.0]]))
    w = np.zeros((2, 3))
    e = qa.so3.attitude_error_vector(R)
    fade = 1 - np.sum(e * e, axis=1) / 10.0**2  # a zone of 10: the fade barely acts
    lee = qa.Lee(k_I=2.0, i_limit_Nm=0.5, actuator_limits=box, i_zone=10.0)
    lee(R, w)
    # row 0 asks 0.96 N m (saturated: frozen); row 1 asks 0.02 N m (integrates dt f e_R)
    np.testing.assert_array_equal(lee.integral.z[0], 0.0)
    np.testing.assert_allclose(lee.integral.z[1], 1e-3 * fade[1] * e[1], rtol=0, atol=1e-18)
    free = qa.Lee(k_I=2.0, i_limit_Nm=0.5, i_zone=10.0)
    for _ in range(2000):
        free(R, w)
    assert np.max(np.abs(2.0 * free.integral.z)) == pytest.approx(0.5, abs=1e-12)  # clamped at i_limit_Nm
    np.testing.assert_allclose(free.integral.z[1], 2000 * 1e-3 * fade[1] * e[1], rtol=1e-12)  # below the clamp: the plain sum


def test_the_integrator_fades_out_of_its_zone():
    R = exp_so3(np.array([[0.5, 0.0, 0.0], [0.0, 0.1, 0.0]]))
    lee = qa.Lee(k_I=1.0)  # the default zone: |e_R| < sin 15 deg
    lee(R, np.zeros((2, 3)))
    e = qa.so3.attitude_error_vector(R)
    np.testing.assert_array_equal(lee.integral.z[0], 0.0)  # 28.6 deg: outside, nothing charged
    f = 1 - (math.sin(0.1) / math.sin(math.radians(15))) ** 2
    np.testing.assert_allclose(lee.integral.z[1], 1e-3 * f * e[1], rtol=1e-12)


def test_the_observer_error_decays_at_its_bandwidth():
    scenario = Scenario(name="const4", disturbance_torque_Nm=(0.05, -0.03, 0.02))
    d = np.array(scenario.disturbance_torque_Nm)
    for D, lam in ((0.1, 5.0), (0.0, 20.0)):
        rec = Recorder(make_controller("predictor-dob", delay=D, observer_bandwidth_rad_s=lam), "disturbance_estimate")
        run_batch([(rec, [0])], D, 2.0, np.eye(3)[None], np.zeros((1, 3)), [scenario.plant_params()])
        d_hat = np.array(rec.log)[:, 0]
        t = np.arange(len(d_hat)) * 1e-3
        # exact for a linear plant; the gyroscopic term moves it by < 4e-7 N m (|Omega| < 0.02 rad/s here)
        np.testing.assert_allclose(d_hat, d * (1 - np.exp(-lam * t))[:, None], rtol=0, atol=1e-6)


@pytest.mark.slow
def test_predictor_dob_is_the_predictor_without_a_disturbance():
    rng = np.random.default_rng(1)
    R0 = exp_so3(rng.normal(size=(6, 3)))
    w0 = rng.uniform(-1, 1, size=(6, 3))
    delays = np.array([0.05, 0.05, 0.1, 0.2, 0.3, 0.3])
    plants = [Scenario().plant_params()] * 6
    runs = []
    for name in ("predictor", "predictor-dob"):
        c = make_controller(name, delay=delays)
        runs.append(run_batch([(c, np.arange(6))], delays, 6.0, R0, w0, plants, record_full=True))
    a, b = runs
    assert np.max(np.abs(a.R - b.R)) < 1e-9 and np.max(np.abs(a.torque_cmd - b.torque_cmd)) < 1e-9


def test_the_declared_limits_are_the_plants_own_rule():
    for name in ("rotors", "saturated"):
        params = scenario(name).plant_params()
        limits = ActuatorLimits.of(params)
        rng = np.random.default_rng(2)
        u = rng.normal(scale=2.0, size=(64, 3))
        plant = BatchPlant([params] * 64)
        applied = plant.actuate(u).copy()
        np.testing.assert_allclose(limits.applied(u), applied, rtol=0, atol=1e-12)
        assert limits.saturated(u).any() and not limits.saturated(0.01 * u).any()
    rotors = ActuatorLimits.of(scenario("rotors").plant_params())
    # 2 x 0.175 m x 8.55 N about roll and pitch, 2 x 0.016 m x 8.55 N about yaw (x500)
    np.testing.assert_allclose(rotors.authority_Nm, (2 * 0.175 * 8.549, 2 * 0.175 * 8.549, 2 * 0.016 * 8.549), rtol=2e-3)
    assert ActuatorLimits.of(scenario("paper").plant_params()).authority_Nm == (math.inf,) * 3


@pytest.mark.parametrize("name, scenario", [
    ("predictor", Scenario(name="box", torque_limit_Nm=0.5)),
    ("predictor-lag", Scenario(name="rotor-lag", actuation="rotors", motor_tau_s=0.05)),
])
def test_a_predictor_that_knows_the_limits_predicts_the_plant_exactly(name, scenario):
    """Exact model, saturating start: with limit_in_model the prediction made at t is the true
    state at t + D (to rounding); without it, it is not."""
    D, N = 0.1, 100
    R0 = exp_so3(np.array([[2.0, -1.0, 0.5]]))
    w0 = np.array([[1.0, -1.0, 0.5]])
    limits = ActuatorLimits.of(scenario.plant_params())
    errors = []
    for limit in (True, False):
        c = make_controller(name, delay=D, limit_in_model=limit, actuator_limits=limits)
        rec = Recorder(c, "omega_pred")
        res = run_batch([(rec, [0])], D, 1.5, R0, w0, [scenario.plant_params()], record_full=True)
        pred = np.array(rec.log)[:, 0]
        errors.append(np.max(np.abs(pred[: -N] - res.omega[0, N : len(pred)])))
        assert res.saturated_steps[0] > 100  # the limits bind for a good part of the run
    assert errors[0] < 1e-9 and errors[1] > 1e-3


def test_px4_attitude_law_by_hand():
    # pure roll by theta: the reduced and full setpoints agree, eq = -2 sin(theta / 2) x
    for theta in (0.1, 1.0, 2.5):
        R = exp_so3(np.array([[theta, 0.0, 0.0]]))
        sp = attitude_rate_setpoint(R, 6.5)
        expected = max(-6.5 * 2 * math.sin(theta / 2), -math.radians(220))
        np.testing.assert_allclose(sp[0], [expected, 0, 0], rtol=0, atol=1e-12)
    # pure yaw by psi: the yaw weight 0.4 leaves a rotation by 0.4 psi, error -2 sin(0.2 psi), gain 2.8 / 0.4
    for psi in (0.05, 0.5):
        R = exp_so3(np.array([[0.0, 0.0, psi]]))
        sp = attitude_rate_setpoint(R, 6.5)
        np.testing.assert_allclose(sp[0], [0, 0, -(2.8 / 0.4) * 2 * math.sin(0.2 * psi)], rtol=0, atol=1e-12)
    # yaw weight 1: the full quaternion error 2 imag(canonical(q^-1)), on random attitudes
    R = exp_so3(np.random.default_rng(4).normal(size=(32, 3)))
    q = qa.so3.matrix_to_quat_wxyz(R)
    q = np.where(q[:, :1] < 0, -q, q)
    sp = attitude_rate_setpoint(R, 1.0, yaw_p=1.0, yaw_weight=1.0, rate_max_rad_s=np.full(3, np.inf))
    np.testing.assert_allclose(sp, -2 * q[:, 1:], rtol=0, atol=1e-12)


def test_px4_rate_loop_by_hand():
    R = exp_so3(np.array([[0.2, 0.0, 0.0]]))
    w = np.array([[0.3, -0.1, 0.05]])
    c = make_controller("px4")
    u = c(R, w)
    # first call: the gyro filter outputs the sample, the D term is zero, the integrator zero
    sp = attitude_rate_setpoint(R, 6.5)
    np.testing.assert_allclose(u, PX4_RATE_P * (sp - w), rtol=0, atol=1e-12)
    err = sp - w
    i_factor = 1 - (err / math.radians(400)) ** 2
    np.testing.assert_allclose(c._int, i_factor * PX4_RATE_I * err * 1e-3, rtol=0, atol=1e-15)
    # PX4's defaults scaled to this inertia (the module docstring's derivation)
    np.testing.assert_allclose(PX4_RATE_P, [2.402, 2.476, 0.3766], rtol=1e-3)


@pytest.mark.slow
def test_px4_settles_without_delay_and_stays_inside_the_rotors_authority():
    m = qa.simulate("px4", delay=0.0, scenario="rotors").metrics()
    assert m["converged"] and m["settling_time"] < 5.0 and m["peak_torque"] <= 2.9921 + 1e-9


@pytest.mark.slow
def test_px4_holds_a_constant_torque_with_no_attitude_error():
    """At rest the rate integrator holds U_I = d, so the rate error, the rate setpoint and eq are 0."""
    m = qa.simulate("px4", delay=0.0, scenario=CONST, horizon=15.0).metrics()
    assert m["converged"] and m["final_angle_deg"] < 0.01  # Lee's loop would rest at asin(0.05 / 2) = 1.43 deg

"""Real-scenario effects and scenarios, against closed forms and invariants.

Tolerances: deterministic effects (saturation, lag, constant disturbance) are exact up to the
integrator (RK4 at 1 ms: 1e-9 and tighter); random ones are judged by confidence bands of
4 standard errors of the estimator (a false alarm about 1 in 16,000 runs), and the streams
are seeded, so a run is reproducible.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium
import numpy as np
import pytest

import quadattitude as qa
from quadattitude.env import ENV_ID, ControllerPolicy
from quadattitude.plant import SCENARIOS, BatchPlant, PlantParams, Scenario, episode_seed, scenario
from quadattitude.plant.params import gyro_sigma_per_sample


class Constant:
    """A constant torque command (N m), recording what it measures."""

    def __init__(self, torque) -> None:
        self.torque = np.asarray(torque, dtype=float)
        self.measured: list[np.ndarray] = []

    def reset(self, torque_history=None) -> None:
        self.measured = []

    def __call__(self, R, omega_body):
        self.measured.append(np.array(omega_body[0]))
        return np.tile(self.torque, (len(R), 1))


def test_paper_scenario_is_the_default_world_bit_for_bit():
    a = qa.simulate("predictor", 0.1)
    b = qa.simulate("predictor", 0.1, scenario="paper", seed=7)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.torque_applied, b.torque_applied)
    assert b.metrics() == a.metrics()


def test_saturation_applies_the_clipped_command_and_the_metrics_see_it():
    scenario = Scenario(name="limit", torque_limit_Nm=0.8)
    traj = qa.simulate("lee", 0.05, 3.0, scenario=scenario)
    N = 50
    delayed = np.vstack([np.zeros((N, 3)), traj.torque_cmd[:-N]])
    np.testing.assert_array_equal(traj.torque_applied, np.clip(delayed, -0.8, 0.8))
    m = traj.metrics()
    assert m.peak_torque <= 0.8 * math.sqrt(3) + 1e-12 and np.abs(traj.torque_cmd).max() > 2.0
    saturated = np.any(np.abs(delayed) > 0.8, axis=1)
    assert m.saturation_fraction == pytest.approx(saturated.mean(), abs=1e-12) and m.saturation_fraction > 0


def test_motor_lag_step_response_is_the_first_order_exponential():
    tau = 0.05
    traj = qa.simulate(Constant([1.0, -0.5, 0.25]), 0.0, 0.5, scenario=Scenario(name="lag", motor_tau_s=tau))
    expected = 1.0 - np.exp(-traj.t / tau)
    np.testing.assert_allclose(traj.torque_applied, np.outer(expected, [1.0, -0.5, 0.25]), atol=2e-9)


def test_lag_and_limit_together_follow_the_clamped_command():
    traj = qa.simulate(Constant([3.0, 0.0, 0.0]), 0.0, 0.3, scenario=Scenario(name="both", motor_tau_s=0.02, torque_limit_Nm=1.0))
    np.testing.assert_allclose(traj.torque_applied[:, 0], 1.0 - np.exp(-traj.t / 0.02), atol=2e-9)


def _gyro_errors(params: PlantParams, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    plant = BatchPlant(params)
    plant.reset(np.array([[1.0, 0.0, 0.0, 0.0]]), np.array([[0.3, -0.1, 0.2]]), [episode_seed(seed, 0)])
    errors = np.empty((steps, 3))
    for k in range(steps):
        _, w = plant.sense()
        errors[k] = w[0] - plant.omega_body[0]
        plant.actuate(np.zeros((1, 3)))
        plant.step()
    return errors, plant.gyro_bias[0].copy()


def test_gyro_noise_and_bias_match_their_specification():
    scenario = SCENARIOS["noisy-imu"]
    sigma = gyro_sigma_per_sample(scenario.gyro_noise_density)
    assert sigma == pytest.approx(3.39e-4 * math.sqrt(1000.0))  # 0.0107 rad/s at 1 kHz
    n = 20000
    errors, bias = _gyro_errors(scenario.plant_params(), n, seed=3)
    white = errors - bias
    np.testing.assert_array_less(np.abs(white.mean(axis=0)), 4 * sigma / math.sqrt(n))
    np.testing.assert_array_less(np.abs(white.std(axis=0) - sigma), 4 * sigma / math.sqrt(2 * n))
    # the bias is constant within the episode: the two halves' means agree
    half = n // 2
    np.testing.assert_array_less(np.abs(errors[:half].mean(0) - errors[half:].mean(0)), 4 * sigma * math.sqrt(2 / half))
    # same seed, same stream; another seed, another bias
    again, bias_again = _gyro_errors(scenario.plant_params(), 200, seed=3)
    assert np.array_equal(again, errors[:200]) and np.array_equal(bias_again, bias)
    _, other = _gyro_errors(scenario.plant_params(), 1, seed=4)
    assert not np.allclose(other, bias)


def test_turn_on_bias_has_its_sigma_across_episodes():
    params = PlantParams(gyro_bias_sigma=8.7e-3)
    plant = BatchPlant([params] * 400)
    plant.reset(np.tile([1.0, 0.0, 0.0, 0.0], (400, 1)), np.zeros((400, 3)), [episode_seed(0, e) for e in range(400)])
    b = plant.gyro_bias.ravel()  # 1200 draws
    assert abs(b.mean()) < 4 * 8.7e-3 / math.sqrt(b.size)
    assert abs(b.std() - 8.7e-3) < 4 * 8.7e-3 / math.sqrt(2 * b.size)


def test_constant_disturbance_holds_lee_at_its_steady_state():
    """About x, at rest: -k_R e_R + d = 0, so sin(theta) = |d| / k_R exactly."""
    d, k_R = 0.05, 2.0
    traj = qa.simulate("lee", 0.0, 30.0, R0=np.eye(3), omega0=np.zeros(3), k_R=k_R,
                       scenario=Scenario(name="push", disturbance_torque_Nm=(d, 0.0, 0.0)))
    theta = math.radians(traj.metrics().final_angle_deg)
    assert math.sin(theta) == pytest.approx(d / k_R, abs=1e-9)
    axis = qa.so3.vee(traj.R[-1] - traj.R[-1].T) / 2
    assert axis[0] > 0 and abs(axis[1]) < 1e-12 and abs(axis[2]) < 1e-12


def test_gust_is_an_ornstein_uhlenbeck_process():
    sigma, tau, dt = 0.02, 0.5, 0.001
    plant = BatchPlant([PlantParams(gust_sigma_Nm=sigma, gust_tau_s=tau)] * 8)
    plant.reset(np.tile([1.0, 0.0, 0.0, 0.0], (8, 1)), np.zeros((8, 3)), [episode_seed(1, e) for e in range(8)])
    n = 20000
    g = np.empty((n, 8, 3))
    for k in range(n):
        plant.sense()
        g[k] = plant.gust_Nm
        plant.actuate(np.zeros((8, 3)))
        plant.step()
    x = g.reshape(n, -1)
    # 24 independent 20 s streams of correlation time 0.5 s: about 480 independent samples
    n_eff = x.shape[1] * n * dt / (2 * tau)
    assert abs(x.std() - sigma) < 4 * sigma / math.sqrt(2 * n_eff)
    lag = int(tau / dt)
    rho = np.mean(x[:-lag] * x[lag:]) / np.mean(x * x)
    assert abs(rho - math.exp(-1.0)) < 4 / math.sqrt(n_eff)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_env_reproduces_simulate_in_every_scenario(name):
    seed = 11
    traj = qa.simulate("lee", 0.05, 1.0, scenario=name, seed=seed)
    env = gymnasium.make(ENV_ID, delay=0.05, scenario=name, max_episode_steps=1000)
    policy = ControllerPolicy(qa.Lee())
    obs, info = env.reset(seed=seed, options={"initial": "paper"})
    policy.reset()
    R_true = [info["R_true"]]
    for _ in range(1000):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        R_true.append(info["R_true"])
        if terminated or truncated:
            break
    assert np.array_equal(np.array(R_true), traj.R)


def test_scenario_files_and_bad_values_are_refused_naming_the_field(tmp_path):
    good = tmp_path / "windy.toml"
    good.write_text('base = "gusty"\ngust_sigma_Nm = 0.04\n')
    w = scenario(str(good))
    assert w.name == "windy" and w.gust_sigma_Nm == 0.04 and w.disturbance_torque_Nm == (0.05, 0.0, 0.0)
    cases = {
        'motor_tau_s = -0.1\n': "motor_tau_s must be a non-negative finite number, got -0.1",
        'gust_sigma_Nm = 0.1\n': "gust_tau_s must be > 0 s when gust_sigma_Nm = 0.1 N m",
        'wind = 3\n': "unknown field(s) wind",
        'base = "mars"\n': "base 'mars' is not the name of a named scenario",
        'motor_tau_s = \n': "does not parse as TOML",
        'success_angle_deg = 0\n': "success_angle_deg must be in (0, 180] deg",
    }
    for text, fragment in cases.items():
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ValueError) as info:
            scenario(str(bad))
        assert fragment in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ValueError, match="unknown scenario 'realistc'; named scenarios: paper, saturated"):
        scenario("realistc")
    assert dataclasses.replace(SCENARIOS["gusty"], name="x").success_angle_deg == 4.0


@pytest.mark.slow
def test_sweep_scenario_axis_is_reproducible_and_recorded(tmp_path):
    import json

    from quadattitude.harness import SweepConfig, run_sweep

    config = SweepConfig(controllers=("lee", "predictor"), delays=(0.1,), inertia_scales=((1.0, 1.0, 1.0),),
                         initial="random", n_initial=2, horizon=1.0, scenarios=("paper", "noisy-imu", "gusty"))
    one = run_sweep(config, tmp_path / "one", jobs=1)
    two = run_sweep(config, tmp_path / "two", jobs=2, start_method="spawn")
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in one]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in two]
    assert [r["scenario"] for r in one] == ["paper"] * 4 + ["noisy-imu"] * 4 + ["gusty"] * 4
    assert {(r["scenario"], r["success_angle_deg"]) for r in one} == {("paper", "1.0"), ("noisy-imu", "3.0"), ("gusty", "4.0")}
    record = json.loads((tmp_path / "one" / "config.json").read_text())
    assert record["config"]["scenario_parameters"]["gusty"]["gust_tau_s"] == 0.5
    # a row is its episode run alone with SeedSequence([sweep seed, index of its start]):
    # common random numbers, the same noise for every controller from that start
    from quadattitude.harness import episodes

    row = next(r for r in one if r["scenario"] == "noisy-imu" and r["controller"] == "lee")
    ep = next(e for e in episodes(config) if e.key == int(row["episode"]))
    scenario = config.scenarios_by_name()["noisy-imu"]
    res = qa.run_batch([(qa.Lee(), [0])], 0.1, 1.0, ep.R0[None], ep.omega0[None], [scenario.plant_for(ep.inertia_scale, config.plant)],
                       seeds=[episode_seed(config.seed, ep.seed_id)], success_band=(3.0, 0.05), success_dwell_s=1.0)
    m = res.metrics(0)
    assert repr(m.rms_angle_deg) == row["rms_angle_deg"] and repr(m.final_rate) == row["final_rate"]


@pytest.mark.slow
def test_scenarios_command_and_cli_refusals(tmp_path):
    import json
    import subprocess
    import sys

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "quadattitude.cli", *args], cwd=tmp_path, capture_output=True, text=True, timeout=300)

    listed = cli("scenarios", "--json")
    assert listed.returncode == 0
    assert [w["name"] for w in json.loads(listed.stdout)] == list(SCENARIOS)
    (tmp_path / "neg.toml").write_text("motor_tau_s = -1\n")
    for args, fragment in [
        (("sweep", "--scenarios", "paper,neg.toml", "--out", "x"), "motor_tau_s must be a non-negative finite number, got -1"),
        (("sweep", "--scenarios", "venus", "--out", "x"), "unknown scenario 'venus'"),
        (("episode", "--controller", "lee", "--delay", "0.1", "--scenario", "neg.toml", "--no-plot"), "scenario file neg.toml"),
    ]:
        done = cli(*args)
        assert done.returncode == 2 and fragment in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path / "x").exists()
    ep = cli("episode", "--controller", "lee", "--delay", "0.05", "--scenario", "gusty", "--json", "--no-plot", "--horizon", "5")
    assert ep.returncode == 0 and json.loads(ep.stdout)["rms_angle_deg"] > 0


def test_rotor_allocation_round_trips_and_rotors_equal_the_torque_plant():
    from quadattitude.plant.mujoco_plant import actuator_model
    from quadattitude.plant.rotors import allocation_matrix, hover_thrust, mix

    model = actuator_model("rotors", None, 0.0)
    A = allocation_matrix(model)
    hover, M = mix(model)
    u = np.array([0.3, -0.2, 0.05])
    np.testing.assert_allclose(A @ (hover + M @ u), np.concatenate([[hover_thrust(model)], u]), atol=1e-12)
    a = 0.175
    np.testing.assert_allclose(A[1], [a, a, -a, -a]) and np.testing.assert_allclose(A[3], [-0.016, 0.016, -0.016, 0.016])
    assert hover == pytest.approx(np.full(4, 2.0 * 9.80665 / 4))
    # small motions keep every thrust inside [0, T_max]: the trajectory is the torque plant's
    R0 = qa.so3.exp_so3(np.radians([3.0, -2.0, 2.0]))
    w0 = np.array([0.05, 0.02, -0.03])
    torque = qa.simulate("lee", 0.05, 5.0, R0=R0, omega0=w0)
    rotors = qa.simulate("lee", 0.05, 5.0, R0=R0, omega0=w0, scenario="rotors")
    assert rotors.metrics().saturation_fraction == 0.0
    np.testing.assert_allclose(rotors.R, torque.R, atol=1e-9)
    np.testing.assert_allclose(rotors.torque_applied, torque.torque_applied, atol=1e-9)


def _lp_allocation(A_tau, t_max, u):
    """The rule of plant.rotors by linear programs over the achievable set {A_tau T : 0 <= T <= T_max}:
    the largest yaw fraction beside the full roll-pitch, else the largest roll-pitch fraction and then yaw."""
    from scipy.optimize import linprog

    def largest(base, direction):
        # maximise s: A_tau T - s direction = base, 0 <= T <= t_max, 0 <= s <= 1
        res = linprog(c=[0, 0, 0, 0, -1], A_eq=np.hstack([A_tau, -direction[:, None]]), b_eq=base,
                      bounds=[(0, t_max)] * 4 + [(0, 1)], method="highs")
        return res.x[4] if res.status == 0 else None

    rp, yaw = np.array([u[0], u[1], 0.0]), np.array([0.0, 0.0, u[2]])
    beta = largest(rp, yaw)
    if beta is not None:
        return rp + beta * yaw
    alpha = largest(np.zeros(3), rp)
    beta = largest(alpha * rp, yaw)
    return alpha * rp + (beta or 0.0) * yaw


def test_rotor_allocator_reaches_the_achievable_set_gives_up_yaw_first_and_adds_no_axis():
    from quadattitude.plant.mujoco_plant import actuator_model
    from quadattitude.plant.rotors import allocate, allocation_matrix

    model = actuator_model("rotors", None, 0.0)
    A = allocation_matrix(model)
    t_max = 8.54858
    grid = [(x, y, z) for x in (-4.0, -1.0, 0.0, 0.7, 3.0) for y in (-2.5, 0.0, 1.0, 4.0) for z in (-0.6, -0.1, 0.0, 0.2, 0.5)]
    u = np.array(grid)
    thrust, tau = allocate(model, u)
    assert np.all(thrust >= 0.0) and np.all(thrust <= t_max)
    np.testing.assert_allclose(tau, thrust @ A[1:].T, atol=1e-12)
    expected = np.array([_lp_allocation(A[1:], t_max, row) for row in u])
    np.testing.assert_allclose(tau, expected, atol=1e-6)
    # roll and pitch keep their ratio (no uncommanded axis), yaw keeps its sign and never grows
    for cmd, got in zip(u, tau):
        assert (cmd[0] * got[1] - cmd[1] * got[0]) == pytest.approx(0.0, abs=1e-9) and np.dot(cmd[:2], got[:2]) >= -1e-12
        assert abs(got[2]) <= abs(cmd[2]) + 1e-12 and got[2] * cmd[2] >= -1e-12
    # the audit's cases: roll kept whole, yaw given up first; the full roll authority reached
    _, t = allocate(model, np.array([[1.0, 0.0, 0.5], [1.0, 0.0, 0.2], [3.0, 0.0, 0.0]]))
    assert t[0, 0] == pytest.approx(1.0) and t[0, 1] == pytest.approx(0.0, abs=1e-12) and 0 < t[0, 2] < 0.5
    assert t[1, 0] == pytest.approx(1.0) and t[1, 1] == pytest.approx(0.0, abs=1e-12)
    assert t[2] == pytest.approx([2 * 0.175 * t_max, 0.0, 0.0])
    # inside the set the collective stays at hover: the linear mix
    hover, M = qa.plant.rotors.mix(model)
    small = np.array([[0.3, -0.2, 0.05]])
    np.testing.assert_allclose(allocate(model, small)[0], hover + small @ M.T, atol=1e-12)


def test_the_rotor_plant_applies_the_allocation_and_counts_what_it_reduced():
    from quadattitude.plant.mujoco_plant import actuator_model
    from quadattitude.plant.rotors import allocate

    model = actuator_model("rotors", None, 0.0)
    traj = qa.simulate("lee", 0.0, 0.5, scenario="rotors")  # the paper's start asks for 2 N m
    thrust, tau = allocate(model, traj.torque_cmd)
    np.testing.assert_allclose(traj.torque_applied, tau, atol=1e-12)
    reduced = np.any(np.abs(tau - traj.torque_cmd) > 1e-12, axis=1)
    assert traj.metrics().saturation_fraction == pytest.approx(reduced.mean(), abs=1e-12) and reduced.mean() > 0.1
    assert np.abs(traj.torque_applied[:, 2]).max() <= 2 * 0.016 * 8.54858 + 1e-12


def test_jitter_lags_stay_in_range_in_order_and_reduce_to_the_fifo():
    from quadattitude.sim.delay import DelayLine, JitterDelayLine

    line = JitterDelayLine([90, 60], [120, 60], 0.9, n_inputs=1, batch_size=2)
    line.reset([np.random.default_rng(s) for s in (1, 2)])
    fifo = DelayLine([0.06, 0.06], batch_size=2, n_inputs=1)
    applied, lags, fifo_out, drawn = [], [], [], []
    for k in range(5000):
        u = np.full((2, 1), float(k))
        applied.append(line.push(u)[:, 0])
        lags.append(line.applied_lag_steps.copy())
        drawn.append(line.lag[0])
        fifo_out.append(fifo.push(u)[:, 0])
    applied, lags = np.array(applied), np.array(lags)
    assert lags[120:, 0].min() == 90 and lags[120:, 0].max() == 120  # the whole range is used
    assert np.all(np.diff(applied[:, 0]) >= 0)  # issue order is never reversed
    assert np.array_equal(applied[:, 1], np.array(fifo_out)[:, 1])  # one-value range: the FIFO
    # the lag is redrawn on 10 % of the steps, and a redraw changes it with probability 30/31:
    # binomial, mean 5000 x 0.0968 = 484, sd 21
    changes = np.count_nonzero(np.diff(drawn))
    assert abs(changes - 4999 * 0.1 * 30 / 31) < 4 * math.sqrt(4999 * 0.0968 * 0.9032)


def test_per_episode_delay_is_constant_within_and_varies_between_episodes():
    from quadattitude.sim.delay import JitterDelayLine

    line = JitterDelayLine(50, 150, 1.0, n_inputs=1, batch_size=64)
    line.reset([np.random.default_rng(episode_seed(0, e)) for e in range(64)])
    seen = []
    for k in range(400):
        line.push(np.full((64, 1), float(k)))
        if k >= 150:
            seen.append(line.applied_lag_steps.copy())
    seen = np.array(seen)
    assert np.all(seen == seen[0]) and len(set(seen[0].tolist())) > 20 and 50 <= seen.min() and seen.max() <= 150


def test_jitter_scenario_applies_earlier_commands_within_its_range():
    traj = qa.simulate("predictor", 0.1, 3.0, scenario="jitter", seed=5)
    cmd = traj.torque_cmd
    for k in range(200, len(traj.t)):
        matches = [j for j in range(k - 120, k - 89) if np.array_equal(cmd[j], traj.torque_applied[k])]
        assert matches, k


@pytest.mark.slow
def test_monte_carlo_runs_in_a_scenario_with_the_episode_seeds():
    from quadattitude.analysis import monte_carlo
    from quadattitude.sim.initial import initial_conditions

    mc = monte_carlo(["lee"], [0.05], 2, seed=1, horizon_s=10.0, scenario="noisy-imu")
    _, R0, w0 = initial_conditions("random", 2, 1)[0]
    first = qa.simulate("lee", 0.05, 10.0, R0=R0, omega0=w0, scenario="noisy-imu", seed=1).metrics()  # episode 0
    assert first.converged and first.settling_time in mc.cells[0].settling_times_s
    paper = monte_carlo(["lee"], [0.05], 2, seed=1, horizon_s=10.0)
    assert sorted(paper.cells[0].settling_times_s) != sorted(mc.cells[0].settling_times_s)


def test_constant_disturbance_steady_state_of_the_predictor():
    """The predictor ignores d: at rest its model drifts by the commands in flight.

    About x, at rest with U = -d held: p(D) = -d D / I_x and phi_p = theta - d D^2 / (2 I_x)
    (exact for a constant torque, also for the RK4 prediction), so kappa = U gives
    sin(theta - d D^2 / (2 I_x)) = d (1 + k_Omega D / I_x) / k_R: the error grows with D.
    """
    d, k_R, k_O, D, I = 0.05, 2.0, 1.5, 0.1, qa.PAPER_INERTIA[0]
    traj = qa.simulate("predictor", D, 40.0, R0=np.eye(3), omega0=np.zeros(3), k_R=k_R, k_Omega=k_O,
                       scenario=Scenario(name="push", disturbance_torque_Nm=(d, 0.0, 0.0)))
    theta = math.radians(traj.metrics().final_angle_deg)
    expected = math.asin(d * (1 + k_O * D / I) / k_R) + d * D**2 / (2 * I)
    assert theta == pytest.approx(expected, abs=1e-9)
    assert math.degrees(expected) == pytest.approx(4.231, abs=1e-3)  # Lee: 1.433 deg


@pytest.mark.slow
def test_paper_world_reproduces_the_previous_release_sweep(tmp_path):
    """tests/data/previous_release_sweep.csv: written by the release before the plant layer
    and scenarios (commit d223c36, `quadattitude sweep --controllers lee,predictor,predictor-omega
    --delays 0.05,0.1,0.3 --inertia-scales 0.8,1.2 --delay-mismatch 0.9,1`); every column it
    has must come out identical, digit for digit, except three float columns of the
    predictors' rows.

    Those kernels now let LLVM fuse multiply-adds (``_kernels._CONTRACT``): one rounding
    per fused pair instead of two, ~1e-16 relative per step. The closed loop contracts, so
    the rows' final rate, peak torque and effort move by at most 6.5e-14 relative (measured);
    1e-12 bounds that with a 15x margin. Lee's law is not fused: its rows, which diverge and
    would amplify any rounding, and every other column of every row stay digit for digit."""
    import csv
    from pathlib import Path

    from quadattitude.harness import SweepConfig, run_sweep

    with open(Path(__file__).parent / "data" / "previous_release_sweep.csv") as fh:
        before = list(csv.DictReader(fh))
    config = SweepConfig(controllers=("lee", "predictor", "predictor-omega"), delays=(0.05, 0.1, 0.3),
                         inertia_scales=((0.8, 0.8, 0.8), (1.2, 1.2, 1.2)), delay_mismatch=(0.9, 1.0), scenarios=("paper",))
    now = run_sweep(config, tmp_path / "s", jobs=1)
    assert len(now) == len(before) == 30
    fused = ("final_rate", "peak_torque", "effort")
    for r, b in zip(now, before):
        loose = fused if b["controller"] != "lee" else ()
        assert {k: r[k] for k in b if k not in loose} == {k: v for k, v in b.items() if k not in loose}
        for k in loose:
            assert float(r[k]) == pytest.approx(float(b[k]), rel=1e-12, abs=0), (b["episode"], k)
    assert sum(r["controller"] == "lee" for r in before) == 6


@pytest.mark.parametrize("D", [0.05, 0.2])
def test_predictor_lag_with_the_exact_lag_is_the_undelayed_lagged_loop_shifted(D):
    """Plant and model with the same motor lag: after t = D the delayed loop is the
    undelayed one (with that lag), started from the state the vehicle coasted to."""
    tau = 0.05
    scenario = Scenario(name="lag", motor_tau_s=tau)
    delayed = qa.simulate("predictor-lag", D, 5.0, scenario=scenario, tau_model_s=tau)
    N = round(D / 0.001)
    undelayed = qa.simulate("predictor-lag", 0.0, 5.0 - D, scenario=scenario, tau_model_s=tau, R0=delayed.R[N], omega0=delayed.omega[N])
    np.testing.assert_allclose(delayed.R[N:], undelayed.R, rtol=0, atol=1e-12)
    np.testing.assert_allclose(delayed.omega[N:], undelayed.omega, rtol=0, atol=1e-12)
    np.testing.assert_allclose(delayed.torque_applied[N:], undelayed.torque_applied, rtol=0, atol=1e-12)
    # the plain predictor ignores the lag: its loop is not that one
    plain = qa.simulate("predictor", D, 5.0, scenario=scenario)
    assert np.abs(plain.R[N:] - undelayed.R).max() > 1e-3


def test_predictor_lag_without_lag_is_the_predictor_bit_for_bit():
    a = qa.simulate("predictor-lag", 0.1, 3.0, tau_model_s=0.0)
    b = qa.simulate("predictor", 0.1, 3.0)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.torque_cmd, b.torque_cmd)
    spec = qa.controller_spec("predictor-lag")
    assert spec.compensates_delay and spec.option("tau_model_s").default == 0.05
    with pytest.raises(ValueError, match="predictor-lag.tau_model_s must be in"):
        qa.make_controller("predictor-lag", delay=0.1, tau_model_s=-1)


def test_predictor_lag_in_a_sweep_batches_per_row_delays(tmp_path):
    from quadattitude.harness import SweepConfig, run_sweep

    config = SweepConfig(controllers=("predictor-lag",), delays=(0.05, 0.1), inertia_scales=((1.0, 1.0, 1.0),), horizon=2.0,
                         delay_mismatch=(0.8, 1.0), scenarios=("motor-lag",))
    rows = run_sweep(config, tmp_path / "s", jobs=1)
    for r in rows:  # each row is the episode run alone
        alone = qa.simulate("predictor-lag", float(r["delay"]), 2.0, scenario="motor-lag", delay_model=float(r["delay_model"])).metrics()
        assert repr(alone.final_rate) == r["final_rate"]


def test_review_fixes_lag_in_flight_toml_names_and_monte_carlo_seeds(tmp_path):
    from quadattitude.analysis import monte_carlo

    p = qa.PredictorLag(delay_model=0.003)
    for _ in range(5):
        p(np.eye(3), np.array([0.1, 0.0, 0.0]))
    assert p.in_flight().shape == (1, 3, 3)
    clash = tmp_path / "gusty.toml"
    clash.write_text('base = "gusty"\ngust_sigma_Nm = 0.03\n')
    with pytest.raises(ValueError, match="named 'gusty' like a named scenario"):
        scenario(str(clash))
    clash.write_text('base = "gusty"\nname = "gusty-2"\ngust_sigma_Nm = 0.03\n')
    assert scenario(str(clash)).name == "gusty-2"
    # a cell's noise depends on its start, not on which other cells share the run
    alone = monte_carlo(["lee"], [0.05], 6, seed=0, horizon_s=3.0, scenario="noisy-imu").cells[0]
    shared = monte_carlo(["lee"], [0.03, 0.05], 6, seed=0, horizon_s=3.0, scenario="noisy-imu").cells[1]
    assert alone.delay_s == shared.delay_s == 0.05 and alone.settling_times_s == shared.settling_times_s


def test_correlated_attitude_estimate_error_has_its_first_order_spectrum():
    from quadattitude.plant import BatchPlant, PlantParams
    from quadattitude.so3 import attitude_error_vector as log_so3  # sin(|n|) n / |n|: n to 1e-6 here

    sigma, tau, B, n = 0.005, 0.05, 16, 4000
    plant = BatchPlant([PlantParams(attitude_noise_rad=sigma, attitude_noise_tau_s=tau)] * B)
    plant.reset(np.tile([1.0, 0, 0, 0], (B, 1)), np.zeros((B, 3)), [qa.plant.episode_seed(3, b) for b in range(B)])
    err = np.empty((n, B, 3))
    for k in range(n):
        R_meas, _ = plant.sense()
        err[k] = log_so3(R_meas)  # the true attitude stays I
        plant.actuate(np.zeros((B, 3)))
        plant.step()
    assert err.std() == pytest.approx(sigma, rel=0.05)  # stationary from the first sample
    lag = 50  # one tau: the autocorrelation is exp(-1)
    rho = np.mean(err[lag:] * err[:-lag]) / np.mean(err**2)
    assert rho == pytest.approx(math.exp(-1.0), abs=0.04)
    white = BatchPlant([PlantParams(attitude_noise_rad=sigma)] * B)  # tau = 0: white noise
    white.reset(np.tile([1.0, 0, 0, 0], (B, 1)), np.zeros((B, 3)))
    e0 = log_so3(white.sense()[0]).copy()
    white.actuate(np.zeros((B, 3)))
    white.step()
    assert abs(np.mean(e0 * log_so3(white.sense()[0]))) < 0.2 * sigma**2


def test_dwell_rule_settles_at_the_first_dwell_and_ignores_the_horizon():
    from quadattitude.sim.metrics import metrics_from_series

    t = np.arange(0, 6.001, 0.001)
    rate = np.full(t.shape, 0.001)
    rate[(t > 2.0) & (t < 2.5)] = 1.0  # an early dip into the band, too short for the dwell
    rate[t < 1.5] = 1.0
    rate[(t > 4.2) & (t < 4.21)] = 1.0  # a later excursion after the first 1 s dwell
    angle = np.zeros_like(t)
    kw = dict(control_dt=0.001, diverged=False, success_angle_deg=1.0, success_rate=0.01)
    m = metrics_from_series(t, angle, rate, rate, success_dwell_s=1.0, **kw)
    assert m.converged and m.settling_time == pytest.approx(2.5, abs=1e-9)  # the first sample of the first dwell
    to_end = metrics_from_series(t, angle, rate, rate, **kw)
    assert to_end.converged and to_end.settling_time == pytest.approx(4.21)  # the paper's rule: the last exit
    assert m.time_in_band == pytest.approx(1 - 9 / 2001, abs=1e-3)  # the final 2 s less the 10 ms excursion
    short = metrics_from_series(t[:3000], angle[:3000], rate[:3000], rate[:3000], success_dwell_s=1.0, **kw)
    assert not short.converged  # no full dwell inside a 3 s episode


@pytest.mark.slow
def test_noisy_settling_times_do_not_move_with_the_horizon():
    from quadattitude.sim.initial import initial_conditions

    ics = initial_conditions("random", 6, 4)
    R0 = np.array([r for _, r, _ in ics])
    w0 = np.array([w for _, _, w in ics])
    scenario = qa.plant.SCENARIOS["realistic"]
    out = {}
    for horizon in (10.0, 20.0):
        ctrl = qa.make_controller("predictor", delay=0.1)
        res = qa.run_batch([(ctrl, range(6))], 0.1, horizon, R0, w0, [scenario.plant_params()] * 6,
                           seeds=[qa.plant.episode_seed(0, i) for i in range(6)], success_band=(5.0, 0.11),
                           delay_process=scenario.delay_process, success_dwell_s=scenario.success_dwell_s)
        out[horizon] = [res.metrics(b).settling_time for b in range(6)]
    settled = [i for i, s in enumerate(out[10.0]) if s is not None]
    assert len(settled) >= 3
    assert [out[20.0][i] for i in settled] == [out[10.0][i] for i in settled]

"""The Gymnasium env and the delay wrapper: API compliance, determinism, delay, one physics path."""

from __future__ import annotations

import math
import pickle
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quadattitude
from quadattitude import PAPER_INERTIA, PAPER_OMEGA0, PAPER_R0, Lee, Predictor, PredictorOmega
from quadattitude.plant._kernels import quat_to_matrix
from quadattitude.env import (
    DEFAULT_TORQUE_SCALE_NM,
    ENV_ID,
    AttitudeEnv,
    ControllerPolicy,
    make_attitude_env,
    register_envs,
    sample_initial_state,
    state_from_observation,
)
from quadattitude.so3 import attitude_error_angle, matrix_to_quat_wxyz
from quadattitude.env.wrappers import InputDelay


# idempotent; `import quadattitude` registers the id too once __init__ calls it
register_envs()


def _core_error(fn, *args, **kwargs) -> str:
    with pytest.raises(ValueError) as excinfo:
        fn(*args, **kwargs)
    return str(excinfo.value)


# -- registration and the Gymnasium API ----------------------------------------------------


def test_registration_pins_the_benchmark_settings():
    spec = gymnasium.spec(ENV_ID)
    assert spec.entry_point == "quadattitude.env:make_attitude_env"
    assert spec.max_episode_steps == 10_000  # 10 s at the 1 ms control period
    assert spec.nondeterministic is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_envs()  # again: no "overriding environment" warning
    assert gymnasium.spec(ENV_ID) is spec


def test_env_facts():
    env = AttitudeEnv()
    assert env.observation_space.shape == (12,) and env.observation_space.dtype == np.float64
    assert env.action_space.shape == (3,) and env.action_space.dtype == np.float64
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    assert env.dt == quadattitude.CONTROL_DT == 0.001
    assert env.metadata["render_fps"] == 1000
    np.testing.assert_array_equal(env.inertia, PAPER_INERTIA)
    np.testing.assert_array_equal(AttitudeEnv(inertia_scale=[1.0, 1.0, 1.1]).inertia, PAPER_INERTIA * [1.0, 1.0, 1.1])


@pytest.mark.slow
def test_make_with_module_prefix_needs_no_prior_import(python_subprocess):
    proc = python_subprocess(
        """
        import sys, gymnasium
        assert "quadattitude" not in sys.modules
        env = gymnasium.make("quadattitude:quadattitude/Attitude-v0", delay=0.05)
        obs, _ = env.reset(seed=0)
        assert obs.shape == (12,), obs.shape
        assert env.unwrapped.spec.kwargs == {"delay": 0.05}, env.unwrapped.spec.kwargs
        assert env.get_wrapper_attr("delay_steps") == 50
        """
    )
    assert proc.returncode == 0, (
        "quadattitude/__init__.py must call quadattitude.env.register_envs() on import:\n" + proc.stderr
    )


def test_check_env_passes_without_warnings():
    env = gymnasium.make(ENV_ID).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # the render checks need OpenGL: test_rendered_frame runs check_env with them
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("observe_in_flight", [False, True])
@pytest.mark.parametrize("delay", [0.0, 0.005, 0.1])
def test_delayed_env_follows_the_api(delay, observe_in_flight):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make(ENV_ID, delay=delay, observe_in_flight=observe_in_flight)
        N = round(delay / 0.001)
        expected_size = 12 + 3 * N if observe_in_flight else 12
        assert env.observation_space.shape == (expected_size,)
        env.action_space.seed(0)
        obs, info = env.reset(seed=0)
        assert obs in env.observation_space
        issued = []
        for _ in range(12):
            a = env.action_space.sample()
            issued.append(a)
            obs, reward, terminated, truncated, info = env.step(a)
            assert obs in env.observation_space
            assert isinstance(reward, float) and not terminated and not truncated
            assert reward == pytest.approx(-(info["psi"] + info["cost_rate"] + info["cost_torque"]), abs=1e-15)
        if observe_in_flight and N:
            # the commands in flight, oldest first: the last N issued (zeros before the first)
            history = np.concatenate([np.zeros((N, 3)), np.array(issued)])[-N:]
            np.testing.assert_array_equal(obs[12:].reshape(N, 3), history)
            np.testing.assert_array_equal(env.get_wrapper_attr("in_flight")(), history)
    env.close()


def test_spec_rebuilds_an_identical_env():
    kwargs = dict(
        delay=0.02, observe_in_flight=True, inertia=[0.09, 0.09, 0.15], inertia_scale=1.1,
        torque_scale_Nm=2.0, rate_weight=0.3, torque_weight=0.02, init_max_angle_rad=1.0,
    )
    env = gymnasium.make(ENV_ID, max_episode_steps=300, **kwargs)
    assert env.spec.kwargs == kwargs and env.spec.max_episode_steps == 300
    assert env.spec.additional_wrappers == ()  # the delay is a kwarg, not a second wrapper
    from_json = gymnasium.envs.registration.EnvSpec.from_json(env.spec.to_json())
    for rebuilt in (gymnasium.make(env.spec), gymnasium.make(from_json)):
        assert rebuilt.spec == env.spec
        assert str(rebuilt) == str(env)
        np.testing.assert_array_equal(rebuilt.unwrapped.inertia, env.unwrapped.inertia)
        a, b = _random_rollout(env, seed=5, steps=50), _random_rollout(rebuilt, seed=5, steps=50)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_unwrapped_env_pickles_by_keyword():
    env = AttitudeEnv(inertia_scale=1.3, rate_weight=0.5)
    clone = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(clone.inertia, PAPER_INERTIA * 1.3)
    assert clone.rate_weight == 0.5


# -- reset: seeds and initial conditions ---------------------------------------------------


def _random_rollout(env, seed, steps):
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


def test_same_seed_same_trajectory():
    env_a, env_b = gymnasium.make(ENV_ID), gymnasium.make(ENV_ID)
    first = _random_rollout(env_a, seed=11, steps=300)
    again = _random_rollout(env_b, seed=11, steps=300)
    repeat = _random_rollout(env_a, seed=11, steps=300)
    other = _random_rollout(env_a, seed=12, steps=300)
    for x, y, z in zip(first, again, repeat):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)
    assert not np.array_equal(first[0][0], other[0][0])


def test_paper_and_given_initial_conditions():
    env = AttitudeEnv()
    obs, info = env.reset(seed=3, options={"initial": "paper"})
    R, omega = state_from_observation(obs)
    expected = np.empty((1, 3, 3))
    quat_to_matrix(matrix_to_quat_wxyz(PAPER_R0)[None], expected)
    np.testing.assert_array_equal(R, expected[0])
    np.testing.assert_allclose(R, PAPER_R0, atol=1e-15)
    np.testing.assert_array_equal(omega, PAPER_OMEGA0)
    assert info["t_s"] == 0.0 and info["attitude_error_rad"] == pytest.approx(math.pi / 2)
    assert info["psi"] == pytest.approx(1.0)  # Psi = tr(I - R) / 2 = 1 at 90 degrees

    obs, _ = env.reset(options={"R0": np.eye(3), "omega0": [0.0, 0.0, 0.0]})
    np.testing.assert_array_equal(obs, np.r_[np.eye(3).ravel(), 0.0, 0.0, 0.0])
    obs, _ = env.reset(seed=1, options={"initial": "paper", "omega0": [1.0, 0.0, 0.0]})
    np.testing.assert_array_equal(state_from_observation(obs)[1], [1.0, 0.0, 0.0])
    # random attitude, given rate
    obs, _ = env.reset(seed=1, options={"omega0": [0.0, 2.0, 0.0], "max_angle_rad": 0.1})
    R, omega = state_from_observation(obs)
    assert attitude_error_angle(R) <= 0.1 + 1e-12
    np.testing.assert_array_equal(omega, [0.0, 2.0, 0.0])


def test_random_attitude_is_uniform_on_so3():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    draws = [sample_initial_state(rng, math.pi, 0.8) for _ in range(4000)]
    quats = np.array([q for q, _ in draws])
    rates = np.array([np.linalg.norm(w) for _, w in draws])
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-15)
    angles = 2 * np.arccos(np.clip(np.abs(quats[:, 0]), 0, 1))
    # Haar measure: the rotation angle has CDF (a - sin a) / pi on [0, pi]
    assert stats.kstest(angles, lambda a: (a - np.sin(a)) / np.pi).pvalue > 1e-3
    # the mean of a uniform random rotation matrix is zero
    R = quadattitude.so3.quat_wxyz_to_matrix(quats)
    assert np.abs(R.mean(axis=0)).max() < 0.05
    # uniform in the ball: |Omega| / r_max has CDF x^3
    assert rates.max() <= 0.8
    assert stats.kstest(rates / 0.8, lambda x: x**3).pvalue > 1e-3

    capped = np.array([sample_initial_state(rng, 0.3, 0.0)[0] for _ in range(2000)])
    capped_angles = 2 * np.arccos(np.clip(np.abs(capped[:, 0]), 0, 1))
    assert capped_angles.max() <= 0.3 + 1e-12
    # restricted Haar measure: CDF (a - sin a) / (A - sin A)
    assert stats.kstest(capped_angles, lambda a: (a - np.sin(a)) / (0.3 - np.sin(0.3))).pvalue > 1e-3


# -- the delay wrapper -----------------------------------------------------------------------


def test_delay_wrapper_applies_a_shifted_copy():
    """The delayed env driven by a_k equals the undelayed env driven by a_{k-N} (zeros first)."""
    N, steps = 7, 60
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, size=(steps, 3))
    delayed = gymnasium.make(ENV_ID, delay=N * 0.001)
    undelayed = gymnasium.make(ENV_ID, delay=0.0)
    obs_d, _ = delayed.reset(seed=9)
    obs_u, _ = undelayed.reset(seed=9)
    np.testing.assert_array_equal(obs_d, obs_u)
    shifted = np.concatenate([np.zeros((N, 3)), actions])[:steps]
    for k in range(steps):
        obs_d, r_d, _, _, info_d = delayed.step(actions[k])
        obs_u, r_u, _, _, info_u = undelayed.step(shifted[k])
        np.testing.assert_array_equal(info_d["action_issued"], actions[k])
        np.testing.assert_array_equal(info_d["action_applied"], shifted[k])
        np.testing.assert_array_equal(info_d["torque_applied_Nm"], shifted[k] * DEFAULT_TORQUE_SCALE_NM)
        np.testing.assert_array_equal(obs_d, obs_u)
        assert r_d == r_u


def test_delay_wrapper_works_on_any_box_env():
    """By hand on Pendulum (dt = 0.05 s): 0.1 s is 2 steps; same shifted-copy property."""
    base = gymnasium.make("Pendulum-v1")
    env = InputDelay(gymnasium.make("Pendulum-v1"), delay_s=0.1, observe_in_flight=True)
    assert env.delay_steps == 2 and env.observation_space.shape == (3 + 2,)
    actions = np.random.default_rng(0).uniform(-2, 2, size=(20, 1)).astype(np.float32)
    shifted = np.concatenate([np.zeros((2, 1), dtype=np.float32), actions])[:20]
    obs, _ = env.reset(seed=1)
    obs_b, _ = base.reset(seed=1)
    np.testing.assert_array_equal(obs[:3], obs_b)
    for k in range(20):
        obs, r, *_ = env.step(actions[k])
        obs_b, r_b, *_ = base.step(shifted[k])
        np.testing.assert_array_equal(obs[:3], obs_b)
        np.testing.assert_array_equal(obs[3:], np.concatenate([np.zeros((2, 1)), actions[: k + 1]])[-2:].ravel())
        assert r == r_b
    # wrapped by hand, the wrapper is part of the spec and make() re-applies it
    assert env.spec.additional_wrappers[-1].kwargs == {"delay_s": 0.1, "control_dt": None, "observe_in_flight": True}
    rebuilt = gymnasium.make(env.spec)
    assert isinstance(rebuilt, InputDelay) and rebuilt.delay_steps == 2


def test_delay_wrapper_pre_history():
    env = gymnasium.make(ENV_ID, delay=0.003)
    history = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]])
    env.reset(seed=0, options={"action_history": history, "initial": "paper"})
    applied = [env.step(np.zeros(3))[4]["action_applied"] for _ in range(4)]
    np.testing.assert_array_equal(applied, np.r_[history, np.zeros((1, 3))])
    with pytest.raises(ValueError, match=r"action_history must have shape \(3, 3\)"):
        env.reset(options={"action_history": np.zeros((2, 3))})


# -- one physics path: the env reproduces quadattitude.simulate --------------------------


def _drive(env, policy, options):
    """Run ``policy`` in ``env`` to the episode's end; the arrays of a Trajectory."""
    scale = env.unwrapped.torque_scale_Nm
    obs, info = env.reset(options=options)
    policy.reset()
    t, R, omega, cmd, applied = [info["t_s"]], [], [], [], []
    while True:
        action = policy(obs)
        Rk, wk = state_from_observation(obs)
        R.append(Rk)
        omega.append(wk)
        cmd.append(action * scale)
        obs, _, terminated, truncated, info = env.step(action)
        applied.append(info["torque_applied_Nm"])
        t.append(info["t_s"])
        if terminated or truncated:
            break
    Rk, wk = state_from_observation(obs)
    R.append(Rk)
    omega.append(wk)
    return np.array(t), np.array(R), np.array(omega), np.array(cmd), np.array(applied), terminated


PATHS = [
    pytest.param("lee", Lee, 0.1, 1.0, {}, id="lee-0.1s"),
    pytest.param("predictor", Predictor, 0.1, 1.0, {}, id="predictor-0.1s"),
    pytest.param("predictor", Predictor, 0.1, 1.0, {"inertia_scale": 1.2}, id="predictor-0.1s-plant-1.2I"),
    pytest.param("predictor-omega", PredictorOmega, 0.05, 1.0, {}, id="predictor-omega-0.05s"),
    pytest.param("lee", Lee, 0.0, 0.5, {}, id="lee-undelayed"),
]


@pytest.mark.parametrize(("name", "cls", "delay", "horizon", "env_kwargs"), PATHS)
def test_env_reproduces_simulate(name, cls, delay, horizon, env_kwargs):
    plant = PAPER_INERTIA * env_kwargs.get("inertia_scale", 1.0)
    traj = quadattitude.simulate(name, delay=delay, horizon=horizon, inertia=plant)
    n = round(horizon / 0.001)
    env = gymnasium.make(ENV_ID, delay=delay, max_episode_steps=n, **env_kwargs)
    controller = cls() if cls is Lee else cls(delay_model=delay)
    t, R, omega, cmd, applied, terminated = _drive(env, ControllerPolicy(controller), {"initial": "paper"})
    assert not terminated and not traj.diverged
    # exact: the same MJCF, the same mj_step (mujoco.batch steps each row with it), the
    # same quaternion -> matrix kernel, and action = torque / 4 N m is exact in binary
    np.testing.assert_array_equal(t, traj.t)
    np.testing.assert_array_equal(R, traj.R)
    np.testing.assert_array_equal(omega, traj.omega)
    np.testing.assert_array_equal(cmd, traj.torque_cmd[:n])
    np.testing.assert_array_equal(applied, traj.torque_applied[:n])


def test_divergence_terminates_where_simulate_stops():
    traj = quadattitude.simulate("lee", delay=0.1, horizon=10.0)
    assert traj.diverged
    env = gymnasium.make(ENV_ID, delay=0.1)
    t, R, omega, _, _, terminated = _drive(env, ControllerPolicy(Lee()), {"initial": "paper"})
    assert terminated and t[-1] == traj.t[-1] < 10.0
    np.testing.assert_array_equal(R, traj.R)
    np.testing.assert_array_equal(omega, traj.omega)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(3))


def test_step_mujoco_rejects_ends_the_episode(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    env = AttitudeEnv(torque_scale_Nm=1e12)  # beyond MuJoCo's 1e10 limit on ctrl
    obs0, _ = env.reset(options={"initial": "paper"})
    obs, _, terminated, truncated, info = env.step([1.0, 0.0, 0.0])
    assert terminated and not truncated and info["diverged"]
    assert "mjWARN_BADCTRL" in info["mujoco_warning"]
    np.testing.assert_array_equal(obs, obs0)  # the last state MuJoCo accepted


def test_vector_envs_sync_async_and_native_agree():
    results = {}
    for mode in ("sync", "async", "vector_entry_point"):
        envs = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, delay=0.05)
        policy = ControllerPolicy(Predictor(delay_model=0.05))
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 12)
        policy.reset()
        trace = [obs]
        for _ in range(20):
            action = policy(obs)
            assert action.shape == (2, 3)
            obs, reward, terminated, truncated, _ = envs.step(action)
            trace.append(obs)
            assert reward.shape == (2,) and not terminated.any() and not truncated.any()
        envs.close()
        results[mode] = np.array(trace)
    np.testing.assert_array_equal(results["sync"], results["async"])
    np.testing.assert_array_equal(results["sync"], results["vector_entry_point"])
    assert not np.array_equal(results["sync"][:, 0], results["sync"][:, 1])


# -- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize("action", [[0.0, 0.0], [[0.0, 0.0, 0.0]], [np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], "abc"])
@pytest.mark.parametrize("delay", [0.0, 0.1])
def test_bad_actions_raise(action, delay):
    env = gymnasium.make(ENV_ID, delay=delay)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must (have shape \(3,\)|be finite|be a numeric array)"):
        env.step(action)
    raw = AttitudeEnv()
    raw.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must (have shape \(3,\)|be finite|be a numeric array)"):
        raw.step(action)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        AttitudeEnv().step(np.zeros(3))


@pytest.mark.parametrize("delay", [0.0005, 0.1004, -0.1, float("nan"), float("inf"), "0.1", True])
def test_bad_delay_has_the_core_message(delay):
    core = _core_error(quadattitude.simulate, "lee", delay=delay, horizon=0.01)
    assert _core_error(gymnasium.make, ENV_ID, delay=delay) == core
    assert _core_error(InputDelay, AttitudeEnv(), delay_s=delay) == core


@pytest.mark.parametrize(
    "inertia",
    [[0.1, 0.1, 0.3], [-0.1, 0.1, 0.1], [0.1, np.inf, 0.1], [0.1, 0.1], np.ones((3, 3)), "heavy"],
)
def test_bad_inertia_has_the_core_message(inertia):
    core = _core_error(quadattitude.simulate, "lee", delay=0.0, horizon=0.01, inertia=inertia)
    assert _core_error(gymnasium.make, ENV_ID, inertia=inertia) == core


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"torque_scale_Nm": 0.0}, "torque_scale_Nm must be a positive finite number"),
        ({"torque_scale_Nm": np.nan}, "torque_scale_Nm must be a positive finite number"),
        ({"torque_scale_Nm": "4"}, "torque_scale_Nm must be a positive number"),
        ({"rate_weight": -1.0}, "rate_weight must be a non-negative finite number"),
        ({"torque_weight": np.inf}, "torque_weight must be a non-negative finite number"),
        ({"init_max_angle_rad": 4.0}, r"init_max_angle_rad must be in \[0, 3.14159\] rad"),
        ({"init_max_rate_rad_s": 150.0}, r"init_max_rate_rad_s must be in \[0, 100\] rad/s"),
        ({"inertia_scale": 0.0}, "inertia_scale must be a positive number"),
        ({"inertia_scale": [1.0, 1.0, 3.0]}, "inertia \\* inertia_scale = .* breaks the triangle inequality"),
        ({"render_mode": "depth_array"}, r"render_mode must be None or one of \['rgb_array'\]"),
        ({"width": 0}, "width must be a positive integer"),
        ({"render_mode": "rgb_array", "camera": "nope"}, "camera 'nope' is not in scene.xml; cameras: chase"),
        ({"observe_in_flight": "yes"}, "observe_in_flight must be True or False"),
    ],
)
def test_bad_kwargs_are_rejected_at_construction(kwargs, message):
    # the registered entry point; gymnasium.make passes the error through unchanged
    with pytest.raises(ValueError, match=message):
        make_attitude_env(**kwargs)


def test_gain_style_bounds_match_the_core():
    assert _core_error(make_attitude_env, torque_scale_Nm=-1.0) == _core_error(
        quadattitude._validate.gain, -1.0, "torque_scale_Nm"
    )


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"inital": "paper"}, r"unknown reset option\(s\) \['inital'\]"),
        ({"initial": "lee"}, "options\\['initial'\\] must be 'random' or 'paper'"),
        ({"initial": "paper", "max_angle_rad": 0.1}, "do not apply to initial='paper'"),
        ({"max_angle_rad": -0.1}, "max_angle_rad must be a non-negative finite number"),
        ({"omega0": [0.0, 0.0]}, r"omega0 must have shape \(3,\)"),
        ({"omega0": [200.0, 0.0, 0.0]}, "the episode would start diverged"),
    ],
)
def test_bad_reset_options(options, message):
    env = AttitudeEnv()
    with pytest.raises(ValueError, match=message):
        env.reset(options=options)


def test_bad_initial_attitude_has_the_core_message():
    R0 = np.diag([1.0, 1.0, -1.0])  # a reflection
    core = _core_error(quadattitude.simulate, "lee", delay=0.0, horizon=0.01, R0=R0)
    assert _core_error(AttitudeEnv().reset, options={"R0": R0}) == core


# -- rendering -------------------------------------------------------------------------------


@pytest.mark.slow
def test_rendered_frame_shows_the_attitude(tmp_path, gl_backend, python_subprocess):
    backend = gl_backend
    # MUJOCO_GL is read when mujoco is first imported, so render in a fresh interpreter
    out = tmp_path / "frames.npy"
    proc = python_subprocess(
        f"""
        import warnings
        import numpy as np, gymnasium
        from gymnasium.utils.env_checker import check_env
        from quadattitude.env import ENV_ID, register_envs
        register_envs()
        warnings.simplefilter("error")
        check_env(gymnasium.make(ENV_ID, render_mode="rgb_array").unwrapped)  # with its render checks
        env = gymnasium.make(ENV_ID, render_mode="rgb_array")
        env.reset(options={{"R0": np.eye(3), "omega0": [0.0, 0.0, 0.0]}})
        level = env.render()
        env.reset(options={{"initial": "paper"}})
        paper = env.render()
        env.close()
        env.close()
        np.save({str(out)!r}, np.stack([level, paper]))
        """,
        MUJOCO_GL=backend,
    )
    assert proc.returncode == 0, proc.stderr
    level, paper = np.load(out)
    assert level.shape == (480, 640, 3) and level.dtype == np.uint8
    for frame in (level, paper):
        assert frame.std() > 10  # not blank: floor, sky, airframe
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 100
        red = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
        assert red.sum() > 50  # the body's x axis is drawn
    # the body x axis points along scenario x when level and straight down at R(0) (90 deg about y)
    assert np.abs(level.astype(int) - paper.astype(int)).max() > 100
    red_rows = [np.nonzero((f[..., 0] > 150) & (f[..., 1] < 80) & (f[..., 2] < 80))[0] for f in (level, paper)]
    assert np.ptp(red_rows[1]) > 2 * np.ptp(red_rows[0])


def test_render_without_mode_warns_and_returns_none():
    env = AttitudeEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None

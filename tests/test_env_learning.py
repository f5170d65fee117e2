"""The env for learning: control period, float32, the training id, per-env reset.

- ``control_period_s = k ms`` stepped once equals the 1 ms env stepped k times, exactly,
  with the delay still on the 1 ms grid (a shifted copy of the issued actions);
- float32 spaces pass Gymnasium's checker (and Stable-Baselines3's when it is installed)
  without a warning;
- ``ControllerPolicy.after_step`` resets each sub-env's controller at its autoreset, so a
  vector env's rows equal single-env runs, in both autoreset modes.
"""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from quadattitude import Predictor
from quadattitude.env import ENV_ID, TRAIN_ENV_ID, TRAIN_KWARGS, ControllerPolicy, make_attitude_env


def _actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.3, 0.3, size=(n, 3))


@pytest.mark.parametrize("k", [1, 3, 10])
@pytest.mark.parametrize("delay", [0.0, 0.007, 0.1])
def test_a_control_period_of_k_ms_is_k_one_ms_steps(k, delay):
    held = make_attitude_env(delay=delay, control_period_s=k * 1e-3, reward_scale=0.5) if k > 1 else make_attitude_env(delay=delay)
    fine = make_attitude_env(delay=delay)
    obs_h, _ = held.reset(seed=7)
    obs_f, _ = fine.reset(seed=7)
    np.testing.assert_array_equal(obs_h, obs_f)
    issued, applied = [], []
    for a in _actions(40):
        obs_h, r_h, term_h, trunc_h, info_h = held.step(a)
        total = 0.0
        for _ in range(k):
            obs_f, r_f, term_f, trunc_f, info_f = fine.step(a)
            total += r_f
            issued.append(info_f["action_issued"])
            applied.append(info_f["action_applied"])
        np.testing.assert_array_equal(obs_h, obs_f)
        assert r_h == (0.5 * total if k > 1 else total)
        assert info_h["t_s"] == info_f["t_s"] and (term_h, trunc_h) == (term_f, trunc_f)
        if k > 1:
            assert info_h["substeps"] == k
    # the delay is exact on the 1 ms grid whatever k: applied = issued shifted by D / 1 ms
    n = round(delay / 1e-3)
    issued, applied = np.array(issued), np.array(applied)
    np.testing.assert_array_equal(applied[n:], issued[: len(issued) - n])
    np.testing.assert_array_equal(applied[:n], 0.0)


def test_decisions_in_flight_are_the_last_ceil_d_over_t_actions():
    env = make_attitude_env(delay=0.025, control_period_s=0.01, observe_in_flight=True)
    assert env.decisions_in_flight == 3  # ceil(25 / 10)
    assert env.observation_space.shape == (12 + 9,)
    obs, _ = env.reset(seed=1)
    np.testing.assert_array_equal(obs[12:], 0.0)
    acts = _actions(5, 3)
    for j, a in enumerate(acts):
        obs, *_ = env.step(a)
        expect = np.zeros((3, 3))
        last = acts[max(0, j - 2) : j + 1]
        expect[3 - len(last) :] = last
        np.testing.assert_array_equal(obs[12:], expect.ravel())
        # and they determine the 1 ms queue of the delay line: each decision held 10 ms
        queue = env.get_wrapper_attr("in_flight")()
        held = np.repeat(expect, 10, axis=0)[-25:]
        np.testing.assert_array_equal(queue, held)


def test_float32_passes_gymnasiums_checker_without_warnings():
    for kwargs in ({"dtype": "float32"}, {"dtype": "float32", "observe_in_flight": True, "delay": 0.01}, dict(TRAIN_KWARGS)):
        env = gymnasium.make(ENV_ID, **kwargs)
        assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
        obs, _ = env.reset(seed=0)
        assert obs.dtype == np.float32
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, skip_render_check=True)
            # the learner sees the wrapped env (delay, period, in-flight decisions): checked
            # too, with only the checker's notice that it is wrapped let through
            warnings.filterwarnings("ignore", message=".*is different from the unwrapped version.*")
            check_env(env, skip_render_check=True)
        env.close()


@pytest.mark.slow
def test_float32_passes_stable_baselines3s_checker_without_warnings():
    checker = pytest.importorskip("stable_baselines3.common.env_checker", reason="Stable-Baselines3 is optional (pip install '.[rl]')")
    for env in (gymnasium.make(TRAIN_ENV_ID).unwrapped, gymnasium.make(TRAIN_ENV_ID)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warnings.filterwarnings("ignore", message=".*is different from the unwrapped version.*")
            checker.check_env(env, warn=True, skip_render_check=True)


def test_the_training_id():
    env = gymnasium.make(TRAIN_ENV_ID)
    assert env.spec.max_episode_steps == 300 and env.spec.kwargs["control_period_s"] == 0.01
    assert env.observation_space.shape == (12 + 30,)  # D = 0.1 s: 10 decisions of 10 ms in flight
    returns, angles = [], []
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        angles.append(info["attitude_error_rad"])
        ret, done, steps = 0.0, False, 0
        while not done:
            obs, r, term, trunc, info = env.step(np.zeros(3, np.float32))
            ret += r
            steps += 1
            done = term or trunc
        assert steps == 300 and info["t_s"] == pytest.approx(3.0)
        returns.append(ret / steps)
    # bounded starts; the reward is the mean over the 10 ms of -(Psi + w |Omega|^2): O(1)
    assert max(angles) <= math.pi / 3 + 1e-9
    assert all(-3.0 < r < 0.0 for r in returns)


def _vector_trace(mode, n_steps, lengths):
    envs = gymnasium.vector.SyncVectorEnv(
        [lambda n=n: gymnasium.wrappers.TimeLimit(make_attitude_env(delay=0.02), n) for n in lengths],
        autoreset_mode=mode,
    )
    policy = ControllerPolicy(Predictor(delay_model=0.02))
    obs, _ = envs.reset(seed=[11, 12])
    policy.reset()
    actions = []
    for _ in range(n_steps):
        a = policy(obs)
        actions.append(a)
        obs, _, term, trunc, _ = envs.step(a)
        policy.after_step(term, trunc, envs.metadata["autoreset_mode"])
    envs.close()
    return np.array(actions)


def _single_trace(seed, length, n_episodes):
    """Each episode of one env with a fresh predictor: the actions, per episode."""
    env = make_attitude_env(delay=0.02)
    out = []
    for e in range(n_episodes):
        obs, _ = env.reset(seed=seed if e == 0 else None)
        ctrl = ControllerPolicy(Predictor(delay_model=0.02))
        acts = []
        for _ in range(length):
            a = ctrl(obs)
            acts.append(a)
            obs, *_ = env.step(a)
        out.append(np.array(acts))
    return out


@pytest.mark.parametrize("mode", [gymnasium.vector.AutoresetMode.NEXT_STEP, gymnasium.vector.AutoresetMode.SAME_STEP])
def test_controller_policy_resets_each_sub_env_at_its_autoreset(mode):
    lengths = (30, 45)  # the sub-envs end at different steps
    vec = _vector_trace(mode, 100, lengths)
    for i, (seed, n) in enumerate(zip((11, 12), lengths)):
        episodes = _single_trace(seed, n, 5)
        step, e = 0, 0
        while step < len(vec):
            ref = episodes[e]
            take = min(n, len(vec) - step)
            np.testing.assert_array_equal(vec[step : step + take, i], ref[:take])
            step += take
            if mode == gymnasium.vector.AutoresetMode.NEXT_STEP and step < len(vec):
                step += 1  # the step whose action the env ignores while it resets
            e += 1
        assert e >= 2  # at least one autoreset was crossed


def _tiny_policy_dir(tmp_path):
    """A small PPO policy (untrained, with observation statistics from a few steps) saved as
    benchmarks/train_sb3.py saves one."""
    sb3 = pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is optional (pip install '.[rl]')")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_vec_env(TRAIN_ENV_ID, n_envs=1, seed=0), gamma=0.98)
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=32, seed=0, policy_kwargs={"net_arch": [16]})
    model.learn(total_timesteps=64)  # a few steps: non-trivial statistics and weights
    from quadattitude.controllers.sb3 import save_policy

    probe = gymnasium.make(TRAIN_ENV_ID)
    save_policy(model, venv.obs_rms.mean, venv.obs_rms.var, venv.epsilon, venv.clip_obs, tmp_path, {
        "control_period_s": 0.01, "decisions_in_flight": probe.get_wrapper_attr("decisions_in_flight"),
        "torque_scale_Nm": probe.unwrapped.torque_scale_Nm,
    })
    return model, venv


@pytest.mark.slow
def test_an_sb3_policy_acts_in_simulate_exactly_as_in_its_training_env(tmp_path):
    model, venv = _tiny_policy_dir(tmp_path)
    import quadattitude as qa

    env = gymnasium.make(TRAIN_ENV_ID)
    obs, info = env.reset(seed=5)
    R0, w0 = info["R_true"], info["omega_body_true"]
    torques = []
    for _ in range(50):  # 0.5 s
        norm = venv.normalize_obs(obs[None])
        action, _ = model.predict(norm.astype(np.float32), deterministic=True)
        obs, *_ , info = env.step(action[0])
        torques.append(info["torque_applied_Nm"])  # the last 1 ms step's: the decision 100 ms ago
    traj = qa.simulate(f"sb3:{tmp_path}", 0.1, 0.5, R0=R0, omega0=w0)
    # the same decisions, held 10 ms and delayed 100 ms on the 1 ms grid: the same flight
    np.testing.assert_array_equal(traj.torque_applied[9:500:10], np.array(torques))
    np.testing.assert_array_equal(traj.R[-1], info["R_true"])
    assert np.abs(traj.torque_cmd).max() > 0  # the policy does act


def test_the_training_spec_rebuilds_the_same_env():
    env = gymnasium.make(TRAIN_ENV_ID)
    again = gymnasium.make(env.spec)
    assert again.spec.kwargs == env.spec.kwargs and again.spec.max_episode_steps == 300
    a, _ = env.reset(seed=3)
    b, _ = again.reset(seed=3)
    for act in _actions(20, 9).astype(np.float32):
        a, ra, *_ = env.step(act)
        b, rb, *_ = again.step(act)
        np.testing.assert_array_equal(a, b)
        assert ra == rb


@pytest.mark.slow
def test_an_sb3_policy_runs_in_a_forked_sweep(tmp_path):
    # the parent builds the controller to check it (torch loads there): forked workers
    # must not inherit a torch thread pool, which deadlocks them
    _tiny_policy_dir(tmp_path)
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "quadattitude.cli", "sweep", "--controllers", f"lee,sb3:{tmp_path}", "--delays", "0.1",
                          "--inertia-scales", "1", "--initial", "random:4", "--horizon", "1", "--jobs", "2", "--out", str(tmp_path / "s"),
                          "--quiet"], capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    from quadattitude.harness.store import read_results

    rows = list(read_results(tmp_path / "s" / "results.csv"))
    assert len(rows) == 8 and {r["controller"] for r in rows} == {"lee", f"sb3:{tmp_path}"}


def test_the_infos_psi_and_theta_are_so3s_exactly():
    from quadattitude.so3 import attitude_error_angle, psi

    env = make_attitude_env(delay=0.0)
    for seed in range(20):
        _, info = env.reset(seed=seed)
        for a in _actions(3, seed):
            _, _, _, _, info = env.step(a)
            assert info["psi"] == float(psi(info["R_true"]))
            assert info["attitude_error_rad"] == float(attitude_error_angle(info["R_true"]))

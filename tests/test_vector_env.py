"""The native vector env: Gymnasium's vector API, and every sub-env the single env, bit for bit.

- ``make_vec`` returns :class:`AttitudeVectorEnv` from the registered vector entry point;
- against ``make_vec(..., "sync")`` (Gymnasium's own loop over single envs) every array of
  every step is equal, info included, across autoresets, in both autoreset modes, in scenarios
  with noise, gusts, rotors, a motor lag and a varying delay, with held decisions and with
  the commands in flight observed, on divergence too;
- the rows-level restarts the vector env is built on (delay line, varying delay, plant) are
  exactly a fresh start;
- bad input: one ``ValueError`` naming the argument and no state changed; a non-finite action
  ends its sub-env only.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import quadattitude  # noqa: F401  (registers the ids)
from quadattitude import Predictor
from quadattitude.sim.delay import DelayLine, JitterDelayLine
from quadattitude.env import ENV_ID, TRAIN_ENV_ID, ControllerPolicy
from quadattitude.env.vector import MAX_NUM_ENVS, AttitudeVectorEnv
from quadattitude.plant import BatchPlant
from quadattitude.plant.params import episode_seed
from quadattitude.plant.scenario import scenario


def _same(a, b, where=""):
    """a equals b: dicts key for key, tuples item for item, arrays in shape, dtype and every bit."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, sorted(set(a) ^ set(b)) if isinstance(b, dict) else b)
        for k in a:
            _same(a[k], b[k], f"{where}/{k}")
        return
    if isinstance(a, tuple):  # what reset and step return
        assert isinstance(b, tuple) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, (where, a.shape, b.shape)
    if a.dtype == object or b.dtype == object:
        for x, y in zip(a.ravel(), b.ravel()):
            if isinstance(x, (dict, np.ndarray)):
                _same(x, y, where + "[]")
            else:
                assert x == y, (where, x, y)
        return
    assert a.dtype == b.dtype, (where, a.dtype, b.dtype)
    # every bit: -0.0 is not 0.0 here, and a NaN must be the same NaN
    assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), (where, a, b)


def _pair(env_id, n, mode, **kwargs):
    native = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs)
    sync = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs)
    return native, sync


def _compare(env_id, n, steps, mode=AutoresetMode.NEXT_STEP, actions=None, seed=3, **kwargs):
    """Step the native and the sync vector env alike; return the episodes that ended."""
    native, sync = _pair(env_id, n, mode, **kwargs)
    _same(native.reset(seed=seed), sync.reset(seed=seed), "reset")
    rng = np.random.default_rng(0)
    ended = 0
    for t in range(steps):
        a = (0.3 * rng.uniform(-1, 1, (n, 3))).astype(native.single_action_space.dtype) if actions is None else actions(t)
        out = native.step(a)
        _same(out, sync.step(a), f"step {t}")
        ended += int(np.sum(out[2] | out[3]))
    native.close()
    sync.close()
    return ended


def _diverging(n, torque, dtype=np.float64):
    """Sub-envs 0, 2, ... push hard (they diverge within the episode), the others gently."""
    return lambda t: (np.where(np.arange(n)[:, None] % 2 == 0, torque, 0.01) * np.ones((n, 3))).astype(dtype)


NEXT, SAME = AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP
CASES = {
    "benchmark id, truncations": (ENV_ID, 3, 400, NEXT, None, {"delay": 0.02, "max_episode_steps": 150}),
    "training id (held decisions, in flight, float32)": (TRAIN_ENV_ID, 4, 300, NEXT, None, {"max_episode_steps": 120}),
    "training id, same step": (TRAIN_ENV_ID, 4, 200, SAME, None, {"max_episode_steps": 90}),
    "realistic (rotors, lag, noise, gusts, varying delay)": (ENV_ID, 3, 500, NEXT, None,
                                                             {"scenario": "realistic", "delay": 0.03, "max_episode_steps": 200}),
    "realistic, training id": (TRAIN_ENV_ID, 3, 150, SAME, None, {"scenario": "realistic", "max_episode_steps": 60}),
    "noisy IMU, same step": (ENV_ID, 3, 400, SAME, None, {"scenario": "noisy-imu", "delay": 0.01, "max_episode_steps": 170}),
    "gusts, no delay": (ENV_ID, 2, 300, NEXT, None, {"scenario": "gusty", "delay": 0.0, "max_episode_steps": 130}),
    "1 ms commands in flight observed": (ENV_ID, 3, 300, NEXT, None, {"observe_in_flight": True, "delay": 0.005, "max_episode_steps": 100}),
    "varying delay, float32": (ENV_ID, 3, 300, NEXT, None, {"scenario": "jitter", "dtype": "float32", "max_episode_steps": 130}),
    "divergence": (ENV_ID, 4, 250, NEXT, _diverging(4, 500.0), {"delay": 0.0}),
    "divergence, same step": (ENV_ID, 3, 250, SAME, _diverging(3, 800.0), {"delay": 0.002}),
    "divergence within a held decision": (TRAIN_ENV_ID, 4, 50, NEXT, _diverging(4, 300.0, np.float32), {}),
    "motor lag": (ENV_ID, 2, 250, NEXT, None, {"scenario": "motor-lag", "delay": 0.01, "max_episode_steps": 100}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_sub_env_is_the_single_env_bit_for_bit(case):
    env_id, n, steps, mode, actions, kwargs = CASES[case]
    ended = _compare(env_id, n, steps, mode, actions, **kwargs)
    assert ended >= n  # every case crosses autoresets


def test_make_vec_returns_the_native_env_from_the_vector_entry_point():
    for env_id in (ENV_ID, TRAIN_ENV_ID):
        for mode in (None, "vector_entry_point"):
            env = gymnasium.make_vec(env_id, num_envs=5, vectorization_mode=mode)
            assert isinstance(env.unwrapped, AttitudeVectorEnv)
            single = gymnasium.make(env_id)
            assert env.single_observation_space == single.observation_space
            assert env.single_action_space == single.action_space
            assert env.observation_space.shape == (5,) + single.observation_space.shape
            assert env.action_space.shape == (5, 3)
            assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
            assert env.unwrapped.max_episode_steps == gymnasium.spec(env_id).max_episode_steps
            obs, info = env.reset(seed=0)
            assert obs.shape == env.observation_space.shape and obs.dtype == single.observation_space.dtype
            assert env.observation_space.contains(obs)
            assert set(info) == {"t_s", "R_true", "omega_body_true", "psi", "attitude_error_rad", "rate_norm_rad_s"} | {
                "_" + k for k in ("t_s", "R_true", "omega_body_true", "psi", "attitude_error_rad", "rate_norm_rad_s")}
            env.close()


def test_sub_env_i_with_seed_s_follows_the_single_env_across_an_autoreset():
    vec = gymnasium.make_vec(ENV_ID, num_envs=3, delay=0.01, max_episode_steps=40)
    single = gymnasium.make(ENV_ID, delay=0.01, max_episode_steps=40)
    vobs, _ = vec.reset(seed=[4, 9, 5])
    sobs, _ = single.reset(seed=9)
    rng = np.random.default_rng(1)
    resets = 0
    for _ in range(130):
        np.testing.assert_array_equal(vobs[1], sobs)
        a = rng.uniform(-0.5, 0.5, (3, 3))
        vobs, vr, vterm, vtrunc, _ = vec.step(a)
        sobs, sr, sterm, strunc, _ = single.step(a[1])
        assert (vr[1], vterm[1], vtrunc[1]) == (sr, sterm, strunc)
        if sterm or strunc:  # next_step: the vector env resets it at the next call, ignoring that action
            np.testing.assert_array_equal(vobs[1], sobs)
            vobs, vr, *_ = vec.step(rng.uniform(-0.5, 0.5, (3, 3)))
            sobs, _ = single.reset()
            assert vr[1] == 0.0
            resets += 1
    assert resets >= 2


def test_reset_mask_resets_only_those_sub_envs_as_sync_does():
    native, sync = _pair(ENV_ID, 4, AutoresetMode.DISABLED, delay=0.01, scenario="noisy-imu", max_episode_steps=50)
    _same(native.reset(seed=1), sync.reset(seed=1))
    rng = np.random.default_rng(2)
    done = np.zeros(4, dtype=bool)
    for t in range(160):
        if done.any():
            _same(native.reset(options={"reset_mask": done.copy()}), sync.reset(options={"reset_mask": done.copy()}), f"reset {t}")
        a = rng.uniform(-0.5, 0.5, (4, 3))
        out = native.step(a)
        _same(out, sync.step(a), f"step {t}")
        done = out[2] | out[3]
    while not done.any():
        out = native.step(np.zeros((4, 3)))
        done = out[2] | out[3]
    with pytest.raises(RuntimeError, match="autoreset_mode disabled"):
        native.step(np.zeros((4, 3)))  # the sub-envs that ended at the last step were not reset


def test_per_sub_env_starts_and_pre_histories():
    n, delay = 3, 0.004
    R0 = np.stack([np.eye(3), np.diag([1.0, -1.0, -1.0]), np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])])
    omega0 = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]])
    history = np.random.default_rng(0).uniform(-1, 1, (n, 4, 3))
    vec = gymnasium.make_vec(ENV_ID, num_envs=n, delay=delay)
    obs, _ = vec.reset(seed=0, options={"R0": R0, "omega0": omega0, "action_history": history})
    for i in range(n):
        single = gymnasium.make(ENV_ID, delay=delay)
        sobs, _ = single.reset(seed=i, options={"R0": R0[i], "omega0": omega0[i], "action_history": history[i]})
        np.testing.assert_array_equal(obs[i], sobs)
    a = np.zeros((n, 3))
    for _ in range(6):
        _, _, _, _, info = vec.step(a)
    # the pre-history comes out first, then the issued (zero) actions: a shifted copy
    np.testing.assert_array_equal(info["action_applied"], np.zeros((n, 3)))


def test_a_controller_policy_on_the_native_env_gives_each_sub_env_a_single_envs_actions():
    n, length = 3, 35
    vec = gymnasium.make_vec(ENV_ID, num_envs=n, delay=0.02, max_episode_steps=length)
    policy = ControllerPolicy(Predictor(delay_model=0.02))
    obs, _ = vec.reset(seed=20)
    policy.reset()
    actions = []
    for _ in range(100):
        a = policy(obs)
        actions.append(a)
        obs, _, term, trunc, _ = vec.step(a)
        policy.after_step(term, trunc, vec.metadata["autoreset_mode"])
    actions = np.array(actions)
    for i in range(n):
        env = gymnasium.make(ENV_ID, delay=0.02, max_episode_steps=length)
        step = 0
        for e in range(3):
            sobs, _ = env.reset(seed=20 + i if e == 0 else None)
            ctrl = ControllerPolicy(Predictor(delay_model=0.02))
            for _ in range(length):
                if step >= len(actions):
                    break
                a = ctrl(sobs)
                np.testing.assert_array_equal(actions[step, i], a)
                sobs, *_ = env.step(a)
                step += 1
            step += 1  # next_step: the call whose action the env ignores while it resets


# -- the rows-level restarts the vector env stands on ------------------------------------------


def test_a_delay_line_row_restarted_mid_stream_is_a_fresh_line():
    rng = np.random.default_rng(0)
    line = DelayLine([0.003, 0.003], control_dt=0.001, n_inputs=2, batch_size=2)
    for _ in range(7):
        line.push(rng.uniform(-1, 1, (2, 2)))
    line.reset_rows(np.array([False, True]))
    fresh = DelayLine(0.003, control_dt=0.001, n_inputs=2)
    for _ in range(10):
        u = rng.uniform(-1, 1, (2, 2))
        np.testing.assert_array_equal(line.push(u)[1], fresh.push(u[1]))


def test_a_varying_delay_row_restarted_mid_stream_is_a_fresh_line():
    line = JitterDelayLine(2, 9, 0.7, n_inputs=1, batch_size=3)
    line.reset([np.random.default_rng(s) for s in range(3)])
    rng = np.random.default_rng(5)
    for _ in range(1500):  # past one chunk of uniforms
        line.push(rng.uniform(-1, 1, (3, 1)))
    line.reset_rows(np.array([True, False, False]), [np.random.default_rng(42)])
    fresh = JitterDelayLine(2, 9, 0.7, n_inputs=1, batch_size=1)
    fresh.reset([np.random.default_rng(42)])
    for _ in range(2500):
        u = rng.uniform(-1, 1, (3, 1))
        np.testing.assert_array_equal(line.push(u)[0], fresh.push(u[:1])[0])
        assert line.applied_lag_steps[0] == fresh.applied_lag_steps[0]


def test_a_plant_row_restarted_mid_episode_is_a_fresh_plant():
    params = scenario("realistic").plant_params()
    q0 = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    w0 = np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 0.5]])
    plant = BatchPlant([params, params])
    plant.reset(q0, w0, [episode_seed(1, 0), episode_seed(2, 0)])
    fresh = BatchPlant(params)
    u = np.array([[0.01, -0.02, 0.005]] * 2)
    for _ in range(1300):  # past one chunk of noise
        plant.sense()
        plant.actuate(u)
        plant.step()
    plant.reset_rows(np.array([False, True]), q0[1:], w0[1:], [episode_seed(7, 0)])
    plant.sense(np.array([False, True]))
    fresh.reset(q0[1:], w0[1:], [episode_seed(7, 0)])
    fresh.sense()
    for _ in range(1200):
        np.testing.assert_array_equal(plant.R_measured[1], fresh.R_measured[0])
        np.testing.assert_array_equal(plant.omega_measured[1], fresh.omega_measured[0])
        np.testing.assert_array_equal(plant.actuate(u)[1], fresh.actuate(u[:1])[0])
        plant.step()
        fresh.step()
        plant.sense()
        fresh.sense()
    np.testing.assert_array_equal(plant.R[1], fresh.R[0])


# -- bad input ------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, -1, MAX_NUM_ENVS + 1, 10**9, 2.5, True, "4"])
def test_num_envs_zero_or_absurd_is_refused_naming_it(value):
    with pytest.raises(ValueError, match="num_envs must be an integer"):
        AttitudeVectorEnv(value)


def test_a_bad_env_option_gets_the_single_envs_message():
    with pytest.raises(ValueError, match="delay") as vec_error:
        gymnasium.make_vec(ENV_ID, num_envs=2, delay=-0.1)
    with pytest.raises(ValueError) as single_error:
        gymnasium.make(ENV_ID, delay=-0.1)
    assert str(vec_error.value) == str(single_error.value)


@pytest.mark.parametrize("actions, why", [
    (np.zeros((3, 3)), r"shape \(4, 3\)"), (np.zeros((4, 2)), r"shape \(4, 3\)"), (np.zeros(12), r"shape \(4, 3\)"),
    (np.full((4, 3), "a"), "real array"), (np.zeros((4, 3), dtype=complex), "real array"),
    (np.zeros((4, 3), dtype=bool), "real array"), (np.full((4, 3), None), "real array"),
])
def test_wrong_actions_are_refused_before_any_state_changes(actions, why):
    env, twin = (gymnasium.make_vec(ENV_ID, num_envs=4, scenario="noisy-imu") for _ in range(2))
    _same(env.reset(seed=0), twin.reset(seed=0))
    with pytest.raises(ValueError, match=why):
        env.step(actions)
    a = np.full((4, 3), 0.1)
    _same(env.step(a), twin.step(a))


def test_a_non_finite_row_ends_only_its_sub_env():
    env, twin = (gymnasium.make_vec(ENV_ID, num_envs=3, delay=0.01, scenario="gusty") for _ in range(2))
    env.reset(seed=0)
    twin.reset(seed=0)
    a = np.full((3, 3), 0.1)
    bad = a.copy()
    bad[1, 2] = np.nan
    obs, reward, term, trunc, info = env.step(bad)
    tobs, treward, tterm, _, _ = twin.step(a)
    assert term.tolist() == [False, True, False] and not trunc.any()
    assert info["diverged_reason"][1] == "non-finite action" and info["_diverged_reason"].tolist() == [False, True, False]
    assert reward[1] == 0.0
    for i in (0, 2):  # the others go on as if nothing happened
        np.testing.assert_array_equal(obs[i], tobs[i])
        assert reward[i] == treward[i]
    obs, *_ = env.step(a)  # next_step: sub-env 1 starts again
    tobs, *_ = twin.step(a)
    for i in (0, 2):
        np.testing.assert_array_equal(obs[i], tobs[i])
    inf = a.copy()
    inf[0] = np.inf
    assert env.step(inf)[2].tolist() == [True, False, False]


@pytest.mark.parametrize("options, why", [
    ({"R0": np.stack([np.eye(3)] * 2)}, r"options\['R0'\] must have shape \(3, 3\) \(every sub-env\) or \(3, 3, 3\)"),
    ({"R0": np.stack([np.eye(3), np.eye(3), 2 * np.eye(3)])}, "R0"),
    ({"omega0": np.zeros((3, 2))}, "omega0"),
    ({"omega0": [[0, 0, 0], [0, 0, 0], [0, 0, 500.0]]}, "would start diverged"),
    ({"initial": "nope"}, "initial"),
    ({"action_history": np.zeros((2, 7, 3))}, "action_history"),
    ({"reset_mask": np.array([1, 0, 1])}, "reset_mask"),
    ({"reset_mask": np.zeros(3, dtype=bool)}, "reset_mask"),
    ({"bogus": 1}, "unknown reset option"),
])
def test_bad_reset_options_are_refused_before_any_state_changes(options, why):
    env, twin = (gymnasium.make_vec(ENV_ID, num_envs=3, delay=0.005) for _ in range(2))
    _same(env.reset(seed=0), twin.reset(seed=0))
    env.step(np.zeros((3, 3)))
    twin.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=why):
        env.reset(seed=5, options=options)
    a = np.full((3, 3), 0.2)
    _same(env.step(a), twin.step(a))


def test_a_seed_list_of_the_wrong_length_is_refused():
    env = gymnasium.make_vec(ENV_ID, num_envs=3)
    with pytest.raises(ValueError, match="a list of 3 ints"):
        env.reset(seed=[1, 2])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((3, 3)))


def test_the_sb3_adapter_is_sb3s_vec_env_semantics():
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is optional (pip install '.[rl]')")
    from stable_baselines3.common.vec_env import VecEnv

    from quadattitude.env.sb3_vec import make_sb3_vec_env

    venv = make_sb3_vec_env(TRAIN_ENV_ID, num_envs=3, seed=7, max_episode_steps=20)
    ref = gymnasium.make_vec(TRAIN_ENV_ID, num_envs=3, autoreset_mode="same_step", max_episode_steps=20)
    assert isinstance(venv, VecEnv)
    obs = venv.reset()
    robs, _ = ref.reset(seed=7)
    np.testing.assert_array_equal(obs, robs)
    a = np.full((3, 3), 0.05, dtype=np.float32)
    for t in range(25):
        obs, rewards, dones, infos = venv.step(a)
        robs, rrew, rterm, rtrunc, rinfo = ref.step(a)
        np.testing.assert_array_equal(obs, robs)
        np.testing.assert_array_equal(rewards, rrew.astype(np.float32))
        np.testing.assert_array_equal(dones, rterm | rtrunc)
        for i in np.flatnonzero(dones):
            np.testing.assert_array_equal(infos[i]["terminal_observation"], rinfo["final_obs"][i])
            assert infos[i]["TimeLimit.truncated"] is bool(rtrunc[i] and not rterm[i])
    assert t == 24 and venv.get_attr("render_mode") == [None] * 3


def test_render_gives_sub_env_0s_frame_as_the_single_env_renders_it(tmp_path, gl_backend):
    import os
    import subprocess
    import sys
    import textwrap

    out = tmp_path / "frames.npy"
    code = textwrap.dedent(f"""
        import numpy as np, gymnasium
        import quadattitude
        vec = gymnasium.make_vec(quadattitude.env.ENV_ID, num_envs=3, render_mode="rgb_array", width=96, height=64)
        single = gymnasium.make(quadattitude.env.ENV_ID, render_mode="rgb_array", width=96, height=64)
        vec.reset(seed=5)
        single.reset(seed=5)
        for _ in range(30):
            vec.step(np.full((3, 3), 0.2))
            single.step(np.full(3, 0.2))
        np.save({str(out)!r}, np.stack([vec.render(), single.render()]))
        vec.close()
        single.close()
    """)
    proc = subprocess.run([sys.executable, "-c", code], env={**os.environ, "MUJOCO_GL": gl_backend}, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    vec_frame, single_frame = np.load(out)
    assert vec_frame.shape == (64, 96, 3) and vec_frame.std() > 10
    np.testing.assert_array_equal(vec_frame, single_frame)

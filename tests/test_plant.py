"""The plant layer: one divergence rule and one ctrl write for simulate, the sweep and the env."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadattitude as qa
from quadattitude.controllers import _kernels as ctrl_kernels
from quadattitude.env import ENV_ID, AttitudeEnv, ControllerPolicy
from quadattitude.plant import BatchPlant, EndKind, PlantParams
from quadattitude.plant import _kernels as plant_kernels
from quadattitude.so3 import matrix_to_quat_wxyz, quat_wxyz_to_matrix

REPO = Path(__file__).resolve().parents[1]


def test_plant_params_are_validated_and_frozen():
    p = PlantParams()
    assert p.inertia == (0.082, 0.0845, 0.1377)
    with pytest.raises(ValueError, match="triangle inequality"):
        PlantParams(inertia=(1.0, 0.1, 0.1))
    with pytest.raises(ValueError, match="diverged_rate_rad_s must be in"):
        PlantParams(diverged_rate_rad_s=0.0)
    with pytest.raises(AttributeError):
        p.inertia = (1.0, 1.0, 1.0)  # type: ignore[misc]
    assert PlantParams.scaled(1.3).inertia == pytest.approx(tuple(1.3 * qa.PAPER_INERTIA))


def test_actuate_reports_what_is_applied_and_torque_free_steps_conserve_momentum():
    plant = BatchPlant([PlantParams(), PlantParams.scaled(2.0)])
    w0 = np.array([[0.3, -0.2, 0.5], [1.0, 0.1, -0.4]])
    plant.reset(np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)), w0)
    R, w = plant.sense()
    I = np.array([p.inertia for p in plant.params])
    L0 = np.einsum("bij,bj->bi", R, I * w)
    applied = plant.actuate(np.zeros((2, 3)))
    assert np.array_equal(applied, np.zeros((2, 3)))
    for _ in range(500):
        plant.actuate(np.zeros((2, 3)))
        plant.step()
        R, w = plant.sense()
    L = np.einsum("bij,bj->bi", R, I * w)
    np.testing.assert_allclose(L, L0, atol=1e-12)  # world angular momentum of torque-free motion
    assert plant.alive.all() and not plant.diverged.any()


def _sweep_row(tmp_path: Path, *args: str) -> dict[str, str]:
    out = tmp_path / "sweep"
    done = subprocess.run(
        [sys.executable, "-m", "quadattitude.cli", "sweep", "--controllers", "lee", "--delays", "0.1", "--horizon", "1",
         "--quiet", "--out", str(out), *args],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    with open(out / "results.csv") as fh:
        (row,) = list(csv.DictReader(fh))
    return row


@pytest.mark.parametrize(
    "inertia_scale, gains, reason",  # gains: the controller's model inertia (kg m^2), or None
    [
        (1e-300 / 0.0845, None, "mjWARN_INERTIA"),  # plant inertia ~1e-300 kg m^2
        (1e-20 / 0.0845, None, "mjWARN_INERTIA"),  # ~1e-20 kg m^2: MuJoCo resets the state
        # a torque MuJoCo refuses (> 1e10 N m): the gyroscopic term of an absurd model inertia
        (1.0, (1e12, 2e12, 2.5e12), "mjWARN_BADCTRL"),
    ],
)
@pytest.mark.slow
def test_absurd_plants_are_diverged_identically_in_simulate_sweep_and_env(tmp_path, monkeypatch, inertia_scale, gains, reason):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    options = {} if gains is None else {"inertia_model": gains}
    plant = PlantParams.scaled(inertia_scale)
    traj = qa.simulate("lee", 0.1, 1.0, plant=plant, **options)
    m = traj.metrics()
    assert m.diverged and not m.converged and reason in m.reason

    row = _sweep_row(tmp_path, "--inertia-scales", repr(inertia_scale),
                     *(["--set", "lee.inertia_model=" + ",".join(f"{g:g}" for g in gains)] if gains else []))
    assert row["diverged"] == "true" and row["converged"] == "false"
    assert float(row["end_time"]) == m.end_time

    env = gymnasium.make(ENV_ID, delay=0.1, inertia=plant.inertia)
    policy = ControllerPolicy(qa.Lee(**options))
    obs, _ = env.reset(options={"initial": "paper"})
    policy.reset()
    steps, terminated, info = 0, False, {}
    while not terminated and steps < 1000:
        obs, _, terminated, _, info = env.step(policy(obs))
        steps += 1
    assert terminated and info["diverged"] and reason in info["diverged_reason"]
    # the step MuJoCo refused ends the episode at the last state it accepted, in both
    assert steps == round(m.end_time / 0.001) + 1 and math.isclose(info["t_s"], m.end_time)
    np.testing.assert_array_equal(obs[:9].reshape(3, 3), traj.R[-1])  # the last state it accepted


class _NaNAfter:
    """Zero torque, then NaN from step k on: a controller bug."""

    def __init__(self, k: int) -> None:
        self.k, self.i = k, 0

    def reset(self, torque_history=None):
        self.i = 0

    def __call__(self, R, omega_body):
        self.i += 1
        return np.full((len(R), 3), np.nan if self.i > self.k else 0.0)


def test_non_finite_command_is_a_diverged_episode_with_its_reason():
    traj = qa.simulate(_NaNAfter(5), delay=0.0, horizon=1.0)
    m = traj.metrics()
    assert m.diverged and m.reason == "non-finite torque" and m.end_time == pytest.approx(0.005)
    delayed = qa.simulate(_NaNAfter(5), delay=0.01, horizon=1.0).metrics()
    assert delayed.end_time == pytest.approx(0.015)  # when the NaN reaches the actuators


def test_rate_bound_is_the_reason_of_lee_at_the_paper_delay():
    m = qa.simulate("lee", 0.1).metrics()
    assert m.diverged and m.reason == "|Omega| > 100 rad/s" and m.end_time == pytest.approx(3.793)
    assert qa.simulate("predictor", 0.1).metrics().reason == ""


def test_env_step_is_the_plant_step():
    """The env is a plant of one: its state after N steps is the batch's, bit for bit."""
    env = AttitudeEnv()
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(50, 3))
    plant = BatchPlant(PlantParams())
    plant.reset(env.unwrapped.quat_wxyz[None], obs[9:12][None])
    plant.sense()
    for a in actions:
        obs, *_ = env.step(a)
        plant.actuate((a * env.torque_scale_Nm)[None])
        plant.step()
        R, w = plant.sense()
    assert np.array_equal(obs[:9], R[0].ravel()) and np.array_equal(obs[9:12], w[0])


def test_a_row_ends_with_a_kind_and_its_details_not_a_parsed_string():
    # four rows: one spun past the rate bound, one given a non-finite torque, one stopped by
    # its driver, one still running
    plant = BatchPlant([PlantParams(diverged_rate_rad_s=10.0)] * 4)
    plant.reset(np.tile([1.0, 0.0, 0.0, 0.0], (4, 1)), np.array([[0.0, 0.0, 11.0], [0.0, 0.0, 0.1], [0.0, 0.0, 0.1], [0.0, 0.0, 0.1]]))
    plant.sense()
    plant.stop(np.array([False, False, True, False]), "the controller raised ValueError: boom")
    plant.actuate(np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    plant.step()
    plant.sense()
    kinds = [plant.end_kind(b) for b in range(4)]
    assert kinds == [EndKind.RATE_BOUND, EndKind.NON_FINITE, EndKind.STOPPED, EndKind.RUNNING]
    assert [plant.reason(b) for b in range(4)] == ["|Omega| > 10 rad/s", "non-finite torque", "the controller raised ValueError: boom", ""]
    assert plant.end_detail(0) == "10 rad/s" and plant.end_detail(3) == ""


quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 1e-3)


@settings(max_examples=200, deadline=None)
@given(quats)
def test_numba_and_numpy_quaternion_maps_agree(q):
    q = np.asarray(q) / np.linalg.norm(q)
    R_numba = np.empty((1, 3, 3))
    plant_kernels.quat_to_matrix(q[None], R_numba)
    np.testing.assert_allclose(R_numba[0], quat_wxyz_to_matrix(q), atol=1e-14)
    # matrix -> quaternion: the predictor's compiled map and the numpy one, up to sign
    q_numba = np.array(ctrl_kernels._quat_from_matrix(R_numba[0]))
    q_numpy = matrix_to_quat_wxyz(R_numba[0])
    sign = 1.0 if q_numba @ q_numpy >= 0 else -1.0
    np.testing.assert_allclose(sign * q_numba, q_numpy, atol=1e-12)
    np.testing.assert_allclose(abs(q_numpy @ q), 1.0, atol=1e-12)


def test_one_plant_record_reaches_simulate_the_sweep_and_the_env(tmp_path):
    """A PlantParams field (here the divergence bound) needs no edit outside the plant."""
    from quadattitude.harness import SweepConfig, run_sweep

    plant = PlantParams(diverged_rate_rad_s=10.0)
    m = qa.simulate("lee", 0.1, plant=plant).metrics()
    assert m.diverged and m.reason == "|Omega| > 10 rad/s"
    assert m.end_time < qa.simulate("lee", 0.1).metrics().end_time
    (row,) = run_sweep(SweepConfig(controllers=("lee",), delays=(0.1,), inertia_scales=((1.0, 1.0, 1.0),), plant=plant), tmp_path / "s")
    assert row["diverged"] == "true" and float(row["end_time"]) == m.end_time
    env = gymnasium.make(ENV_ID, delay=0.1, plant=plant)
    policy = ControllerPolicy(qa.Lee())
    obs, _ = env.reset(options={"initial": "paper"})
    terminated, info = False, {}
    while not terminated:
        obs, _, terminated, _, info = env.step(policy(obs))
    assert info["diverged_reason"] == m.reason and math.isclose(info["t_s"], m.end_time)

"""Hostile input: every refusal is one line naming the option and the value, exit 2, nothing
changed; size inputs are bounded; results never lie; one run owns a directory; damaged
directories resume; workers die with their parent; the env's rewards and observations stay
finite and inside its space."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import quadattitude as qa
from quadattitude import _validate
from quadattitude.cli import main
from quadattitude.sim.delay import DelayLine
from quadattitude.harness.sweep import SweepConfig
from quadattitude.sim.initial import initial_conditions

SMALL = ["--delays", "0.05,0.1", "--inertia-scales", "0.9,1.1", "--horizon", "2"]


def run_cli(argv: list[str], capsys) -> tuple[int, list[str]]:
    """main() in this process: exit code and the stderr lines (argparse exits via SystemExit)."""
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = int(exc.code or 0)
    return rc, capsys.readouterr().err.strip().splitlines()


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def rows(path: Path) -> list[dict[str, str]]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def numeric(rs):
    return sorted(({k: v for k, v in r.items() if k != "wall_s"} for r in rs), key=lambda r: int(r["episode"]))


LONG = "x" * 100_000

# (argv after the command's --out, what the one stderr line must contain)
CLI_CASES = [
    (["sweep", "--delays", "1e6"], ["--delays", "1e+06", "longest delay 5 s"]),
    (["sweep", "--delays", "0:99:0.001"], ["--delays", "longest delay"]),
    (["sweep", "--delay-mismatch", "1e6"], ["--delay-mismatch", "1e+06"]),
    (["sweep", "--horizon", "1e9"], ["--horizon", "1e+09", "120 s"]),
    (["sweep", "--horizon", "1e-9"], ["--horizon", "1e-09", "whole number of control periods"]),
    (["sweep", "--horizon", "2.0005"], ["--horizon", "nearest valid horizons: 2 s and 2.001 s"]),
    (["sweep", "--initial", "random:100000000"], ["--initial", "random:100000"]),
    (["sweep", "--initial", "random:5000"], ["420000 episodes", "200000"]),
    (["sweep", "--seed", "-1"], ["--seed", "-1"]),
    (["sweep", "--gains", "-1,1"], ["--gains", "-1"]),
    (["sweep", "--controllers", LONG], ["characters"]),
    (["sweep", "--delays", LONG], ["--delays", "characters"]),
    (["sweep", "--resume", "--force"], ["--resume and --force"]),
    (["sweep", "--delays", "0:1:1e-320"], ["--delays", "more than 100000 values"]),
    (["sweep", "--inertia-scales", "1:1e308:1e-308"], ["--inertia-scales", "more than 100000 values"]),
    (["margin", "--mismatch-range", "-1,5", "--robustness", "mismatch"], ["--mismatch-range", "-1"]),
    (["margin", "--gain-pairs", "-2,1"], ["-2"]),
    (["bench", "--quick", "--initial", "random:200000"], ["--initial", "random:100000"]),
    (["bench", "--quick", "--initial", "random:30000"], ["1620000 episodes", "200000"]),
    (["bench", "--quick", "--delays", "-0.1"], ["--delays", "-0.1"]),
    (["tune", "--controller", "lee", "--budget", "0"], ["--budget", "0"]),
    (["tune", "--controller", "lee", "--seed", "-1"], ["--seed", "-1"]),
    (["margin", "--initial", "random:3", "--seed", "-1"], ["--seed", "-1"]),
    (["episode", "--controller", "lee", "--delay", "0.1", "--scenario", "noisy-imu", "--seed", "-1", "--no-plot"], ["--seed", "-1"]),
    (["tune", "--controller", "lee", "--horizon", "500"], ["--horizon", "500"]),
    (["episode", "--controller", "lee", "--delay", "1e5", "--no-plot"], ["delay = 100000 s", "longest delay"]),
    (["episode", "--controller", "lee", "--delay", "0.1", "--horizon", "1e12", "--no-plot"], ["horizon", "1e+12"]),
]


@pytest.mark.parametrize(("argv", "needles"), CLI_CASES, ids=[" ".join(a)[:50] for a, _ in CLI_CASES])
def test_cli_refusals_are_one_line_and_change_nothing(tmp_path, capsys, monkeypatch, argv, needles):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.md").write_text("a user's file\n")
    before = snapshot(tmp_path)
    command, rest = argv[0], argv[1:]
    has_out = command in ("sweep", "bench", "tune", "margin")
    rc, err = run_cli([command, *(["--out", str(out)] if has_out else []), *rest], capsys)
    assert rc == 2 and len(err) == 1, err
    assert "Traceback" not in err[0] and len(err[0]) < 400, err[0]
    for needle in needles:
        assert needle in err[0], err[0]
    assert snapshot(tmp_path) == before
    assert not Path("MUJOCO_LOG.TXT").exists()


API_CASES = [
    (lambda: qa.simulate("lee", 1e6), "delay"),
    (lambda: qa.simulate("lee", 0.1, horizon=1e9), "horizon"),
    (lambda: qa.simulate("lee", 0.1, horizon=1e-9), "whole number"),
    (lambda: qa.make_controller("predictor", delay=0.1, delay_model=1e5), "delay_model"),
    (lambda: qa.Predictor(delay_model=np.array([0.1, 1e5])), "delay_model[1]"),
    (lambda: DelayLine(1e6, n_inputs=3), "longest delay"),
    (lambda: initial_conditions("random", 10**9, 0), "random:N"),
    (lambda: SweepConfig(initial="random", n_initial=5000).validate(), "episodes"),
    (lambda: SweepConfig(delay_mismatch=(1e6,)).validate(), "--delay-mismatch"),
    (lambda: gym.make("quadattitude/Attitude-v0", delay=1e5), "delay"),
]


@pytest.mark.parametrize(("call", "needle"), API_CASES, ids=[n for _, n in API_CASES])
def test_api_size_inputs_are_bounded(call, needle):
    with pytest.raises(ValueError, match=None) as info:
        call()
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_bounds_are_documented_constants():
    assert _validate.MAX_DELAY_S == 5.0 and _validate.MAX_HORIZON_S == 120.0
    assert _validate.MAX_EPISODES == 200_000 and _validate.MAX_INITIAL == 100_000
    # the largest allowed cell still fits: D = 5 s, 120 s horizon is accepted
    qa.make_controller("predictor", delay=5.0)
    assert _validate.horizon_steps(120.0, 0.001) == 120_000


def test_a_nan_controller_and_absurd_gains_are_diverged_rows_with_reasons(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)

    class NaNController:
        def reset(self, torque_history=None):
            pass

        def __call__(self, R, omega_body):
            return np.full((len(R), 3), np.nan)

    tr = qa.simulate(NaNController(), 0.0, horizon=0.5)
    assert tr.diverged and "non-finite" in tr.reason
    m = tr.metrics()
    assert not m.converged and m.diverged and m.reason
    out = tmp_path / "s"
    # gains are bounded (1e6); an absurd model inertia's gyroscopic term still asks > 1e10 N m
    assert main(["sweep", "--controllers", "lee", "--gains", "1e300,1e300", "--out", str(out)]) == 2 and not out.exists()
    rc = main(["sweep", "--controllers", "lee", "--set", "lee.inertia_model=1e12,2e12,2.5e12", "--delays", "0.1", "--inertia-scales", "1",
               "--horizon", "1", "--out", str(out), "--quiet", "--jobs", "1"])
    assert rc == 0
    (row,) = rows(out / "results.csv")
    assert row["diverged"] == "true" and row["converged"] == "false" and "mjWARN_BADCTRL" in row["reason"]
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_existing_files_are_not_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "summary.md").write_text("mine\n")
    rc, err = run_cli(["sweep", *SMALL, "--out", str(out), "--quiet"], capsys)
    assert rc == 2 and "summary.md" in err[0] and "--force" in err[0] and (out / "summary.md").read_text() == "mine\n"
    rc, err = run_cli(["sweep", *SMALL, "--out", str(out), "--quiet", "--force", "--jobs", "1"], capsys)
    assert rc == 0 and len(rows(out / "results.csv")) == 8
    rep = tmp_path / "r"
    rep.mkdir()
    (rep / "claims.md").write_text("mine\n")
    rc, err = run_cli(["reproduce", "--out", str(rep), "--quiet"], capsys)
    assert rc == 2 and "claims.md" in err[0] and (rep / "claims.md").read_text() == "mine\n"
    fig = tmp_path / "fig.png"
    fig.write_bytes(b"mine")
    rc, err = run_cli(["episode", "--controller", "lee", "--delay", "0.05", "--horizon", "0.5", "--plot", str(fig)], capsys)
    assert rc == 2 and "--plot" in err[0] and "--force" in err[0] and fig.read_bytes() == b"mine"
    rc, err = run_cli(["episode", "--controller", "lee", "--delay", "0.05", "--horizon", "0.5", "--plot", str(tmp_path)], capsys)
    assert rc == 2 and "is a directory" in err[0]
    rc, _ = run_cli(["episode", "--controller", "lee", "--delay", "0.05", "--horizon", "0.5", "--plot", str(fig), "--force"], capsys)
    assert rc == 0 and fig.read_bytes()[:4] == b"\x89PNG"


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "quadattitude.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.mark.slow
def test_one_run_owns_an_output_directory(tmp_path):
    out = tmp_path / "s"
    args = ["sweep", *SMALL, "--out", str(out), "--quiet", "--jobs", "1"]
    procs = [_cli(*args) for _ in range(4)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert sorted(rc for rc, _ in results) == [0, 2, 2, 2], results
    for rc, err in results:
        if rc == 2:
            assert len(err.strip().splitlines()) == 1 and ("in use by another quadattitude run" in err or "already holds a sweep" in err), err
    rs = rows(out / "results.csv")
    assert sorted(int(r["episode"]) for r in rs) == list(range(8))
    # a --resume while another run owns the directory is refused, and the rows stay exactly
    # once: this process holds the directory's lock, as a running sweep does (no long sweep
    # needs to be caught mid-run)
    from quadattitude.harness.lock import OutputLock

    out2 = tmp_path / "t"
    small = ["sweep", "--delays", "0.05", "--inertia-scales", "1", "--initial", "random:2", "--horizon", "1", "--out", str(out2),
             "--quiet", "--jobs", "1"]
    assert _cli(*small).wait(timeout=300) == 0
    before = (out2 / "results.csv").read_bytes()
    with OutputLock(out2):
        second = _cli(*small, "--resume")
        assert second.wait(timeout=300) == 2 and "in use by another quadattitude run" in second.stderr.read()
    assert (out2 / "results.csv").read_bytes() == before
    assert _cli(*small, "--resume").wait(timeout=300) == 0  # released: the resume finds nothing to do
    assert sorted(int(r["episode"]) for r in rows(out2 / "results.csv")) == [0, 1, 2, 3]


@pytest.mark.slow
def test_resume_repairs_damaged_and_partial_directories(tmp_path, capsys):
    ref = tmp_path / "ref"
    args = ["sweep", *SMALL, "--quiet", "--jobs", "1"]
    assert main([*args, "--out", str(ref)]) == 0
    good = rows(ref / "results.csv")
    # killed before config.json existed: an empty directory resumes as a fresh sweep
    empty = tmp_path / "empty"
    empty.mkdir()
    rc, err = run_cli([*args, "--out", str(empty), "--resume"], capsys)
    assert rc == 0 and "holds no sweep yet" in err[0]
    assert numeric(rows(empty / "results.csv")) == numeric(good)
    # config.json deleted: the finished rows are kept (checked), the rest run
    lost = tmp_path / "lost"
    lost.mkdir()
    text = (ref / "results.csv").read_text().splitlines(keepends=True)
    (lost / "results.csv").write_text("".join(text[:5]))
    rc, err = run_cli([*args, "--out", str(lost), "--resume"], capsys)
    assert rc == 0 and len(err) == 1 and "config.json is missing" in err[0]
    assert numeric(rows(lost / "results.csv")) == numeric(good) and (lost / "config.json").exists()
    # junk: a non-numeric id, an id out of range, invalid UTF-8, a short line, a duplicate,
    # a row of another sweep; and two real rows lost
    bad = tmp_path / "bad"
    assert main([*args, "--out", str(bad)]) == 0
    lines = (bad / "results.csv").read_bytes().splitlines(keepends=True)
    header, body = lines[0], lines[1:]
    other = body[2].replace(b",lee,", b",predictor-omega,", 1)  # episode 2's id on another controller's row
    damaged = [b"x" + body[0][1:], b"99" + body[0][1:], b"\xff\xfe garbage\n", other, b"1,2,3\n", body[1]]
    (bad / "results.csv").write_bytes(header + body[0] + body[1] + b"".join(damaged) + b"".join(body[4:6]))
    rc, err = run_cli([*args, "--out", str(bad), "--resume"], capsys)
    assert rc == 0 and len(err) == 1, err
    assert "results.csv had 6 damaged line(s)" in err[0] and "results.damaged.txt" in err[0]
    side = (bad / "results.damaged.txt").read_text(errors="replace")
    for reason in ("is not an integer", "episode id 99 is not in this sweep", "not UTF-8", "3 fields", "appears twice", "is not this sweep's episode"):
        assert reason in side, (reason, side)
    assert "results.csv line 4:" in side
    assert numeric(rows(bad / "results.csv")) == numeric(good)


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry))
    return out


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc and relies on PR_SET_PDEATHSIG")
@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_workers_exit_when_the_sweep_is_killed(tmp_path, start_method):
    grid = ["--delays", "0.05,0.1", "--inertia-scales", "0.9,1,1.1", "--initial", "random:4", "--horizon", "3", "--jobs", "2"]
    p = _cli("sweep", *grid, "--start-method", start_method, "--out", str(tmp_path / "s"), "--quiet")
    workers: list[int] = []
    for _ in range(600):
        workers = _children(p.pid)
        if len(workers) >= 2 and (tmp_path / "s" / "config.json").exists():
            break
        time.sleep(0.05)
    assert len(workers) >= 2, "the sweep did not start its workers"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    # PR_SET_PDEATHSIG signals them at once; the deadline only bounds a busy machine's scheduling
    # (a worker that outlives its parent never exits, so a long deadline still catches one)
    deadline = time.time() + 60
    alive = workers
    while alive and time.time() < deadline:
        time.sleep(0.05)
        alive = [w for w in workers if _running(w)]
    assert not alive, f"workers {alive} outlived their parent"
    # and the killed directory resumes to completion
    r = subprocess.run([sys.executable, "-m", "quadattitude.cli", "sweep", *grid, "--out", str(tmp_path / "s"), "--quiet", "--resume"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert sorted(int(x["episode"]) for x in rows(tmp_path / "s" / "results.csv")) == list(range(2 * 2 * 3 * 4))


def test_env_rewards_stay_finite_and_observations_inside_the_space():
    for action in (np.full(3, 1e300), np.full(3, 1e5), np.array([np.finfo(float).max, 0, 0])):
        env = gym.make("quadattitude/Attitude-v0", delay=0.0)
        obs, _ = env.reset(seed=0)
        with np.errstate(all="raise"):
            for _ in range(5):
                obs, reward, terminated, truncated, info = env.step(action)
                assert np.isfinite(reward) and env.observation_space.contains(obs), (action, reward, obs)
                if terminated:
                    break
        assert terminated and info["diverged"]
        env.close()


class _ConstantTorque:
    def __init__(self, torque_Nm):
        self.u = np.asarray(torque_Nm, dtype=float)

    def reset(self, torque_history=None):
        pass

    def __call__(self, R, omega_body):
        return np.tile(self.u, (len(R), 1))


@pytest.mark.parametrize("torque_x_Nm", [40.0, 4e5, 4e300])
def test_env_and_simulate_end_a_diverging_episode_at_the_same_state(torque_x_Nm):
    """|Omega| > 100 rad/s after 205 steps of 40 N m (0.082 kg m^2: 100 / (40 / 0.082) s), after
    one of 4e5 N m; 4e300 N m is MuJoCo's BADCTRL: rejected, both end at t = 0."""
    u = np.array([torque_x_Nm, 0.0, 0.0])
    tr = qa.simulate(_ConstantTorque(u), 0.0, horizon=2.0)
    env = gym.make("quadattitude/Attitude-v0", delay=0.0)
    env.reset(options={"initial": "paper"})
    while True:
        obs, reward, terminated, truncated, info = env.step(u / 4.0)
        if terminated or truncated:
            break
    assert tr.diverged and terminated and info["diverged_reason"] == tr.reason
    assert info["t_s"] == pytest.approx(tr.t[-1], abs=1e-12)
    np.testing.assert_array_equal(info["omega_body_true"], tr.omega[-1])
    env.close()


def test_a_refused_tune_leaves_no_new_directory(tmp_path, capsys):
    out = tmp_path / "new"
    rc, err = run_cli(["tune", "--controller", "lee", "--delays", "0.0005", "--out", str(out), "--quiet"], capsys)
    assert rc == 2 and len(err) == 1 and "--delays" in err[0] and "0.0005" in err[0]
    assert not out.exists()


def test_resume_refuses_a_missing_directory_and_a_users_files(tmp_path, capsys):
    rc, err = run_cli(["sweep", *SMALL, "--out", str(tmp_path / "typo"), "--resume"], capsys)
    assert rc == 2 and "does not exist" in err[0] and not (tmp_path / "typo").exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.md").write_text("mine\n")
    rc, err = run_cli(["sweep", *SMALL, "--out", str(mine), "--resume"], capsys)
    assert rc == 2 and "summary.md" in err[0] and (mine / "summary.md").read_text() == "mine\n"


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"format": "quadattitude-tuned/1"}, "no 'controller' name"),
        ({"format": "quadattitude-tuned/1", "controller": "lee", "scenario": {"name": "paper"}, "delays": [{"delay_s": 0.1}]}, "delays[0] has no 'options'"),
        ({"format": "quadattitude-tuned/1", "controller": "lee", "scenario": {"name": "paper"}, "delays": []}, "no 'delays' list"),
    ],
)
def test_a_damaged_tuned_json_is_one_line_for_every_command(tmp_path, capsys, data, needle):
    import json

    path = tmp_path / "t.json"
    path.write_text(json.dumps(data))
    for argv in (["sweep", *SMALL, "--controllers", "lee", "--out", str(tmp_path / "s")],
                 ["bench", "--quick", "--out", str(tmp_path / "b")],
                 ["episode", "--controller", "lee", "--delay", "0.1", "--no-plot"]):
        rc, err = run_cli([*argv, "--tuned", str(path)], capsys)
        assert rc == 2 and len(err) == 1 and "is damaged" in err[0] and needle in err[0], (argv, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json"]


def test_bench_refuses_two_scenarios_of_one_name(tmp_path, capsys):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        (tmp_path / d / "x.toml").write_text('base = "paper"\n')
    rc, err = run_cli(["bench", "--quick", "--scenarios", f"{tmp_path}/a/x.toml,{tmp_path}/b/x.toml", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "both named 'x'" in err[0] and not (tmp_path / "o").exists()


def test_in_flight_actions_are_observed_inside_the_space():
    env = gym.make("quadattitude/Attitude-v0", delay=0.01, observe_in_flight=True)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([2.0, -3.0, 0.5]))
    assert env.observation_space.contains(obs)
    assert obs[-3:].tolist() == [1.0, -1.0, 0.5]  # the newest action in flight, clipped to the action space
    env.close()


class _Marker:
    """Unpickling this writes a file: the proof that a pickle ran."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_policy_directory_is_read_as_data_and_its_pickles_never_run(tmp_path):
    import json
    import pickle
    import subprocess
    import sys

    import numpy as np

    import quadattitude as qa

    marker = tmp_path / "pwned"
    policy = tmp_path / "policy"
    policy.mkdir()
    (policy / "vecnormalize.pkl").write_bytes(pickle.dumps(_Marker(marker)))
    (policy / "model.zip").write_bytes(pickle.dumps(_Marker(marker)))
    (policy / "policy.json").write_text(json.dumps({"algo": "ppo", "control_period_s": 0.01, "decisions_in_flight": 10, "torque_scale_Nm": 1.0}))
    with pytest.raises(ValueError, match="no policy.npz there; quadattitude never unpickles"):
        qa.simulate(f"sb3:{policy}", 0.1, 0.1)
    res = subprocess.run([sys.executable, "-m", "quadattitude.cli", "sweep", "--controllers", f"sb3:{policy}", "--out", str(tmp_path / "s")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "policy.npz" in res.stderr, res.stderr
    # a weights file that smuggles an object array is refused by np.load(allow_pickle=False)
    meta = {"format": "quadattitude-policy/1", "algo": "ppo", "activation": "tanh", "net_arch": [16], "control_period_s": 0.01,
            "decisions_in_flight": 10, "torque_scale_Nm": 1.0, "obs_dim": 42, "obs_epsilon": 1e-8, "obs_clip": 10.0}
    (policy / "policy.json").write_text(json.dumps(meta))
    np.save(policy / "x.npy", np.array([_Marker(marker)], dtype=object), allow_pickle=True)
    import zipfile

    with zipfile.ZipFile(policy / "policy.npz", "w") as z:
        z.write(policy / "x.npy", "obs_mean.npy")
    with pytest.raises(ValueError, match="policy.npz is not a weights file"):
        qa.simulate(f"sb3:{policy}", 0.1, 0.1)
    assert not marker.exists()


def test_a_lag_rk4_cannot_integrate_is_refused_with_its_bound():
    import quadattitude as qa
    from quadattitude._validate import RK4_REAL_STABILITY
    from quadattitude.plant import PlantParams

    z = RK4_REAL_STABILITY  # RK4's amplification factor R(-z) is 1 there: the edge of stability
    assert abs(1 - z + z**2 / 2 - z**3 / 6 + z**4 / 24) == pytest.approx(1.0, abs=1e-12)
    for tau in (0.0003, 1e-9):
        with pytest.raises(ValueError, match=r"motor_tau_s = .* is below 0.000359 s"):
            PlantParams(motor_tau_s=tau)
        with pytest.raises(ValueError, match=r"tau_model_s = .* is below 0.000359 s"):
            qa.make_controller("predictor-lag", delay=0.1, tau_model_s=tau)
    # just above the bound the loop is the fast-lag loop it should be, not a blow-up
    scenario = qa.Scenario(name="fast-lag", motor_tau_s=0.0004)
    m = qa.simulate("predictor", 0.1, 10.0, scenario=scenario).metrics()
    assert m.converged and not m.diverged and m.peak_torque < 3.0
    assert PlantParams(motor_tau_s=0.0).motor_tau_s == 0.0


@pytest.mark.parametrize("text, needle", [
    ('name = "../escaped"', "scenario name must be"),
    ('name = "a/b/c"', "scenario name must be"),
    ('name = "/tmp/abs"', "scenario name must be"),
    ('name = "paper"\ntorque_limit_Nm = 1.0', "is a named scenario's"),
    ('name = ["x"]', "scenario name must be"),
    ('base = ["paper"]', "is not the name of a named scenario"),
    ('base = {a = 1}', "is not the name of a named scenario"),
    ("x = " + "[" * 2000 + "]" * 2000, "too deeply"),
])
@pytest.mark.slow
def test_a_scenario_name_is_data_not_a_path(tmp_path, text, needle):
    import subprocess
    import sys

    f = tmp_path / "scenario.toml"
    f.write_text(text + "\n")
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "quadattitude.cli", "bench", "--quick", "--scenarios", str(f), "--controllers", "lee",
                          "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and needle in res.stderr, res.stderr
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["scenario.toml"]


@pytest.mark.slow
def test_a_tuned_file_cannot_misstate_the_experiment(tmp_path):
    import json
    import subprocess
    import sys

    from quadattitude.harness.tuned import TUNED_FORMAT
    from quadattitude.plant import SCENARIOS

    def tuned(name, scenario, delays):
        path = tmp_path / name
        path.write_text(json.dumps({"format": TUNED_FORMAT, "controller": "predictor", "scenario": SCENARIOS[scenario].as_dict(),
                                    "delays": [{"delay_s": d, "options": o} for d, o in delays]}))
        return str(path)

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "quadattitude.cli", *args], capture_output=True, text=True, timeout=120)

    good = [(0.1, {"k_R": 2.0, "k_Omega": 1.5})]
    cases = [
        (["sweep", "--controllers", "predictor", "--delays", "0.1", "--tuned", tuned("dm.json", "paper", [(0.1, {"k_R": 2.0, "delay_model": 0.3})])],
         "sets delay_model"),
        (["sweep", "--controllers", "predictor", "--delays", "0.1", "--tuned", tuned("dup.json", "paper", good + good)], "repeats D = 0.1 s"),
        (["sweep", "--controllers", "predictor", "--delays", "0.1", "--tuned", tuned("real.json", "realistic", good)],
         "tuned in scenario 'realistic', not this run's 'paper'"),
        (["episode", "--controller", "predictor", "--delay", "0.1", "--no-plot", "--tuned", str(tmp_path / "real.json")],
         "tuned in scenario 'realistic', not this run's 'paper'"),
        (["tune", "--controller", "predictor", "--set", "predictor.delay_model=0.3", "--budget", "2", "--out", str(tmp_path / "t")],
         "delay_model"),
    ]
    for args, needle in cases:
        res = cli(*args, *(["--out", str(tmp_path / "o")] if args[0] == "sweep" else []))
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and needle in res.stderr, (args, res.stderr)
    assert not (tmp_path / "o").exists() and not (tmp_path / "t").exists()
    ok = cli("episode", "--controller", "predictor", "--delay", "0.1", "--no-plot", "--json", "--scenario", "realistic", "--tuned", str(tmp_path / "real.json"))
    assert ok.returncode == 0, ok.stderr


class _Broadcasts:
    def reset(self, torque_history=None):
        pass

    def __call__(self, R, omega_body):
        return np.zeros(3)  # one vehicle's torque for a whole batch


class _EditsItsInputs:
    def reset(self, torque_history=None):
        pass

    def __call__(self, R, omega_body):
        omega_body *= 0.5
        return np.zeros((len(R), 3))


class _RaisesLater:
    def __init__(self):
        self.k = 0

    def reset(self, torque_history=None):
        self.k = 0

    def __call__(self, R, omega_body):
        self.k += 1
        if self.k > 100:
            raise RuntimeError("boom at step 101")
        return np.zeros((len(R), 3))


def test_a_buggy_controller_ends_its_own_episodes_with_the_reason():
    import quadattitude as qa
    from quadattitude.model import PAPER_OMEGA0

    R0 = np.tile(np.eye(3), (4, 1, 1))
    w0 = np.tile(PAPER_OMEGA0, (4, 1))
    res = qa.run_batch([(_Broadcasts(), [0, 1]), (qa.Lee(), [2, 3])], 0.0, 1.0, R0, w0, qa.plant.PlantParams())
    assert res.diverged.tolist() == [True, True, False, False]
    assert res.reason[0] == "controller returned shape (3,) for 2 vehicles, not (2, 3)" and res.end[0] == 0
    edits = qa.simulate(_EditsItsInputs(), 0.0, 1.0)
    assert edits.diverged and edits.reason.startswith("controller raised ValueError") and "read-only" in edits.reason
    # the true state was not touched: the torque-free body keeps |Omega(0)| = 0.548 rad/s
    assert np.linalg.norm(edits.omega[-1]) == pytest.approx(np.linalg.norm(PAPER_OMEGA0), rel=1e-12)
    late = qa.simulate(_RaisesLater(), 0.0, 1.0)
    assert late.diverged and late.reason == "controller raised RuntimeError: boom at step 101" and late.t[-1] == pytest.approx(0.1)


class _Strings:
    def reset(self, torque_history=None):
        pass

    def __call__(self, R, omega_body):
        return np.full((len(R), 3), "a")


class _ResetRaises:
    def reset(self, torque_history=None):
        raise RuntimeError("reset failed")

    def __call__(self, R, omega_body):
        return np.zeros((len(R), 3))


def test_a_controller_whose_command_is_not_numbers_or_whose_reset_raises_ends_only_its_episodes():
    """A non-numeric command and an exception in reset() are the buggy group's diverged rows
    with the reason (at t = 0 for reset), and the other group's episodes run on."""
    import quadattitude as qa
    from quadattitude.model import PAPER_OMEGA0

    R0 = np.tile(np.eye(3), (4, 1, 1))
    w0 = np.tile(PAPER_OMEGA0, (4, 1))
    for bad, reason in ((_Strings(), "controller returned a non-numeric command (could not convert string to float"),
                        (_ResetRaises(), "controller reset() raised RuntimeError: reset failed")):
        res = qa.run_batch([(bad, [0, 1]), (qa.Lee(), [2, 3])], 0.0, 1.0, R0, w0, qa.plant.PlantParams())
        assert res.diverged.tolist() == [True, True, False, False]
        assert res.reason[0].startswith(reason) and res.end[0] == 0, res.reason[0]
        assert res.end[2] == round(1.0 / res.control_dt) and np.isfinite(res.angle_rad[2, -1])  # Lee ran to the horizon


@pytest.mark.slow
def test_a_controller_whose_constructor_raises_is_one_line_naming_it(tmp_path):
    (tmp_path / "nohw.py").write_text(
        "import quadattitude as qa\n\n"
        "class NoHardware:\n"
        "    def __init__(self):\n        raise RuntimeError('no hardware found')\n"
        "    def reset(self, torque_history=None):\n        pass\n"
        "    def __call__(self, R, omega_body):\n        return None\n\n"
        "qa.register('nohw', NoHardware, options=[])\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    for args in (["sweep", *SMALL, "--controllers", "lee,nohw", "--out", str(tmp_path / "s")],
                 ["episode", "--controller", "nohw", "--delay", "0.1", "--no-plot"]):
        res = subprocess.run([sys.executable, "-m", "quadattitude.cli", args[0], "--plugin", "nohw", *args[1:]], capture_output=True,
                             text=True, timeout=120, env=env, cwd=tmp_path)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1, (args, res.stderr)
        assert "controller 'nohw' could not be built: its factory raised RuntimeError: no hardware found" in lines[0]
    assert not (tmp_path / "s").exists()


def test_a_tuned_file_with_an_option_its_controller_lacks_is_refused_before_anything_is_written(tmp_path, capsys):
    import json

    from quadattitude.harness.tuned import TUNED_FORMAT
    from quadattitude.plant import SCENARIOS

    path = tmp_path / "bogus.json"
    path.write_text(json.dumps({"format": TUNED_FORMAT, "controller": "predictor", "scenario": SCENARIOS["paper"].as_dict(),
                                "delays": [{"delay_s": 0.1, "options": {"k_R": 2.0, "bogus": 1.0}}]}))
    for argv in (["sweep", *SMALL, "--controllers", "predictor", "--out", str(tmp_path / "s")],
                 ["bench", "--quick", "--controllers", "predictor", "--scenarios", "paper", "--out", str(tmp_path / "b")],
                 ["episode", "--controller", "predictor", "--delay", "0.1", "--no-plot"]):
        rc, err = run_cli([*argv, "--tuned", str(path)], capsys)
        assert rc == 2 and len(err) == 1 and "sets 'bogus', which controller 'predictor' does not have" in err[0], (argv, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bogus.json"]


def test_json_nested_too_deep_is_one_line_everywhere_it_is_read(tmp_path, capsys):
    """A JSON file nested 100,000 levels (Python's decoder raises RecursionError, which is no
    ValueError) is refused in one line by every reader: --tuned, a policy.json, sweep's and
    bench's --resume records and tune's evaluation log."""
    deep = "[" * 100_000 + "]" * 100_000
    tuned = tmp_path / "deep.json"
    tuned.write_text(deep)
    rc, err = run_cli(["episode", "--controller", "lee", "--delay", "0.1", "--no-plot", "--tuned", str(tuned)], capsys)
    assert rc == 2 and len(err) == 1 and "nested too deep" in err[0], err
    policy = tmp_path / "pol"
    policy.mkdir()
    (policy / "policy.json").write_text(deep)
    rc, err = run_cli(["episode", "--controller", f"sb3:{policy}", "--delay", "0.1", "--no-plot"], capsys)
    assert rc == 2 and len(err) == 1 and "policy.json does not parse" in err[0], err
    out = tmp_path / "s"
    assert run_cli(["sweep", *SMALL, "--controllers", "lee", "--out", str(out), "--quiet"], capsys)[0] == 0
    (out / "config.json").write_text(deep)
    rc, err = run_cli(["sweep", *SMALL, "--controllers", "lee", "--out", str(out), "--resume", "--quiet"], capsys)
    assert rc == 0 and (out / "config.json.damaged").is_file(), err  # set aside and rebuilt, as any unreadable config
    log = tmp_path / "t" / "evaluations.jsonl"
    log.parent.mkdir()
    log.write_text(deep + "\n")
    rc, err = run_cli(["tune", "--controller", "lee", "--delays", "0.05", "--budget", "2", "--initial", "random:2",
                       "--out", str(log.parent), "--resume"], capsys)
    assert rc == 2 and len(err) == 1 and "is not a tune evaluation log" in err[0], err


def test_a_plugin_that_exits_on_import_is_an_error(tmp_path):
    import subprocess
    import sys

    (tmp_path / "exits_plugin.py").write_text("import sys\nsys.exit(0)\n")
    res = subprocess.run([sys.executable, "-m", "quadattitude.cli", "sweep", "--plugin", "exits_plugin", "--out", str(tmp_path / "s")],
                         capture_output=True, text=True, timeout=120, env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)})
    assert res.returncode == 2 and "importing it raised SystemExit" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "s").exists()


def test_shadowing_a_built_in_controller_takes_an_explicit_flag_and_is_recorded(tmp_path):
    import json

    import quadattitude as qa
    from quadattitude.controllers.registry import _REGISTRY
    from quadattitude.harness import SweepConfig

    original = _REGISTRY["lee"]
    with pytest.raises(ValueError, match="'lee' is a built-in controller; replacing it takes"):
        qa.register("lee", qa.Lee, overwrite=True)
    assert _REGISTRY["lee"] is original
    try:
        qa.register("lee", qa.Lee, overwrite=True, shadow_builtin=True)
        record = SweepConfig(controllers=("lee",), delays=(0.05,), inertia_scales=((1.0, 1.0, 1.0),)).as_dict()
        assert record["controller_specs"]["lee"]["shadows_builtin"] is True
        json.dumps(record)
    finally:
        _REGISTRY["lee"] = original


@pytest.mark.slow
def test_round_two_inputs_are_one_line_errors_not_tracebacks(tmp_path):
    import subprocess
    import sys
    import warnings

    import gymnasium

    import quadattitude as qa
    from quadattitude import _validate

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "quadattitude.cli", *args], capture_output=True, text=True, timeout=120, cwd=tmp_path)

    for args, needle in [
        (["margin", "--gain-pairs", "1e300,1", "--out", "m"], "k_R of --gain-pairs 1e300,1 must be at most 1e+06"),
        (["margin", "--gain-pairs", "1", "--out", "m"], "--gain-pairs takes k_R,k_Omega pairs"),
        (["sweep", "--scenarios", "paper,,gusty", "--out", "s"], "--scenarios 'paper,,gusty' has an empty item"),
        (["sweep", "--controllers", "lee,", "--out", "s"], "--controllers 'lee,' has an empty item"),
        (["reproduce", "--set", "foo.x=1", "--out", "r"], "controller 'foo' is not in the controllers reproduce runs"),
    ]:
        res = cli(*args)
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and needle in res.stderr, (args, res.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match=r"control_period_s must be in \(0, 120\] s"):
        gymnasium.make("quadattitude/Attitude-v0", control_period_s=1e6)
    env = gymnasium.make("quadattitude/Attitude-v0")
    with pytest.raises(ValueError, match="reset options must be a dict"):
        env.reset(options=[1, 2])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _validate.inertia([1e308, 1e308, 1e308]).max() == 1e308
        with pytest.raises(ValueError, match="triangle inequality"):
            qa.make_controller("lee", inertia_model=[1.7e308, 1e308, 1e300])
    # a pipe closed early ends the command quietly
    big = subprocess.Popen([sys.executable, "-m", "quadattitude.cli", "scenarios", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    big.stdout.read(10)
    big.stdout.close()
    assert big.wait(timeout=120) in (0, 1) and b"Broken pipe" not in big.stderr.read()


def test_a_scenario_file_describes_its_own_world(tmp_path):
    from quadattitude.plant import SCENARIOS, scenario

    f = tmp_path / "windier.toml"
    f.write_text('base = "realistic"\ngust_sigma_Nm = 0.04\nsuccess_angle_deg = 6.0\n')
    w = scenario(f)
    assert w.description.endswith("windier.toml sets gust_sigma_Nm, success_angle_deg")
    assert w.band_reason.startswith("set in windier.toml; not derived") and w.band_reason != SCENARIOS["realistic"].band_reason


def test_set_gives_a_keyword_factory_numbers_as_numbers():
    import quadattitude as qa
    from quadattitude.controllers.registry import _REGISTRY
    from quadattitude.harness.grid import parse_set

    class AnyOptions:
        def __init__(self, **options):
            self.options = options

        def reset(self, torque_history=None):
            pass

        def __call__(self, R, omega_body):
            return -self.options["gain"] * np.asarray(omega_body)

    qa.register("test-any-options", AnyOptions, overwrite=True)
    try:
        opts = parse_set(["test-any-options.gain=0.3", "test-any-options.n=4", "test-any-options.on=true", "test-any-options.tag=x1"])
        assert opts == {"test-any-options": {"gain": 0.3, "n": 4, "on": True, "tag": "x1"}}
        traj = qa.simulate("test-any-options", 0.0, 0.5, **opts["test-any-options"])
        assert not traj.diverged and np.all(np.isfinite(traj.torque_cmd))
    finally:
        _REGISTRY.pop("test-any-options", None)


def test_outputs_appear_whole_or_not_at_all(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from quadattitude._atomic import write_text_atomic
    from quadattitude.plots._style import save_figure

    fig = plt.figure()
    target = tmp_path / "card.png"
    target.write_bytes(b"the user's old figure")

    def full_disk(self, fname, **kw):
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(type(fig), "savefig", full_disk)
    with pytest.raises(OSError, match="No space left"):
        save_figure(fig, target)
    assert target.read_bytes() == b"the user's old figure" and sorted(p.name for p in tmp_path.iterdir()) == ["card.png"]
    monkeypatch.undo()
    save_figure(plt.figure(), target)
    assert target.read_bytes()[:4] == b"\x89PNG"
    write_text_atomic(tmp_path / "t.json", "{}\n")
    assert (tmp_path / "t.json").read_text() == "{}\n" and len(list(tmp_path.iterdir())) == 2


def test_an_interrupted_video_leaves_no_file(tmp_path):
    pytest.importorskip("imageio", reason="the video extra is optional")
    from quadattitude.plots.video import write_video

    def frames():
        for _ in range(3):
            yield np.zeros((16, 16, 3), dtype=np.uint8)
        raise KeyboardInterrupt  # Ctrl-C while rendering

    with pytest.raises(KeyboardInterrupt):
        write_video([tmp_path / "a.mp4", tmp_path / "a.gif"], frames(), fps=10)
    assert list(tmp_path.iterdir()) == []
    assert write_video(tmp_path / "b.gif", (np.zeros((16, 16, 3), dtype=np.uint8) for _ in range(3)), fps=10) == 3
    assert [p.name for p in tmp_path.iterdir()] == ["b.gif"]


@pytest.mark.slow
def test_episode_json_is_strict_json_for_a_diverged_episode():
    """A metric without a value for the episode (NaN, infinity) prints as null, not NaN."""
    import json

    res = subprocess.run([sys.executable, "-m", "quadattitude.cli", "episode", "--controller", "lee", "--delay", "0.3",
                          "--set", "lee.k_R=40", "--horizon", "3", "--no-plot", "--json"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr

    def strict(token):
        raise AssertionError(f"non-standard JSON token {token}")

    data = json.loads(res.stdout, parse_constant=strict)
    assert data["diverged"] is True and data["settling_time"] is None
    assert any(v is None for k, v in data.items() if k != "settling_time")

"""Train a Stable-Baselines3 policy on ``quadattitude/AttitudeTrain-v0`` and score it.

    pip install ".[rl]"        # stable-baselines3 (and PyTorch, which it pulls in)
    python benchmarks/train_sb3.py [--algo ppo|sac] [--steps 400000] [--envs 64] [--seed 0] [--out results/sb3]
    python benchmarks/train_sb3.py --export DIR    # add policy.json/.npz to an older directory you trust

The training env (:data:`quadattitude.env.TRAIN_KWARGS`): D = 0.1 s, a decision every 10 ms
(the delay still exact on the 1 ms grid), the 10 decisions in flight observed, 3 s
episodes, starts within 60 deg of the identity at <= 0.5 rad/s, reward the mean of
-(Psi + 0.1 |Omega|^2 + 0.01 |u|^2) over the 10 ms. Observations and rewards are normalised
(``VecNormalize``) while training.

The sub-envs are the native vector env (:class:`quadattitude.env.vector.AttitudeVectorEnv`,
every vehicle in one MuJoCo batch) behind its Stable-Baselines3 adapter
(:func:`quadattitude.env.sb3_vec.make_sb3_vec_env`). PPO collects ``--rollout`` decisions
per update (default 8192: 128 steps of each of 64 sub-envs) in minibatches of
``--batch-size`` (default 1024), 10 epochs: 8 minibatches per epoch, with a 128x128 MLP,
learning rate 3e-4, gamma 0.98, GAE lambda 0.95 and clip 0.2.

Written to ``--out``: ``policy.json`` and ``policy.npz`` (the network and its observation
statistics as plain data: what ``--controllers sb3:DIR`` loads, executing nothing),
``model.zip`` and ``vecnormalize.pkl`` (SB3's own pickled format, to resume training; never
read by quadattitude), ``monitor.csv`` (every
training episode), ``learning_curve.png`` / ``.csv`` (mean return per decision and final
attitude error over training), and ``results.md`` / ``.json``: the trained policy against
zero action, Lee and the predictor from the same ``--eval-starts`` starts, each run as a
policy in the same env (Lee and the predictor through ``ControllerPolicy``, the predictor
integrating its model on the 10 ms decision grid). Printed: the same table and the wall
times.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium
import numpy as np

import quadattitude as qa
from quadattitude.controllers.sb3 import save_policy
from quadattitude.env import TRAIN_ENV_ID, TRAIN_KWARGS, ControllerPolicy

#: Decisions PPO collects per update: 64 sub-envs x 128 steps, in minibatches of BATCH_SIZE, so
#: 8 minibatches per epoch and 10 epochs.
ROLLOUT: int = 8192
BATCH_SIZE: int = 1024


def _require_sb3() -> Any:
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise SystemExit('train_sb3: needs Stable-Baselines3: pip install ".[rl]"') from None
    return sb3


def evaluate(policy: Callable[[np.ndarray], np.ndarray], seeds: list[int], reset: Callable[[], None] | None = None) -> dict[str, Any]:
    """Run ``policy`` from the starts of ``seeds`` in the training env: final attitude error
    (deg) and mean reward per decision, per start."""
    env = gymnasium.make(TRAIN_ENV_ID)
    finals, rewards, starts = [], [], []
    for s in seeds:
        obs, info = env.reset(seed=s)
        starts.append(math.degrees(info["attitude_error_rad"]))
        if reset is not None:
            reset()
        total, n, done = 0.0, 0, False
        while not done:
            obs, r, term, trunc, info = env.step(np.asarray(policy(obs), dtype=np.float32))
            total += float(r)
            n += 1
            done = term or trunc
        finals.append(180.0 if term else math.degrees(info["attitude_error_rad"]))
        rewards.append(total / n)
    env.close()
    f = np.array(finals)
    return {
        "final_error_deg_mean": float(f.mean()),
        "final_error_deg_median": float(np.median(f)),
        "within_5_deg": float(np.mean(f < 5.0)),
        "reward_per_decision_mean": float(np.mean(rewards)),
        "start_error_deg_mean": float(np.mean(starts)),
        "final_error_deg": [float(x) for x in f],
    }


def _env_meta() -> dict[str, Any]:
    """What policy.json records of the training env."""
    probe = gymnasium.make(TRAIN_ENV_ID)
    meta = {
        "env_id": TRAIN_ENV_ID, "env_kwargs": dict(TRAIN_KWARGS),
        "control_period_s": float(TRAIN_KWARGS["control_period_s"]),
        "decisions_in_flight": int(probe.get_wrapper_attr("decisions_in_flight")),
        "torque_scale_Nm": float(probe.unwrapped.torque_scale_Nm),
        "observation": "float32 (R row-major 9, omega_body 3 rad/s, decisions in flight oldest first 3 each), normalised by obs_mean, obs_var",
    }
    probe.close()
    return meta


def export_trusted(path: Path) -> int:
    """policy.json and policy.npz for a directory holding only SB3's model.zip and
    vecnormalize.pkl: loads both (pickles: whatever code they hold runs), so only for a
    directory you trust."""
    sb3 = _require_sb3()
    import pickle

    old = json.loads((path / "policy.json").read_text()) if (path / "policy.json").is_file() else {}
    algo = getattr(sb3, str(old.get("algo", "ppo")).upper())
    model = algo.load(path / "model.zip", device="cpu")
    with open(path / "vecnormalize.pkl", "rb") as fh:
        norm = pickle.load(fh)
    save_policy(model, norm.obs_rms.mean, norm.obs_rms.var, norm.epsilon, norm.clip_obs, path, _env_meta())
    print(f"wrote {path}/policy.json and policy.npz")
    return 0


def plot_curve(out: Path) -> None:
    """``learning_curve.png`` from ``learning_curve.csv`` and ``results.json`` in ``out``:
    the training episodes' mean reward per decision, with the baselines' as lines (a
    baseline far below the curve is named in a note instead of squashing the axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.loadtxt(out / "learning_curve.csv", delimiter=",", skiprows=1, ndmin=2)
    steps, per_decision = data[:, 0], data[:, 1]
    record = json.loads((out / "results.json").read_text())
    results = record["results"]
    window = max(1, len(per_decision) // 50)
    smooth = np.convolve(per_decision, np.ones(window) / window, mode="valid")
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    ax.plot(steps, per_decision, ".", ms=2, alpha=0.3, color="tab:blue", label="training episodes")
    ax.plot(steps[window - 1 :], smooth, color="tab:blue", label=f"mean of {window} episodes")
    trained = next(k for k in results if k.endswith("(trained)"))
    lines = (("zero action", "gray"), ("lee (k_R 2, k_Omega 1.5)", "tab:red"), ("predictor (D_hat 0.1 s)", "tab:green"), (trained, "tab:purple"))
    lo = min(float(smooth.min()), results["zero action"]["reward_per_decision_mean"])
    ylo, yhi = 1.3 * lo, 0.05 * abs(lo)
    notes = []
    for name, color in lines:
        value = results[name]["reward_per_decision_mean"]
        if ylo <= value <= yhi:
            ax.axhline(value, color=color, ls="--", lw=1.2, label=f"{name}: {value:.3f}")
        else:
            notes.append(f"{name}: {value:.3g} per decision (off scale)")
    ax.set_ylim(ylo, yhi)
    if notes:
        ax.text(0.99, 0.03, "\n".join(notes), transform=ax.transAxes, ha="right", va="bottom", fontsize=8,
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})
    ax.set_xlabel("training decisions (10 ms each)")
    ax.set_ylabel("mean reward per decision")
    ax.set_title(f"{record['algo'].upper()} on {TRAIN_ENV_ID} (D = 0.1 s); baselines from {len(results[trained]['final_error_deg'])} starts")
    ax.legend(fontsize=7, loc="center right")
    fig.savefig(out / "learning_curve.png", dpi=120)
    plt.close(fig)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    p.add_argument("--steps", type=int, default=400_000, help="training decisions in all (default 400,000)")
    p.add_argument("--envs", type=int, default=64, help=f"sub-envs of the vector env (PPO; default 64; must divide {ROLLOUT})")
    p.add_argument("--rollout", type=int, default=ROLLOUT, help=f"decisions PPO collects per update, over all sub-envs (default {ROLLOUT})")
    p.add_argument("--batch-size", type=int, default=None, help=f"the minibatch (default {BATCH_SIZE} for PPO, 256 for SAC)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-starts", type=int, default=50, help="starts of the final comparison (default 50)")
    p.add_argument("--out", default="results/sb3")
    p.add_argument("--replot", action="store_true", help="only redraw learning_curve.png from the files in --out")
    p.add_argument("--export", metavar="DIR", default=None,
                   help="write policy.json and policy.npz into DIR from its model.zip and vecnormalize.pkl; this loads their "
                        "pickles, which run whatever code they hold: only for a directory you trust")
    a = p.parse_args()
    if a.replot:
        plot_curve(Path(a.out))
        return 0
    if a.export is not None:
        return export_trusted(Path(a.export))
    n_envs = a.envs if a.algo == "ppo" else 1
    if a.algo == "ppo" and (n_envs < 1 or a.rollout < n_envs or a.rollout % n_envs):
        p.error(f"--envs {a.envs}: must divide the {a.rollout} decisions of a PPO rollout (--rollout)")
    if a.batch_size is None:
        a.batch_size = BATCH_SIZE if a.algo == "ppo" else 256
    if a.batch_size < 1:
        p.error(f"--batch-size {a.batch_size}: must be at least 1")
    sb3 = _require_sb3()
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from quadattitude.env.sb3_vec import make_sb3_vec_env

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    torch = sys.modules.get("torch") or __import__("torch")
    # the env steps on MuJoCo's threads, then the updates run on torch's: one torch thread
    # while collecting (the policy's small forward passes beside MuJoCo's threads), all cores
    # for the updates
    cores = max(1, os.cpu_count() or 1)
    from stable_baselines3.common.callbacks import BaseCallback

    class Threads(BaseCallback):
        def _on_rollout_start(self) -> None:
            torch.set_num_threads(1)

        def _on_rollout_end(self) -> None:
            torch.set_num_threads(cores)

        def _on_step(self) -> bool:
            return True

    (out / "monitor").mkdir(exist_ok=True)
    venv = VecMonitor(make_sb3_vec_env(TRAIN_ENV_ID, num_envs=n_envs, seed=a.seed), filename=str(out / "monitor" / "vector"))
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=0.98)
    if a.algo == "ppo":
        model = sb3.PPO("MlpPolicy", venv, n_steps=a.rollout // n_envs, batch_size=a.batch_size, gamma=0.98, gae_lambda=0.95, learning_rate=3e-4,
                        ent_coef=0.0, clip_range=0.2, n_epochs=10, seed=a.seed, verbose=0,
                        policy_kwargs={"net_arch": [128, 128], "log_std_init": -1.0})
    else:
        model = sb3.SAC("MlpPolicy", venv, gamma=0.98, learning_rate=3e-4, buffer_size=300_000, batch_size=a.batch_size, seed=a.seed, verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=a.steps, callback=Threads())
    train_s = time.perf_counter() - t0
    model.save(out / "model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    save_policy(model, venv.obs_rms.mean, venv.obs_rms.var, venv.epsilon, venv.clip_obs, out, _env_meta())

    # the learning curve, from the monitors: mean reward per decision of each training episode
    import csv

    rows = []
    for f in sorted((out / "monitor").glob("*.monitor.csv")):
        with open(f) as fh:
            fh.readline()
            rows += [(float(r["t"]), float(r["r"]), int(r["l"])) for r in csv.DictReader(fh)]
    rows.sort()
    # the monitor's reward is the env's (not normalised); its steps are decisions
    steps = np.cumsum([r[2] for r in rows])
    per_decision = np.array([r[1] / r[2] for r in rows])
    with open(out / "learning_curve.csv", "w") as fh:
        fh.write("decisions,reward_per_decision\n")
        for s_, r_ in zip(steps, per_decision):
            fh.write(f"{s_},{r_:.6f}\n")

    obs_rms, clip = venv.obs_rms, venv.clip_obs

    def trained(obs: np.ndarray) -> np.ndarray:
        norm = np.clip((obs - obs_rms.mean) / np.sqrt(obs_rms.var + venv.epsilon), -clip, clip)
        action, _ = model.predict(norm.astype(np.float32), deterministic=True)
        return action

    seeds = [10_000 + i for i in range(a.eval_starts)]
    lee = ControllerPolicy(qa.Lee())
    predictor = ControllerPolicy(qa.Predictor(delay_model=float(TRAIN_KWARGS["delay"]), control_dt=float(TRAIN_KWARGS["control_period_s"])))
    t1 = time.perf_counter()
    results = {
        f"{a.algo} (trained)": evaluate(trained, seeds),
        "zero action": evaluate(lambda o: np.zeros(3), seeds),
        "lee (k_R 2, k_Omega 1.5)": evaluate(lee, seeds, lee.reset),
        "predictor (D_hat 0.1 s)": evaluate(predictor, seeds, predictor.reset),
    }
    eval_s = time.perf_counter() - t1
    lines = [
        f"{a.algo.upper()} on {TRAIN_ENV_ID}: {a.steps:,} decisions ({a.steps / 100 / 3600:.2f} h of simulated flight), "
        f"{n_envs} sub-env(s) of the native vector env" + (f", rollout {a.rollout}, minibatch {a.batch_size}" if a.algo == "ppo" else "") + f", seed {a.seed}; trained in {train_s / 60:.1f} min, evaluated in {eval_s:.0f} s",
        "",
        f"From the same {len(seeds)} starts (mean start error {results['zero action']['start_error_deg_mean']:.1f} deg), after 3 s:",
        "",
        "| policy | final error mean (deg) | median (deg) | within 5 deg | reward per decision |",
        "|---|---|---|---|---|",
    ]
    for name, r in results.items():
        lines.append(f"| {name} | {r['final_error_deg_mean']:.1f} | {r['final_error_deg_median']:.1f} | {100 * r['within_5_deg']:.0f} % | "
                     f"{r['reward_per_decision_mean']:.3f} |")
    text = "\n".join(lines)
    (out / "results.md").write_text(text + "\n")
    (out / "results.json").write_text(json.dumps({"algo": a.algo, "steps": a.steps, "seed": a.seed, "train_s": train_s,
                                                  "eval_s": eval_s, "results": results}, indent=1) + "\n")

    plot_curve(out)
    print(text)
    print(f"\nwrote {out}/policy.json, policy.npz, model.zip, vecnormalize.pkl, learning_curve.png, results.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""
Train a linear policy with random search
========================================

A policy that learns to stabilise the attitude through the 0.1 s input delay, trained in
seconds with numpy alone: a **linear** policy ``action = clip(K x, -1, 1)`` on
``x = (e_R, Omega)``, where ``e_R = vee(R - R^T) / 2`` (the attitude error vector, a linear
function of the observation's nine entries of R) and Omega the body rate in rad/s, so the
action is a linear function of the observation; ``K`` is a 3 x 6 matrix. It is trained with
*Augmented Random Search* (ARS, the basic version with the best directions, "V1-t") of the
paper "Simple random search provides a competitive approach to reinforcement learning"
(Mania, Guy and Recht, 2018).

Each iteration perturbs ``K`` along random directions, runs every perturbation (``K + nu d``
and ``K - nu d``) as one sub-env of the native vector env of the training id
``quadattitude/AttitudeTrain-v0`` (10 ms decisions, 3 s episodes, D = 0.1 s), and steps
``K`` along the best of them, weighted by how much their two returns differ. No neural
network, no Stable-Baselines3, no PyTorch. Then the trained policy, Lee's controller (the
paper's gains) and the paper's predictor are scored from the same starts on the benchmark
id ``quadattitude/Attitude-v0``: 1 ms decisions, 10 s episodes, starts anywhere on SO(3),
which the policy never trained on.
"""

import time

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import quadattitude as qa
from quadattitude.env import DEFAULT_TORQUE_SCALE_NM as TORQUE_SCALE_NM
from quadattitude.env import ENV_ID, TRAIN_ENV_ID, ControllerPolicy

t_start = time.perf_counter()

# %%
# The set-up
# ----------
# ``N_DIRS`` random directions per iteration, each run with ``+nu`` and ``-nu`` from a
# common start (the same seed for both signs, so their difference is the direction's
# effect, not the start's), and ``N_EVAL`` more sub-envs that run the current, unperturbed
# ``K`` from fixed starts: that is the learning curve. All of it is one vector env of
# ``2 * N_DIRS + N_EVAL`` sub-envs, one MuJoCo batch.

N_DIRS, TOP = 8, 4        # directions per iteration; the best TOP of them make the step
NU, ALPHA = 0.02, 0.03    # perturbation size and step size (ARS's nu and alpha)
ITERATIONS = 16
N_EVAL = 4                # fixed starts of the learning curve
EVAL_SEEDS = [10_000 + i for i in range(N_EVAL)]

n_envs = 2 * N_DIRS + N_EVAL
envs = gym.make_vec(TRAIN_ENV_ID, num_envs=n_envs)  # the native vector env
T = 300                   # decisions per episode of the training id (3 s of 10 ms)
print(f"{TRAIN_ENV_ID}: {n_envs} sub-envs, observation {envs.single_observation_space.shape}, "
      f"action {envs.single_action_space.shape}")


def features(obs):
    """(e_R, Omega) per sub-env from observations (B, 12 + ...): R is obs[:, 0:9] row-major."""
    o = np.asarray(obs, dtype=float)
    e_R = np.stack([o[:, 7] - o[:, 5], o[:, 2] - o[:, 6], o[:, 3] - o[:, 1]], axis=1) / 2  # vee(R - R^T) / 2
    return np.concatenate([e_R, o[:, 9:12]], axis=1)


def act(Ks, obs):
    """One action per sub-env, each with its own matrix: clip(K x, -1, 1)."""
    return np.clip(np.einsum("bij,bj->bi", Ks, features(obs)), -1.0, 1.0).astype(np.float32)


def episode(Ks, seeds):
    """Each sub-env's mean reward per decision over one episode from its seed's start.

    A sub-env that diverges (terminated) is charged -2 for every decision it did not
    reach, the worst attitude cost Psi = 2: ending early must not pay.
    """
    obs, _ = envs.reset(seed=list(seeds))
    total = np.zeros(n_envs)
    alive = np.ones(n_envs, dtype=bool)
    for t in range(T):
        obs, reward, terminated, truncated, _ = envs.step(act(Ks, obs))
        total += np.where(alive, reward, 0.0)
        total -= np.where(alive & terminated, 2.0 * (T - 1 - t), 0.0)
        alive &= ~(terminated | truncated)  # the next_step autoreset starts a new episode: not counted
        if not alive.any():
            break
    return total / T


# %%
# Augmented Random Search
# -----------------------
# ``K`` starts at zero: the zero action, so the first point of the curve is the zero
# action's score. The step is ARS's: ``alpha / (TOP sigma) * sum (r+ - r-) d`` over the
# ``TOP`` directions with the best ``max(r+, r-)``, ``sigma`` the spread of their returns.

rng = np.random.default_rng(0)
K = np.zeros((3, 6))
curve = []
for it in range(ITERATIONS):
    d = rng.standard_normal((N_DIRS, 3, 6))
    Ks = np.concatenate([K + NU * d, K - NU * d, np.repeat(K[None], N_EVAL, axis=0)])
    seeds = [1000 * it + k for k in range(N_DIRS)] * 2 + EVAL_SEEDS  # +d and -d share a start
    r = episode(Ks, seeds)
    r_plus, r_minus, r_now = r[:N_DIRS], r[N_DIRS : 2 * N_DIRS], r[2 * N_DIRS :]
    curve.append(r_now.mean())
    best = np.argsort(-np.maximum(r_plus, r_minus))[:TOP]
    sigma = np.concatenate([r_plus[best], r_minus[best]]).std() + 1e-12
    K = K + ALPHA / (TOP * sigma) * np.einsum("k,kij->ij", r_plus[best] - r_minus[best], d[best])
# the trained K, from the same fixed starts
r = episode(np.repeat(K[None], n_envs, axis=0), (EVAL_SEEDS * n_envs)[:n_envs])
curve.append(r[:N_EVAL].mean())
envs.close()
train_s = time.perf_counter() - t_start

print(f"mean reward per decision on the {N_EVAL} fixed starts: zero action (iteration 0) {curve[0]:.3f}, "
      f"after {ITERATIONS} iterations {curve[-1]:.3f}")
print(f"episodes run: {ITERATIONS * n_envs + n_envs}, {(ITERATIONS + 1) * n_envs * T:,} decisions")
# in N m: K times the torque per unit action (4 N m); columns e_R x, y, z, then Omega x, y, z
print("the trained gains, N m per unit of e_R and per rad/s (Lee's: k_R = 2, k_Omega = 1.5 on the diagonals):")
print(np.array2string(-K * TORQUE_SCALE_NM, precision=2, suppress_small=True))

# %%
# The learning curve
# ------------------

fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
ax.plot(range(len(curve)), curve, "o-", label="linear policy, current K")
ax.axhline(curve[0], color="gray", ls="--", label=f"zero action: {curve[0]:.3f}")
ax.set_xlabel("ARS iteration")
ax.set_ylabel("mean reward per decision")
ax.set_title(f"ARS on {TRAIN_ENV_ID} (D = 0.1 s), {N_EVAL} fixed starts")
ax.legend()

# %%
# Against Lee on the benchmark id
# -------------------------------
# The benchmark id decides every 1 ms for 10 s from starts uniform on SO(3), and observes
# only R and Omega: the first 12 entries, all the policy reads. The same 8 seeds give every
# policy the same starts. Lee's controller (the paper's gains) and, for scale, the paper's
# predictor (D_hat = D) run through :class:`~quadattitude.env.ControllerPolicy`, one
# controller per sub-env.

SEEDS = list(range(20_000, 20_008))


def score(policy, after_step=None):
    """Final attitude error (deg) per start, and whether it diverged."""
    bench = gym.make_vec(ENV_ID, num_envs=len(SEEDS))
    obs, info = bench.reset(seed=SEEDS)
    start = np.degrees(info["attitude_error_rad"])
    final = np.full(len(SEEDS), np.nan)
    diverged = np.zeros(len(SEEDS), dtype=bool)
    alive = np.ones(len(SEEDS), dtype=bool)
    while alive.any():
        obs, _, terminated, truncated, info = bench.step(policy(obs))
        if after_step is not None:
            after_step(terminated, truncated, bench.metadata["autoreset_mode"])
        ended = alive & (terminated | truncated)
        final[ended] = np.degrees(info["attitude_error_rad"][ended])
        diverged |= alive & terminated
        alive &= ~(terminated | truncated)
    bench.close()
    return start, final, diverged


start, final_linear, div_linear = score(lambda obs: np.clip(features(obs) @ K.T, -1.0, 1.0))
lee = ControllerPolicy(qa.Lee())
lee.reset()
_, final_lee, div_lee = score(lee, lee.after_step)
predictor = ControllerPolicy(qa.Predictor(delay_model=0.1))
predictor.reset()
_, final_pred, div_pred = score(predictor, predictor.after_step)
print(f"{ENV_ID}, D = 0.1 s, 10 s, {len(SEEDS)} starts (start error {start.min():.0f}-{start.max():.0f} deg):")
for name, final, div in (("linear (ARS)", final_linear, div_linear), ("lee", final_lee, div_lee),
                         ("predictor", final_pred, div_pred)):
    kept = final[~div]
    median = f"{np.median(kept):.2f} deg" if kept.size else "-"
    print(f"  {name:12s} diverged {int(div.sum())} of {len(SEEDS)}; the others: final error median {median}, "
          f"within 5 deg {int(np.sum(kept < 5.0))} of {len(SEEDS)}")
print(f"wall time {time.perf_counter() - t_start:.0f} s (training {train_s:.0f} s)")

# %%
# What the numbers say
# --------------------
# The cost per decision (minus the reward) falls to about a seventh of the zero action's in
# 16 iterations, and random search, judging only returns, finds gains a fraction of Lee's
# (the printed matrix): Lee's gains lose stability at this delay and diverge from every
# start, while the linear policy diverges from none, and it carries over from the 60 degree
# starts and 10 ms decisions it trained on to starts anywhere on SO(3) and 1 ms decisions.
# It is no predictor: it does not see the commands in flight, so it must stay slow enough
# for the delay, and after 10 s some starts are still several degrees off, where the
# predictor, which integrates its model over the delay, has settled every one. The
# :doc:`../env` page shows what PPO reaches on the same training id.

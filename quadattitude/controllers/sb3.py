"""A trained Stable-Baselines3 policy as a controller: ``--controllers sb3:DIR``.

``DIR`` is what ``benchmarks/train_sb3.py`` writes; the controller reads two files of it,
as data only: ``policy.json`` (the algorithm, the network's layer sizes and activation, the
env it was trained in: decision period, decisions in flight, torque per unit action, the
observation statistics' epsilon and clip) and ``policy.npz`` (the network's weights and the
observation statistics, plain arrays, read with ``allow_pickle=False``). It rebuilds the
network with Stable-Baselines3's own policy class and loads those weights into it.
**Nothing in the directory is executed**: the trainer's ``model.zip`` and
``vecnormalize.pkl`` hold pickles (SB3's format for resuming training) and are never
opened; a directory without ``policy.npz`` is refused. :func:`save_policy` writes the two
files from a trained model; ``python benchmarks/train_sb3.py --export DIR`` converts an
older directory, loading its pickles, which only a directory you trust may do.
The controller rebuilds the training env's observation from what a controller sees:
``(R row-major, omega_body, the last M decisions)`` in float32, normalised with the saved
statistics, takes the policy's deterministic action every ``control_period_s`` and holds
it, torque = action x torque_scale_Nm. So in ``simulate``, ``sweep`` and ``bench`` it acts
exactly as in the training env (``tests/test_env_learning.py``), at whatever delay they run
(its decision record still holds its last M decisions, the in-flight ones of the delay it
was trained for). Needs ``pip install "quadattitude[rl]"``.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate

__all__ = ["SB3Policy", "sb3_spec", "save_policy", "PREFIX", "POLICY_FORMAT"]

#: Controller names ``sb3:DIR`` load the policy in DIR.
PREFIX = "sb3:"
#: Identifies the layout of policy.json / policy.npz.
POLICY_FORMAT = "quadattitude-policy/1"
#: The activations a policy may name (class names of ``torch.nn``), nothing else is looked up.
_ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU"}
_ALGOS = ("ppo", "sac")


def save_policy(model: Any, obs_mean: ArrayLike, obs_var: ArrayLike, obs_epsilon: float, obs_clip: float,
                out: str | Path, meta: dict[str, Any]) -> None:
    """Write ``policy.npz`` and ``policy.json`` for a trained SB3 ``model`` (PPO or SAC with
    ``MlpPolicy``) and its observation statistics (``VecNormalize``'s ``obs_rms`` mean and
    var, epsilon, clip_obs); ``meta`` adds the env's fields (``control_period_s``,
    ``decisions_in_flight``, ``torque_scale_Nm``, ...)."""
    import torch

    out = Path(out)
    policy = model.policy
    algo = type(model).__name__.lower()
    if algo not in _ALGOS:
        raise ValueError(f"save_policy: {type(model).__name__} is not one of {', '.join(a.upper() for a in _ALGOS)}")
    act = next((k for k, v in _ACTIVATIONS.items() if policy.activation_fn is getattr(torch.nn, v)), None)
    if act is None:
        raise ValueError(f"save_policy: activation {policy.activation_fn!r} is not one of {', '.join(_ACTIVATIONS)}")
    state = {f"state/{k}": v.detach().cpu().numpy() for k, v in policy.state_dict().items()}
    np.savez(out / "policy.npz", obs_mean=np.asarray(obs_mean, dtype=np.float64), obs_var=np.asarray(obs_var, dtype=np.float64), **state)
    record = {**meta, "format": POLICY_FORMAT, "algo": algo, "net_arch": policy.net_arch, "activation": act,
              "obs_dim": int(policy.observation_space.shape[0]), "obs_epsilon": float(obs_epsilon), "obs_clip": float(obs_clip)}
    (out / "policy.json").write_text(json.dumps(record, indent=1) + "\n")


def _number(meta: dict[str, Any], key: str, path: Path) -> float:
    v = meta.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"controller sb3:{path}: policy.json has no numeric {key!r}")
    return float(v)


def _read(path: Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """policy.json and policy.npz of ``path``, as data (one-line ValueError otherwise)."""
    meta_file, weights = path / "policy.json", path / "policy.npz"
    if not meta_file.is_file():
        raise ValueError(f"controller sb3:{path}: no policy.json there (train with benchmarks/train_sb3.py)")
    try:
        meta = json.loads(meta_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:  # RecursionError: nested too deep
        raise ValueError(f"controller sb3:{path}: policy.json does not parse: {exc}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"controller sb3:{path}: policy.json is not a record")
    if not weights.is_file():
        raise ValueError(f"controller sb3:{path}: no policy.npz there; quadattitude never unpickles a policy directory's "
                         "model.zip or vecnormalize.pkl (convert a directory you trust: python benchmarks/train_sb3.py --export DIR)")
    if meta.get("format") != POLICY_FORMAT:
        raise ValueError(f"controller sb3:{path}: policy.json is not format {POLICY_FORMAT}")
    if meta.get("algo") not in _ALGOS:
        raise ValueError(f"controller sb3:{path}: unknown algorithm {meta.get('algo')!r} in policy.json ({', '.join(_ALGOS)})")
    if meta.get("activation") not in _ACTIVATIONS:
        raise ValueError(f"controller sb3:{path}: activation {meta.get('activation')!r} in policy.json is not one of {', '.join(_ACTIVATIONS)}")
    for key in ("control_period_s", "decisions_in_flight", "torque_scale_Nm", "obs_dim", "obs_epsilon", "obs_clip"):
        _number(meta, key, path)
    try:
        with np.load(weights, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"controller sb3:{path}: policy.npz is not a weights file: {exc}") from None
    if "obs_mean" not in arrays or "obs_var" not in arrays or not any(k.startswith("state/") for k in arrays):
        raise ValueError(f"controller sb3:{path}: policy.npz lacks obs_mean, obs_var or the network's state")
    return meta, arrays


def _load(path: Path) -> tuple[Any, dict[str, Any], dict[str, NDArray[Any]]]:
    meta, arrays = _read(path)  # before SB3 or torch is imported: a refused directory loads nothing
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        raise ValueError('controller sb3:DIR needs Stable-Baselines3: pip install "quadattitude[rl]"') from None
    import gymnasium
    import torch

    # one thread: a policy call is a small MLP on a few vehicles, and a parent process whose
    # torch started a thread pool deadlocks the sweep's forked workers that use torch
    torch.set_num_threads(1)
    if meta["algo"] == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy as policy_class
    else:
        from stable_baselines3.sac.policies import SACPolicy as policy_class
    obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (int(meta["obs_dim"]),), np.float32)
    act_space = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
    net_arch = meta.get("net_arch")
    policy = policy_class(obs_space, act_space, lambda _: 0.0, net_arch=net_arch,
                          activation_fn=getattr(torch.nn, _ACTIVATIONS[meta["activation"]]))
    state = {k[len("state/"):]: torch.as_tensor(v) for k, v in arrays.items() if k.startswith("state/")}
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise ValueError(f"controller sb3:{path}: policy.npz does not fit the network policy.json describes: {first}") from None
    policy.set_training_mode(False)
    return policy, meta, arrays


class SB3Policy:
    """The policy in ``path`` as a quadattitude controller (see the module docstring).

    Parameters
    ----------
    path
        The directory ``benchmarks/train_sb3.py`` wrote.
    control_dt
        The caller's control period, s (1 ms in the simulator); the policy's decision period
        must be a whole multiple of it.
    """

    def __init__(self, path: str, *, control_dt: float) -> None:
        self.path = Path(path)
        self.model, meta, arrays = _load(self.path)
        self.control_dt = _validate.control_period(control_dt)
        period = float(meta["control_period_s"])
        k = round(period / self.control_dt)
        if k < 1 or abs(k * self.control_dt - period) > 1e-9:
            raise ValueError(f"controller sb3:{path}: its decision period {period:g} s is not a whole multiple of control_dt {self.control_dt:g} s")
        self.hold_steps = int(k)
        self.decisions_in_flight = int(meta["decisions_in_flight"])
        self.torque_scale_Nm = float(meta["torque_scale_Nm"])
        self._mean = np.asarray(arrays["obs_mean"], dtype=np.float64)
        self._std = np.sqrt(np.asarray(arrays["obs_var"], dtype=np.float64) + float(meta["obs_epsilon"]))
        self._clip = float(meta["obs_clip"])
        self.reset()

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """Forget the episode; no decision is in flight (the training env's zero pre-history)."""
        if torque_history is not None and np.any(np.asarray(torque_history) != 0):
            raise ValueError("an sb3 policy was trained with a zero pre-history; torque_history must be None or zeros")
        self._k = 0
        self._decisions: NDArray[np.float32] | None = None
        self._torque: NDArray[np.float64] | None = None

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
        w = np.asarray(omega_body, dtype=np.float64).reshape(-1, 3)
        B = len(R)
        if self._decisions is None:
            self._decisions = np.zeros((B, self.decisions_in_flight, 3), dtype=np.float32)
        if self._k % self.hold_steps == 0:
            # the training env's observation: float32 (R, Omega, decisions in flight), normalised as in training
            obs = np.concatenate([R.reshape(B, 9), w, self._decisions.reshape(B, -1)], axis=1).astype(np.float32)
            norm = np.clip((obs - self._mean) / self._std, -self._clip, self._clip).astype(np.float32)
            action, _ = self.model.predict(norm, deterministic=True)
            action = np.clip(np.asarray(action, dtype=np.float32).reshape(B, 3), -1.0, 1.0)
            if self.decisions_in_flight:
                self._decisions = np.roll(self._decisions, -1, axis=1)
                self._decisions[:, -1] = action
            self._torque = action.astype(np.float64) * self.torque_scale_Nm
        self._k += 1
        assert self._torque is not None
        return self._torque.copy()


def sb3_spec(name: str) -> Any:
    """The :class:`~quadattitude.controllers.ControllerSpec` of ``sb3:DIR`` (no options)."""
    from .base import ControllerSpec

    path = name[len(PREFIX):]
    if not path or not Path(path).is_dir():
        raise ValueError(f"controller {name!r}: {path or '(empty)'} is not a directory of benchmarks/train_sb3.py")
    return ControllerSpec(name=name, factory=functools.partial(SB3Policy, path), options=(), wants_control_dt=True,
                          summary=f"the Stable-Baselines3 policy in {path}")

"""The native vector env as a Stable-Baselines3 ``VecEnv`` (``pip install ".[rl]"``).

    from quadattitude.env.sb3_vec import make_sb3_vec_env
    venv = make_sb3_vec_env("quadattitude/AttitudeTrain-v0", num_envs=64, seed=0)
    model = stable_baselines3.PPO("MlpPolicy", venv)

SB3's vector API differs from Gymnasium's: ``reset()`` returns only observations, ``step``
returns ``dones = terminated | truncated``, and a sub-env that ends is reset in the same call,
its last observation in ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``
set for a time-out (what PPO bootstraps from). :class:`~quadattitude.env.vector.AttitudeVectorEnv`
in ``same_step`` autoreset mode gives exactly that; this adapter only changes the containers.
Stable-Baselines3 is imported when an adapter is made, never by ``import quadattitude``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode

from .vector import AttitudeVectorEnv

__all__ = ["make_sb3_vec_env", "to_sb3"]


def _vec_env_base() -> type:
    try:
        from stable_baselines3.common.vec_env import VecEnv
    except ImportError:
        raise ValueError('the Stable-Baselines3 adapter needs stable-baselines3: pip install "quadattitude[rl]"') from None
    return VecEnv


def to_sb3(env: AttitudeVectorEnv) -> Any:
    """Stable-Baselines3's view (a ``VecEnv``) of an :class:`~quadattitude.env.AttitudeVectorEnv` made with
    ``autoreset_mode="same_step"``."""
    if not isinstance(env, AttitudeVectorEnv):
        raise ValueError(f"to_sb3 needs a quadattitude AttitudeVectorEnv, got {env!r}")
    if env.autoreset_mode is not AutoresetMode.SAME_STEP:
        raise ValueError(f"to_sb3 needs autoreset_mode='same_step' (SB3 resets in the same step), got {env.autoreset_mode.value}")
    base = _vec_env_base()

    class AttitudeSB3VecEnv(base):  # type: ignore[misc, valid-type]
        """SB3 ``VecEnv`` over one :class:`AttitudeVectorEnv` (see the module doc)."""

        def __init__(self, venv: AttitudeVectorEnv) -> None:
            self.venv = venv
            super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
            self._actions: np.ndarray | None = None

        def reset(self) -> np.ndarray:
            seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
            options = self._options[0] if self._options and all(o == self._options[0] for o in self._options) else None
            if options is None and any(self._options):
                raise ValueError("the adapter resets every sub-env with the same options; got different ones per sub-env")
            obs, _ = self.venv.reset(seed=seeds, options=options or None)
            self.reset_infos = [{} for _ in range(self.num_envs)]
            self._reset_seeds()
            self._reset_options()
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
            obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
            dones = terminated | truncated
            infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            for i in np.flatnonzero(dones).tolist():
                infos[i]["terminal_observation"] = info["final_obs"][i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            return obs, rewards.astype(np.float32), dones, infos

        def close(self) -> None:
            self.venv.close()

        def _rows(self, indices: Any) -> list[int]:
            return list(self._get_indices(indices))

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [getattr(self.venv, attr_name)] * len(self._rows(indices))

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            raise AttributeError(f"the sub-envs share one batch; set {attr_name!r} on the vector env itself")

        def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
            raise AttributeError(f"the sub-envs share one batch and have no method {method_name!r} of their own")

        def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper], indices: Any = None) -> list[bool]:
            return [False] * len(self._rows(indices))

        def get_images(self) -> Sequence[np.ndarray | None]:
            return [self.venv.render()] + [None] * (self.num_envs - 1)

    return AttitudeSB3VecEnv(env)


def make_sb3_vec_env(env_id: str = "quadattitude/AttitudeTrain-v0", num_envs: int = 64, *, seed: int | None = None,
                     **kwargs: Any) -> Any:
    """``gymnasium.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point",
    autoreset_mode="same_step", **kwargs)`` as a Stable-Baselines3 ``VecEnv``; ``seed`` seeds
    sub-env i with ``seed + i`` at the first reset (SB3's ``VecEnv.seed``)."""
    venv = gymnasium.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **kwargs)
    out = to_sb3(venv.unwrapped)
    if seed is not None:
        out.seed(seed)
    return out



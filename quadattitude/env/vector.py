"""The attitude env as a native Gymnasium vector env: every sub-env on one :class:`BatchPlant`.

``gymnasium.make_vec("quadattitude/Attitude-v0", num_envs=N)`` (the registered
``vector_entry_point``; ``vectorization_mode="vector_entry_point"`` names it) returns an
:class:`AttitudeVectorEnv`: N vehicles in one MuJoCo batch, one batched delay line, the reward,
termination and truncation computed for all sub-envs at once. It is the single env's physics
path (the same :class:`~quadattitude.plant.BatchPlant`, :class:`~quadattitude.sim.delay.DelayLine`
and readout kernel), so sub-env i reset with seed s follows the single env
``gymnasium.make(id).reset(seed=s)`` step for step, bit for bit, across autoresets too
(``tests/test_vector_env.py`` compares it with ``make_vec(..., "sync")``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..sim.delay import DelayLine, JitterDelayLine, delay_generator
from ..model import CONTROL_DT
from ..plant import BatchPlant, env_readout
from ..plant.params import episode_seed
from ._vector_info import clean, masked, merge, state_info, step_info
from .attitude import _OMEGA_OBS_BOUND, AttitudeEnv
from .rendering import Frames
from .starts import initial_state, sub_env_options, sub_env_seeds
from .registration import make_attitude_env
from .wrappers import ControlPeriod, InputDelay

__all__ = ["AttitudeVectorEnv", "MAX_NUM_ENVS", "make_attitude_vector_env"]

#: The largest ``num_envs``. ``benchmarks/perf_env.py --vector`` measures about 6 KB and, at
#: 1024 sub-envs, about 170k sub-env steps/s on two cores: 65,536 sub-envs would take some
#: 0.4 GB and 0.4 s a step, a batch better split across processes.
MAX_NUM_ENVS: int = 65_536
#: The default MuJoCo threads: one per this many sub-envs, at most the machine's cores (a
#: batch of fewer than 8 steps on one thread).
_ENVS_PER_THREAD: int = 8


def _autoreset_mode(value: object) -> AutoresetMode:
    if isinstance(value, AutoresetMode):
        mode = value
    else:
        key = str(value).lower().replace("_", "").replace("-", "")
        names = {m.value.lower(): m for m in AutoresetMode} | {m.name.lower().replace("_", ""): m for m in AutoresetMode}
        if key not in names:
            raise ValueError(f"autoreset_mode must be one of next_step, same_step, disabled, got {value!r}")
        mode = names[key]
    return mode


class AttitudeVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` attitude envs stepped as one batch: a Gymnasium ``VectorEnv``.

    Each sub-env is the env of ``gymnasium.make(id, **kwargs)`` (:func:`make_attitude_env`:
    :class:`~quadattitude.env.attitude.AttitudeEnv` behind its :class:`InputDelay`, with
    :class:`ControlPeriod` when ``control_period_s`` > 1 ms, and ``TimeLimit``): the same
    spaces, reward, termination, info and reset options, and the same trajectories.

    **Autoreset** (``metadata["autoreset_mode"]``): ``next_step`` (Gymnasium's default): the
    call after a sub-env ended resets it, ignoring its action, and returns its first
    observation with reward 0 and neither flag; ``same_step``: a sub-env that ends is reset
    in the same call, its last observation and info in ``info["final_obs"]`` and
    ``info["final_info"]``; ``disabled``: reset ended sub-envs yourself with
    ``reset(options={"reset_mask": mask})``. An autoreset draws the new start from the
    sub-env's own generator, as ``env.reset()`` without a seed does.

    **Seeds**: ``reset(seed=s)`` seeds sub-env i with ``s + i`` (a list gives one each), the
    starts and the noise streams of sub-env i those of the single env reset with that seed.

    **Info** follows Gymnasium's vector convention: each key an array over the sub-envs
    with a boolean mask ``info["_key"]`` of the sub-envs that have it (``diverged_reason``
    only where one diverged; the step's keys not for a sub-env that was just reset).

    **Actions** ``(num_envs, 3)``, any real dtype. A row with a NaN or an infinity ends only
    that sub-env: terminated, not stepped, reward 0, ``info["diverged_reason"]`` saying so.

    **Reset options**: those of the single env, for every sub-env reset; ``R0`` and
    ``omega0`` may also be given per sub-env, ``(num_envs, 3, 3)`` and ``(num_envs, 3)``,
    and ``action_history`` ``(num_envs, N, 3)``; ``reset_mask`` (bool ``(num_envs,)``)
    resets only those sub-envs.

    Parameters
    ----------
    num_envs
        Sub-envs, 1 to ``MAX_NUM_ENVS`` (``quadattitude.env.vector``).
    max_episode_steps
        Decisions per episode before truncation (``make_vec`` passes the id's: 10,000 for
        ``Attitude-v0``, 300 for ``AttitudeTrain-v0``); default 10 s of decisions.
    autoreset_mode
        ``"next_step"`` (default), ``"same_step"`` or ``"disabled"`` (or Gymnasium's enum).
    nthread
        Threads of the MuJoCo batch; default one per 8 sub-envs, at most the machine's cores.
    ``**env_kwargs``
        The single env's, :func:`~quadattitude.env.make_attitude_env`'s (delay, scenario, control_period_s,
        observe_in_flight, dtype, render_mode of sub-env 0, ...), validated by it.
    """

    def __init__(self, num_envs: int, *, max_episode_steps: int | None = None, autoreset_mode: Any = AutoresetMode.NEXT_STEP,
                 nthread: int | None = None, **env_kwargs: Any) -> None:
        self.num_envs = N = _validate.integer(num_envs, "num_envs", low=1, high=MAX_NUM_ENVS)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        # the single env validates every option with its own message and gives the spaces
        self._single = single = make_attitude_env(**env_kwargs)
        inner: AttitudeEnv = single.unwrapped
        delay: InputDelay | None = None
        period: ControlPeriod | None = None
        env: gymnasium.Env = single
        while isinstance(env, gymnasium.Wrapper):
            if isinstance(env, InputDelay):
                delay = env
            elif isinstance(env, ControlPeriod):
                period = env
            env = env.env
        assert delay is not None
        self._inner, self._period = inner, period
        self.substeps = period.substeps if period is not None else 1
        self.reward_scale = period.reward_scale if period is not None else 1.0
        if max_episode_steps is None:
            max_episode_steps = round(10.0 / (self.substeps * CONTROL_DT))
        self.max_episode_steps = _validate.integer(max_episode_steps, "max_episode_steps", low=1)
        if nthread is None:
            nthread = max(1, min(os.cpu_count() or 1, N // _ENVS_PER_THREAD))
        nthread = _validate.integer(nthread, "nthread", low=1, high=1024)

        self.metadata = {**single.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = inner.render_mode
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, N)
        self.action_space = batch_space(self.single_action_space, N)
        self.dtype = inner.dtype
        self._obs_low = np.asarray(self.single_observation_space.low)
        self._obs_high_box = np.asarray(self.single_observation_space.high)

        self.plant = BatchPlant([inner.plant.params[0]] * N, control_dt=CONTROL_DT, nthread=nthread)
        params = self.plant.params[0]
        self._seeded = params.noisy or params.disturbed or delay.delay_process is not None
        self._noise_seeded = params.noisy or params.disturbed
        self.delay_steps = delay.delay_steps
        self._line = DelayLine(delay.delay_s, control_dt=CONTROL_DT, n_inputs=3, batch_size=N)
        self._jitter = None
        if delay.delay_process is not None:
            self._jitter = JitterDelayLine.around(self.delay_steps, delay.delay_process, CONTROL_DT, n_inputs=3, batch_size=N)
        self._observe_line = delay.observe_in_flight
        self._observe_decisions = period is not None and period.observe_in_flight
        self._decisions = np.zeros((N, period.decisions_in_flight if period is not None else 0, 3))

        self._rngs: list[np.random.Generator | None] = [None] * N
        self._steps = np.zeros(N, dtype=np.int64)  # decisions since each sub-env's reset
        self._ended = np.zeros(N, dtype=bool)  # ended at the last call: reset at this one (next_step)
        self._started = False
        self._obs = np.zeros((N, self.single_observation_space.shape[0]), dtype=self.dtype)
        self._obs12 = np.zeros((N, 12))
        self._scalars = np.zeros((N, 6))  # env_readout's per-row values
        inner = self._inner
        self._frames = Frames(inner.width, inner.height, inner.camera, inner.msaa, inner.shadows)  # sub-env 0's

    # -- the vector API --------------------------------------------------------------------

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[NDArray[Any], dict[str, Any]]:
        """Reset every sub-env (or those of ``options["reset_mask"]``); see the class doc."""
        N = self.num_envs
        seeds = sub_env_seeds(seed, self.num_envs)
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict, got {options!r}")
        options = dict(options)
        mask = np.ones(N, dtype=bool)
        if "reset_mask" in options:
            given = options.pop("reset_mask")
            mask = np.asarray(given)
            if mask.dtype != np.bool_ or mask.shape != (N,) or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a boolean array of shape ({N},) with at least one True, got {given!r}")
        history = options.pop("action_history", None)
        per_row = sub_env_options(options, mask, self.num_envs, self._inner.init_max_angle_rad, self._inner.init_max_rate_rad_s)
        if history is not None:
            history = self._history(history, mask)
        if not self._started and not mask.all():
            raise ValueError("options['reset_mask']: the first reset resets every sub-env")
        for i in np.flatnonzero(mask).tolist():
            if seeds[i] is not None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        info = self._restart(mask, per_row, history, [seeds[i] for i in np.flatnonzero(mask).tolist()])
        self._started = True
        return self._obs.copy(), info

    def step(self, actions: ArrayLike) -> tuple[NDArray[Any], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """Issue one decision per sub-env; see the class doc."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        N, plant, inner = self.num_envs, self.plant, self._inner
        issued = self._actions(actions)
        mode = self.autoreset_mode
        if mode is AutoresetMode.DISABLED and self._ended.any():
            raise RuntimeError(f"sub-envs {np.flatnonzero(self._ended).tolist()} have ended; with autoreset_mode disabled, "
                               "reset them with reset(options={'reset_mask': mask}) before stepping")
        resetting = self._ended.copy() if mode is AutoresetMode.NEXT_STEP else np.zeros(N, dtype=bool)
        if np.isfinite(issued).all():
            bad = np.zeros(N, dtype=bool)
        else:
            bad = ~np.isfinite(issued).all(axis=1) & ~resetting  # a reset sub-env ignores its action
        if bad.any():
            issued[bad] = 0.0
            plant.stop(bad, "non-finite action")
        if resetting.any():
            plant.stop(resetting & plant.alive, "reset")  # being reset: not stepped (a truncated row is still live)
        moving = plant.alive.copy()
        n_moving = int(moving.sum())

        # the readout arrays keep each sub-env's last values: a sub-env that ends within a held
        # decision keeps its last step's, one that does not move this call its last readout
        total = np.zeros(N)
        applied = np.zeros((N, 3), dtype=self.dtype)
        torque_applied = np.zeros((N, 3))
        substeps = np.zeros(N, dtype=np.int64)
        s = inner.torque_scale_Nm
        with np.errstate(over="ignore", invalid="ignore"):  # a huge action is an infinite torque, which ends its row
            for _ in range(self.substeps if n_moving else 0):
                stepping = plant.alive.copy()
                n = int(stepping.sum())
                if n == 0:
                    break
                out = self._jitter.push(issued) if self._jitter is not None else self._line.push(issued)
                if self.dtype != np.float64:
                    out = out.astype(self.dtype)  # the single env's delay hands the env its action in the action dtype
                torque_cmd = np.multiply(out, s, dtype=np.float64)
                applied_now = plant.actuate(torque_cmd)
                plant.step()
                plant.sense()
                # the single env's readout and reward (AttitudeEnv._readout), row by row
                env_readout(plant.R_measured, plant.omega_measured, plant.R, plant.omega_body, applied_now,
                                           inner._obs_high, inner._torque_cost_cap, _OMEGA_OBS_BOUND, inner.rate_weight,
                                           inner.torque_weight, stepping, self._obs12, self._scalars, total)
                if n == n_moving:  # every sub-env that moves this call still does
                    applied, torque_applied = out, applied_now.copy()
                    substeps += 1
                else:  # one ended within the held decision: it keeps its last step's values
                    applied = np.where(stepping[:, None], out, applied)
                    torque_applied = np.where(stepping[:, None], applied_now, torque_applied)
                    substeps += stepping
        obs12, scal = self._obs12, self._scalars
        cost_rate, cost_torque = scal[:, 3].copy(), scal[:, 4].copy()
        # a held decision's reward is the scaled sum of its steps' (ControlPeriod), else the step's own
        rewards = np.where(moving, self.reward_scale * total if self._period is not None else scal[:, 5], 0.0)
        terminated = (moving & ~plant.alive) | bad
        self._steps[moving] += 1
        truncated = moving & (self._steps >= self.max_episode_steps)
        if self._observe_decisions and self._decisions.shape[1]:
            self._decisions[moving] = np.roll(self._decisions[moving], -1, axis=1)
            self._decisions[moving, -1] = issued[moving]
        if n_moving == N:
            self._obs[:] = self._observation(obs12)
        elif n_moving:
            self._obs[moving] = self._observation(obs12)[moving]
        info = step_info(self.plant, self._period is not None, moving, bad, scal, cost_rate, cost_torque, torque_applied, terminated, issued,
                         applied, substeps)
        ended = terminated | truncated
        if mode is AutoresetMode.SAME_STEP and ended.any():
            final_info = masked(info, ended)
            final_obs = np.full(N, None, dtype=object)
            for i in np.flatnonzero(ended).tolist():
                final_obs[i] = self._obs[i].copy()
            for key in [k for k in info if not k.startswith("_")]:
                info["_" + key] = info["_" + key] & ~ended
            merge(info, self._autoreset(ended))
            info.update(final_obs=final_obs, _final_obs=ended.copy(), final_info=clean(final_info), _final_info=ended.copy())
            self._ended = np.zeros(N, dtype=bool)
        else:
            if resetting.any():
                merge(info, self._autoreset(resetting))
            self._ended = ended
        every = n_moving == N and not ended.any()  # every key for every sub-env: nothing to clean
        return self._obs.copy(), rewards, terminated, truncated, info if every else clean(info)

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame of sub-env 0 (``render_mode="rgb_array"``), as the single env renders."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() was called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        return self._frames.render(self.plant.quat_wxyz[0])

    def close_extras(self, **kwargs: Any) -> None:
        """Free sub-env 0's renderer."""
        self._frames.close()
        self._single.close()

    # -- internals ---------------------------------------------------------------------------

    def _actions(self, actions: ArrayLike) -> NDArray[np.float64]:
        N = self.num_envs
        a = np.asarray(actions)
        if a.shape != (N, 3) or a.dtype.kind not in "fiu":
            raise ValueError(f"actions must be a real array of shape ({N}, 3), a torque per sub-env, got shape {a.shape} dtype {a.dtype}")
        return a.astype(np.float64)  # a copy: the rows of non-finite actions are zeroed in it

    def _history(self, history: ArrayLike, mask: NDArray[np.bool_]) -> NDArray[np.float64]:
        if self._jitter is not None:
            raise ValueError("action_history needs the constant delay; delay_process makes it vary")
        n, N = self.delay_steps, self.num_envs
        h = np.asarray(history, dtype=float)
        if h.shape == (n, 3):
            h = np.broadcast_to(h, (N, n, 3))
        h = _validate.finite_vector(h, (N, n, 3), "action_history")
        return h[mask]

    def _autoreset(self, rows: NDArray[np.bool_]) -> dict[str, Any]:
        """Reset the sub-envs of ``rows`` as ``env.reset()`` does: no seed, no options."""
        n = int(rows.sum())
        return self._restart(rows, [{}] * n, None, [None] * n)

    def _restart(self, mask: NDArray[np.bool_], per_row: list[dict[str, Any]], history: NDArray[np.float64] | None,
                 seeds: list[int | None]) -> dict[str, Any]:
        """Start the sub-envs of ``mask`` (per-row options, pre-history, seeds) and read out
        their first observation; returns their reset info (vector convention)."""
        ids = np.flatnonzero(mask).tolist()
        inner = self._inner
        quats, omegas, plant_seeds, line_rngs = [], [], [], []
        for i, opts, seed in zip(ids, per_row, seeds):
            if self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random()
            rng = self._rngs[i]
            q, w = initial_state(rng, opts, inner.init_max_angle_rad, inner.init_max_rate_rad_s)
            quats.append(q)
            omegas.append(w)
            if self._seeded:  # the episode's seed: reset's, else one draw of the generator (AttitudeEnv.episode_seed)
                base = seed if seed is not None else int(rng.integers(2**63))
                plant_seeds.append(episode_seed(base, 0))
                line_rngs.append(delay_generator(episode_seed(base, 0)))
        q, w = np.array(quats), np.array(omegas)
        noise = plant_seeds if self._noise_seeded else None
        plant = self.plant
        if mask.all():  # every sub-env: the plant's and the lines' own reset
            plant.reset(q, w, noise)
            self._line.reset(history)
            if self._jitter is not None:
                self._jitter.reset(line_rngs)
            plant.sense()
        else:
            plant.reset_rows(mask, q, w, noise)
            self._line.reset_rows(mask, history)
            if self._jitter is not None:
                self._jitter.reset_rows(mask, line_rngs)
            plant.sense(mask)
        self._steps[mask] = 0
        self._ended[mask] = False
        self._decisions[mask] = 0.0
        env_readout(plant.R_measured, plant.omega_measured, plant.R, plant.omega_body, np.zeros((self.num_envs, 3)),
                                   inner._obs_high, inner._torque_cost_cap, _OMEGA_OBS_BOUND, inner.rate_weight, inner.torque_weight,
                                   mask, self._obs12, self._scalars, np.zeros(self.num_envs))
        self._obs[mask] = self._observation(self._obs12)[mask]
        info = state_info(np.zeros(self.num_envs), plant, self._scalars[:, 0], self._scalars[:, 1])
        return {k: v for key, value in info.items() for k, v in ((key, value), ("_" + key, mask.copy()))}

    def _observation(self, obs12: NDArray[np.float64]) -> NDArray[Any]:
        obs = obs12 if self.dtype == np.float64 else obs12.astype(self.dtype)
        if self._observe_line and self.delay_steps:
            pending = self._line.in_flight().reshape(self.num_envs, -1).astype(self.dtype)
            obs = np.concatenate([obs, np.clip(pending, self._obs_low[12:], self._obs_high_box[12:])], axis=1)
        elif self._observe_decisions and self._decisions.shape[1]:
            pending = self._decisions.reshape(self.num_envs, -1).astype(self.dtype)
            obs = np.concatenate([obs, np.clip(pending, self._obs_low[12:], self._obs_high_box[12:])], axis=1)
        return obs


def make_attitude_vector_env(num_envs: int = 1, **kwargs: Any) -> AttitudeVectorEnv:
    """The registered ``vector_entry_point`` of both ids: :class:`AttitudeVectorEnv`."""
    return AttitudeVectorEnv(num_envs, **kwargs)


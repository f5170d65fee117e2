"""Gymnasium wrappers. :class:`InputDelay` is the benchmark's FIFO input delay.

It delays every action by ``D`` seconds with the core's :class:`~quadattitude.sim.delay.DelayLine`,
the one delay line of the simulator and the sweeps: the inner env receives at step k the
action issued at step ``k - N``, ``N = D / dt`` (the sampled transport PDE of eq. 6, giving
the plant ``U(t - D)`` of eq. 1). It works on any env with a ``Box`` action space.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..sim.delay import DelayLine, JitterDelayLine, delay_generator
from ..plant.params import episode_seed

__all__ = ["InputDelay", "ControlPeriod"]


def _with_actions(env: gymnasium.Env, n: int) -> spaces.Box:
    """``env``'s one-dimensional Box observation space with ``n`` actions appended (their
    bounds the action space's): the space of an observation with the actions in flight."""
    inner = env.observation_space
    if not (isinstance(inner, spaces.Box) and len(inner.shape) == 1):
        raise ValueError(f"observe_in_flight needs a one-dimensional Box observation space, got {inner!r}")
    a_low = np.asarray(env.action_space.low, dtype=inner.dtype).ravel()
    a_high = np.asarray(env.action_space.high, dtype=inner.dtype).ravel()
    return spaces.Box(
        low=np.concatenate([inner.low, np.tile(a_low, n)]),
        high=np.concatenate([inner.high, np.tile(a_high, n)]),
        dtype=inner.dtype,
    )


class InputDelay(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Delay the actions of ``env`` by ``delay_s`` seconds (a FIFO of N = D / dt actions).

    At step k the wrapper records the action ``a_k`` and steps the inner env with
    ``a_{k-N}``; for ``k < N`` it uses the pre-history loaded at reset (zeros by default,
    the paper's ``U(theta)``, ``theta in [-D, 0)``). With ``N = 0`` it passes actions through.

    The delayed system's state is the inner state *and* the N actions in flight; with
    ``observe_in_flight=True`` they are appended to a flat ``Box`` observation, oldest
    first (the next one applied first), so the observation is Markov.

    Parameters
    ----------
    env
        The env to delay; its action space must be a ``Box``.
    delay_s
        Delay D in s: finite, >= 0 and a whole multiple of ``control_dt``; rejected with
        the core's message otherwise.
    control_dt
        Duration of one env step in s. ``None`` takes ``env.unwrapped.dt`` (the attitude
        env's 1 ms control period, or a Gymnasium MuJoCo env's ``dt``).
    delay_process
        ``(delay_min_s, delay_max_s, delay_hold_prob)``: a varying delay around ``delay_s``
        (:class:`~quadattitude.sim.delay.JitterDelayLine`), seeded from the inner env's
        ``episode_seed()`` when it has one (the attitude env), so that it draws the lags
        :func:`quadattitude.simulate` draws for the same scenario and seed.
    observe_in_flight
        Append the actions in flight, flattened (N x action size), to the observation.
        Needs a one-dimensional ``Box`` observation space. Their bounds are the action
        space's: an out-of-bounds action leaves the observation space while it is in flight.

    Notes
    -----
    ``reset(options={"action_history": h, ...})`` loads the pre-history, ``h`` of shape
    ``(N, *action_shape)``, oldest first; the remaining options go to the inner env.
    ``info`` gains ``"action_issued"`` (``a_k``) and ``"action_applied"`` (``a_{k-N}``).

    Examples
    --------
    >>> import gymnasium as gym
    >>> env = InputDelay(gym.make("Pendulum-v1"), delay_s=0.1)  # Pendulum: dt = 0.05 s
    >>> env.delay_steps
    2
    """

    def __init__(
        self,
        env: gymnasium.Env,
        delay_s: float,
        *,
        control_dt: float | None = None,
        observe_in_flight: bool = False,
        delay_process: tuple[float, float, float] | None = None,
    ) -> None:
        recorded: dict[str, Any] = {"delay_s": delay_s, "control_dt": control_dt, "observe_in_flight": observe_in_flight}
        if delay_process is not None:
            recorded["delay_process"] = delay_process
        gymnasium.utils.RecordConstructorArgs.__init__(self, **recorded)
        gymnasium.Wrapper.__init__(self, env)
        if not isinstance(env.action_space, spaces.Box):
            raise ValueError(f"InputDelay needs a Box action space, got {env.action_space!r}")
        if control_dt is None:
            control_dt = getattr(env.unwrapped, "dt", None)
            if control_dt is None:
                raise ValueError(
                    f"{env.unwrapped!r} has no `dt`; pass control_dt, the duration of one step in s"
                )
        if not isinstance(observe_in_flight, (bool, np.bool_)):
            raise ValueError(f"observe_in_flight must be True or False, got {observe_in_flight!r}")
        self.control_dt = _validate.control_period(control_dt)
        self._action_shape: tuple[int, ...] = tuple(env.action_space.shape)
        self._action_dtype = env.action_space.dtype
        n_inputs = int(np.prod(self._action_shape))
        # DelayLine validates the delay with the core's message (name "delay")
        self._line = DelayLine(delay_s, control_dt=self.control_dt, n_inputs=n_inputs)
        self.delay_process = delay_process
        self._jitter: JitterDelayLine | None = None
        if delay_process is not None:
            if observe_in_flight:
                raise ValueError("observe_in_flight needs the constant delay; delay_process makes it vary")
            self._jitter = JitterDelayLine.around(self._line.delay_steps, delay_process, self.control_dt, n_inputs=n_inputs)
        self.delay_steps: int = int(self._line.delay_steps)
        self.delay_s: float = self.delay_steps * self.control_dt
        self.observe_in_flight = bool(observe_in_flight)
        # set by quadattitude.env.make_attitude_env: the delay is then already one of the
        # registered env's kwargs, so this wrapper must not add itself to env.spec again
        self._recorded_in_env_kwargs = False

        if self.observe_in_flight:
            self.observation_space = _with_actions(env, self.delay_steps)

    @property
    def spec(self) -> gymnasium.envs.registration.EnvSpec | None:
        """The env spec; for the registered attitude env the delay is in its kwargs."""
        if self._recorded_in_env_kwargs:
            return self.env.spec
        return super().spec

    def in_flight(self) -> NDArray[np.float64]:
        """Actions issued but not yet applied, oldest first, shape ``(N, *action_shape)``."""
        return self._line.in_flight().reshape((self.delay_steps,) + self._action_shape)

    def _augment(self, observation: Any) -> Any:
        if not self.observe_in_flight:
            return observation
        # an action outside the action space is applied as given but observed clipped to
        # it, so the observation stays inside its declared box (ClipAction makes them agree)
        pending = self._line.in_flight().ravel().astype(self.observation_space.dtype)
        if pending.size:
            pending = np.clip(pending, self.observation_space.low[-pending.size:], self.observation_space.high[-pending.size:])
        return np.concatenate([np.asarray(observation), pending])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the inner env and load the delay line's pre-history (zeros by default)."""
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict, got {options!r}")
        inner_options = None if options is None else dict(options)
        history: ArrayLike | None = None
        if inner_options is not None and "action_history" in inner_options:
            history = _validate.finite_vector(
                inner_options.pop("action_history"),
                (self.delay_steps,) + self._action_shape,
                "action_history",
            ).reshape(self.delay_steps, -1)
        obs, info = self.env.reset(seed=seed, options=inner_options)
        self._line.reset(history)
        if self._jitter is not None:
            if history is not None:
                raise ValueError("action_history needs the constant delay; delay_process makes it vary")
            # the stream quadattitude.simulate draws: a child of the episode's seed sequence
            source = getattr(self.env.unwrapped, "episode_seed", None)
            base = int(source()) if callable(source) else (seed if seed is not None else int(self.np_random.integers(2**63)))
            self._jitter.reset([delay_generator(episode_seed(base, 0))])
        return self._augment(obs), info

    def step(self, action: ArrayLike) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Issue ``action`` now; step the inner env with the action issued N steps ago."""
        # checked here, not when it comes out of the line N steps later
        issued = _validate.finite_vector(action, self._action_shape, "action")
        # in the action space's dtype, as the inner env would receive it undelayed
        line_out = self._jitter.push(issued.reshape(1, -1))[0] if self._jitter is not None else self._line.push(issued.ravel())
        applied = line_out.reshape(self._action_shape)  # a new array: push returns one
        if applied.dtype != self._action_dtype:
            applied = applied.astype(self._action_dtype)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        info = dict(info)
        info["action_issued"] = issued.copy()
        info["action_applied"] = applied.copy()
        return self._augment(obs), reward, terminated, truncated, info


class ControlPeriod(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Hold each action for ``k = control_period_s / dt`` steps of ``env`` (an action repeat).

    One step of this wrapper is k steps of ``env`` with the same action: the observation is
    the one after the k-th (or after the step that ends the episode, which stops the
    repeat), the reward ``reward_scale`` times the sum of the k rewards, ``info`` the last
    step's plus ``"substeps"`` (how many ran). Around the attitude env's 1 ms steps and its
    :class:`InputDelay`, the delay stays exact on the 1 ms grid whatever the period: the
    delay line still shifts by N = D / 1 ms; only the decisions are k ms apart. So
    ``ControlPeriod(env, k ms)`` stepped once with ``a`` equals ``env`` stepped k times
    with ``a`` exactly (``tests/test_env.py``).

    Parameters
    ----------
    env
        The env to wrap (for the attitude env: the delayed one, :func:`make_attitude_env`).
    control_period_s
        Time between decisions, s: a whole multiple (>= 1) of ``env.unwrapped.dt``.
    reward_scale
        Factor on the summed reward (``dt / control_period_s`` makes it the mean of the k).
    observe_in_flight
        Append the decisions still in flight to the observation, oldest first: the last
        M = ceil(D / control_period_s) actions, with D the inner :class:`InputDelay`'s
        delay; with them the observation is Markov (the N commands in flight on the 1 ms
        grid are these M, each held k ms). The pre-history before t = 0 is zeros. The inner
        :class:`InputDelay` must not observe its own (1 ms) queue then.
    """

    def __init__(self, env: gymnasium.Env, control_period_s: float, *, reward_scale: float = 1.0, observe_in_flight: bool = False) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(
            self, control_period_s=control_period_s, reward_scale=reward_scale, observe_in_flight=observe_in_flight,
        )
        gymnasium.Wrapper.__init__(self, env)
        dt = getattr(env.unwrapped, "dt", None)
        if dt is None:
            raise ValueError(f"{env.unwrapped!r} has no `dt`; ControlPeriod needs the duration of one inner step")
        period = _validate.hold_period(control_period_s)
        k = round(period / dt)
        if k < 1 or abs(k * dt - period) > 1e-9 * max(1.0, period):
            raise ValueError(f"control_period_s must be a whole multiple of the env's step {dt:g} s, got {control_period_s!r}")
        self.substeps: int = int(k)
        self.control_period_s: float = k * dt
        # one frame per decision: RecordVideo and friends read the rate from here
        fps = 1.0 / self.control_period_s
        self.metadata = {**env.metadata, "render_fps": round(fps) if abs(fps - round(fps)) < 1e-9 else fps}
        self.reward_scale = float(_validate.nonnegative(reward_scale, "reward_scale"))
        if not isinstance(observe_in_flight, (bool, np.bool_)):
            raise ValueError(f"observe_in_flight must be True or False, got {observe_in_flight!r}")
        self.observe_in_flight = bool(observe_in_flight)
        self._action_shape: tuple[int, ...] = tuple(env.action_space.shape or ())
        delay_steps = 0
        try:
            delay_steps = int(env.get_wrapper_attr("delay_steps"))
        except AttributeError:
            delay_steps = 0
        #: decisions in flight at a decision time: M = ceil(N / k)
        self.decisions_in_flight: int = -(-delay_steps // self.substeps)
        self._decisions = np.zeros((self.decisions_in_flight,) + self._action_shape)
        if self.observe_in_flight:
            try:
                if env.get_wrapper_attr("observe_in_flight"):
                    raise ValueError("the inner InputDelay observes its 1 ms queue already; let ControlPeriod observe the decisions instead")
            except AttributeError:
                pass
            self.observation_space = _with_actions(env, self.decisions_in_flight)
        # set by make_attitude_env, whose kwargs hold the period: not added to env.spec again
        self._recorded_in_env_kwargs = False

    @property
    def spec(self) -> gymnasium.envs.registration.EnvSpec | None:
        """The env spec; for the registered attitude env the period is in its kwargs."""
        if self._recorded_in_env_kwargs:
            return self.env.spec
        return super().spec

    def _augment(self, observation: Any) -> Any:
        if not self.observe_in_flight:
            return observation
        pending = self._decisions.ravel().astype(self.observation_space.dtype)
        if pending.size:
            pending = np.clip(pending, self.observation_space.low[-pending.size:], self.observation_space.high[-pending.size:])
        return np.concatenate([np.asarray(observation), pending])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Reset the inner env; no decision is in flight (the pre-history is zeros)."""
        if self.observe_in_flight and options is not None and "action_history" in options:
            raise ValueError("action_history is a 1 ms pre-history; with ControlPeriod's observe_in_flight the pre-history is zeros")
        obs, info = self.env.reset(seed=seed, options=options)
        self._decisions[:] = 0.0
        return self._augment(obs), info

    def step(self, action: ArrayLike) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold ``action`` for k inner steps (fewer if the episode ends first)."""
        total = 0.0
        terminated = truncated = False
        info: dict[str, Any] = {}
        obs: Any = None
        n = 0
        for n in range(1, self.substeps + 1):  # noqa: B007 - n counts the steps that ran
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        if self.decisions_in_flight:
            self._decisions = np.roll(self._decisions, -1, axis=0)
            self._decisions[-1] = np.asarray(action, dtype=float).reshape(self._action_shape)
        info = dict(info)
        info["substeps"] = n
        return self._augment(obs), self.reward_scale * total, terminated, truncated, info

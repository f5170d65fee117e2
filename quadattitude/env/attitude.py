"""The attitude env: the benchmark's plant as a Gymnasium env (a :class:`BatchPlant` of one).

``gymnasium.make("quadattitude/Attitude-v0", delay=0.1)`` builds :class:`AttitudeEnv`, the
undelayed plant of eq. (1) on ``models/quadrotor.xml`` (one env step = one 1 ms control
period = one ``mj_step``), wrapped in :class:`~quadattitude.env.wrappers.InputDelay`, the
core's FIFO delay line. The env drives the same :class:`~quadattitude.plant.BatchPlant` as
:func:`quadattitude.simulate` (sense, actuate, step; the same divergence rule), so driving a
controller through it reproduces ``simulate`` sample for sample (``tests/test_env.py``).
This module adds only what is the env's own: spaces, reward, reset options, rendering.
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT
from ..plant import BatchPlant, EndKind, PlantParams, Scenario, env_readout
from ..plant.params import episode_seed
from ..sim.initial import RANDOM_RATE_MAX
from ..sim.metrics import DIVERGED_RATE
from .rendering import Frames, render_settings
from .starts import angle_bound, env_plant, initial_state, rate_bound

__all__ = [
    "AttitudeEnv",
    "DEFAULT_DELAY_S",
    "DEFAULT_HORIZON_S",
    "DEFAULT_TORQUE_SCALE_NM",
    "DEFAULT_RATE_WEIGHT",
    "DEFAULT_TORQUE_WEIGHT",
    "DEFAULT_INIT_MAX_RATE",
    "initial_state",
]

#: Default input delay D in s: the paper's headline case (section 5).
DEFAULT_DELAY_S: float = 0.1
#: Episode length in s, the default of :func:`quadattitude.simulate`; the registered
#: ``max_episode_steps`` is this over the 1 ms control period (10000 steps).
DEFAULT_HORIZON_S: float = 10.0
#: Torque per unit action, N m. The paper's scenario peaks at 2.17 N m (predictor at any
#: paper delay, Lee while it is stable), and any start with ``|Omega| <= 1`` rad/s asks Lee for at
#: most ``k_R + k_Omega + |Omega x I Omega|`` = 3.53 N m. A power of two keeps
#: ``torque = action * scale`` exact for ``action = torque / scale``.
DEFAULT_TORQUE_SCALE_NM: float = 4.0
#: w in the reward, s^2 / rad^2: ``|Omega| = 1`` rad/s costs as much as Psi = 0.1 (26 degrees).
DEFAULT_RATE_WEIGHT: float = 0.1
#: c in the reward, 1 / (N m)^2: the paper's initial torque (2 N m) costs 0.04.
DEFAULT_TORQUE_WEIGHT: float = 0.01
#: Default bound on the random initial ``|Omega|``, rad/s (the paper starts at 0.55 rad/s);
#: the sweep's ``--initial random:N`` uses the same bound and sampler.
DEFAULT_INIT_MAX_RATE: float = RANDOM_RATE_MAX

_FLOAT64 = np.dtype(np.float64)
# |R_ij| <= 1; the margin admits the few-ulp rounding of the quaternion -> matrix map
# (a 180 degree turn about (1, 1, 0) / sqrt(2) gives R_01 = 1 + 2.2e-16).
_R_ENTRY_BOUND = 1.0 + 1e-9
# An episode ends at the first |Omega| > DIVERGED_RATE; one 1 ms step adds |u| dt / I_min,
# so a terminal observation stays below twice the threshold unless |u| > 8000 N m.
_OMEGA_OBS_BOUND = 2.0 * DIVERGED_RATE
class AttitudeEnv(gymnasium.Env, gymnasium.utils.EzPickle):
    """The quadrotor attitude plant of eq. (1) on MuJoCo, without the input delay.

    ``R' = R hat(Omega)``, ``I Omega' = -Omega x I Omega + u`` on the project's MJCF
    (``models/quadrotor.xml``): one body on a ball joint, body-frame torque motors, RK4 at
    1 ms. One :meth:`step` holds the torque for one control period
    ``dt = 1 ms`` (one ``mj_step``). The input delay D of eq. (1) is
    :class:`~quadattitude.env.InputDelay`, which ``gymnasium.make`` adds from the
    ``delay`` kwarg (:func:`~quadattitude.env.make_attitude_env`).

    **Observation** ``Box((12,), float64)`` (``dtype``), ``(12 + 3N,)`` with ``observe_in_flight``:

    +---------+------------------------------------------------------------+-------------+---------+
    | index   | quantity                                                   | range       | unit    |
    +=========+============================================================+=============+=========+
    | 0 - 8   | R, body to world, row-major: R[0,0], R[0,1], ..., R[2,2]   | [-1, 1] (1) | none    |
    +---------+------------------------------------------------------------+-------------+---------+
    | 9 - 11  | omega_body: Omega in the body frame                        | [-200, 200] | rad/s   |
    +---------+------------------------------------------------------------+-------------+---------+
    | 12 -    | ``observe_in_flight`` only: the N = D / dt actions issued  | [-1, 1]     | see (2) |
    |         | but not yet applied, oldest (applied next) first, 3 each   |             |         |
    +---------+------------------------------------------------------------+-------------+---------+

    (1) The Box admits 1e-9 beyond +-1 for the rounding of the quaternion -> matrix map.
    (2) Action units, torque / torque_scale_Nm; the pre-history before t = 0 is zeros.

    The delayed system's state is (R, Omega) *and* the input on ``[t - D, t)``, so only with
    the commands in flight is the observation Markov. :func:`~quadattitude.env.state_from_observation`
    splits an observation (or a vector env's batch) into R and Omega.

    **Action** ``Box(-1, 1, (3,), float64)`` (``dtype``):

    +-------+-------------------------------------------------+---------+-----------------------+
    | index | quantity                                        | range   | unit                  |
    +=======+=================================================+=========+=======================+
    | 0 - 2 | body torque u about body x, y, z, over the step | [-1, 1] | torque_scale_Nm (N m) |
    +-------+-------------------------------------------------+---------+-----------------------+

    ``u = action * torque_scale_Nm`` with 4 N m per unit by default; the paper's scenario
    peaks at 2.17 N m. The bounds are what an agent should explore. The motors, like the
    benchmark's, are unlimited: any finite action is applied as given (a diverging Lee
    asks for over 100 N m), so the physics stays that of :func:`quadattitude.simulate`;
    wrap the env in ``gymnasium.wrappers.ClipAction`` to saturate instead. A non-finite or
    wrongly shaped action raises ``ValueError``.

    **Reward** per step, with R and Omega at the state the step reaches and u the torque
    held over the step:

    ``r = -(Psi + w |Omega|^2 + c |u|^2)``,  ``Psi = tr(I - R) / 2`` (section 2.2, in [0, 2]),

    ``w = rate_weight`` (s^2/rad^2), ``c = torque_weight`` (1/(N m)^2). The return times
    dt (1 ms) approximates ``-integral (Psi + w |Omega|^2 + c |u|^2) dt`` over the episode.
    Every reward is finite: on a diverged step ``|Omega|`` is capped at the observation bound
    (200 rad/s) and ``|u|`` at the torque that reaches it in one step (I_min x 200 / dt).

    **Observation** ``(R.ravel(), Omega)``, always inside ``observation_space``: ``|R_ij| <= 1``
    and ``|Omega| <= 2 x 100`` rad/s hold for every state before divergence; the terminal state
    of a diverged episode (a huge torque, a non-finite state) is clipped into the box, and
    ``info["R_true"]`` / ``info["omega_body_true"]`` keep the state as it is.

    **Episode end**: ``terminated`` when the state diverges: ``|Omega|`` > 100 rad/s
    (:data:`quadattitude.sim.metrics.DIVERGED_RATE`), a non-finite state, or MuJoCo rejecting
    the step (it would reset the state or zero the torque; the observation is then the
    last accepted state and ``info["mujoco_warning"]`` names the warning): the plant's
    divergence rule, the one :func:`quadattitude.simulate` applies; ``info["diverged_reason"]``
    says which part of it fired. Truncation at
    the horizon is ``TimeLimit``'s: ``max_episode_steps = 10000`` (10 s); pass
    ``max_episode_steps`` to ``gymnasium.make`` for another horizon.

    **Info**: ``t_s`` (s), ``psi``, ``attitude_error_rad`` (theta = arccos((tr R - 1)/2)),
    ``rate_norm_rad_s`` (``|Omega|``); after a step also ``cost_rate`` (``w |Omega|^2``),
    ``cost_torque`` (``c |u|^2``), ``torque_applied_Nm`` (u, (3,)) and ``diverged``. The
    delay wrapper adds ``action_issued`` and ``action_applied``.

    **Reset** ``options`` (all optional):

    - ``"initial"``: ``"random"`` (default) or ``"paper"``, the paper's section 5 start
      R(0) = 90 degrees about y, Omega(0) = (0.2, 0.1, 0.5) rad/s.
    - ``"max_angle_rad"``, ``"max_rate_rad_s"``: bounds of the random start (default: the
      constructor's). The attitude is uniform on SO(3) within that angle of the identity,
      the rate uniform in that ball; both come from ``reset(seed=...)``'s generator.
    - ``"R0"`` (3, 3), ``"omega0"`` (3,) rad/s: a given attitude and/or rate, checked as
      :func:`quadattitude.simulate` checks them.

    Parameters
    ----------
    inertia
        The plant's principal moments in kg m^2 (default: the paper's diag(0.082, 0.0845,
        0.1377)). Model mismatch is a property of the controller: build it with
        ``inertia_model`` (``Lee(inertia_model=...)``, ``Predictor(..., inertia_model=...)``).
    inertia_scale
        Factor (one, or one per axis) applied to ``inertia``: a convenience for plants
        off the controllers' default nominal inertia.
    plant
        The whole plant as a :class:`~quadattitude.plant.PlantParams` (instead of
        ``inertia`` and the scenario's effects; ``inertia_scale`` still applies): the same
        record :func:`quadattitude.simulate` takes, so every plant effect reaches the env.
    scenario
        The scenario (a name of ``quadattitude.plant.SCENARIOS``, a TOML file or a
        :class:`~quadattitude.plant.Scenario`): its effects act on the plant. The observation is
        then the *measured* state (IMU errors included); ``info["R_true"]`` and
        ``info["omega_body_true"]`` hold the true one, which the reward and termination
        use. ``reset(seed=s)`` draws the noise of ``simulate(..., scenario, seed=s)``.
    torque_scale_Nm
        Torque per unit action, N m, > 0.
    rate_weight, torque_weight
        w and c of the reward, >= 0.
    init_max_angle_rad, init_max_rate_rad_s
        Default bounds of the random initial attitude, in [0, pi] rad (pi: uniform on
        SO(3)), and rate, in [0, 100] rad/s.
    render_mode
        ``None`` or ``"rgb_array"``: MuJoCo's offscreen renderer on ``models/scene.xml``
        (floor, light, the body's x/y/z axes in red/green/blue). Headless, set
        ``MUJOCO_GL=egl`` (or ``osmesa``) before importing mujoco.
    width, height
        Frame size in pixels.
    camera
        Camera of ``scene.xml`` to render from (default ``"chase"``).
    msaa, shadows
        Multisample anti-aliasing and shadows (with the floor's reflection) in rendered
        frames; off by default, the cheap scene (about 13 ms a 320x240 frame with software
        OpenGL here, against 117-178 ms with both).
    dtype
        ``"float64"`` (default) or ``"float32"``: the spaces' dtype, for learners that want
        float32 (Stable-Baselines3); the physics is float64 either way, the observation is
        its float32 rounding.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / CONTROL_DT))}

    def __init__(
        self,
        *,
        inertia: ArrayLike | None = None,
        inertia_scale: float | ArrayLike = 1.0,
        plant: PlantParams | None = None,
        scenario: str | Scenario = "paper",
        torque_scale_Nm: float = DEFAULT_TORQUE_SCALE_NM,
        rate_weight: float = DEFAULT_RATE_WEIGHT,
        torque_weight: float = DEFAULT_TORQUE_WEIGHT,
        init_max_angle_rad: float = math.pi,
        init_max_rate_rad_s: float = DEFAULT_INIT_MAX_RATE,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "chase",
        dtype: str | type = "float64",
        msaa: bool = False,
        shadows: bool = False,
    ) -> None:
        # every keyword, as given, for pickling (EzPickle rebuilds the env from them)
        gymnasium.utils.EzPickle.__init__(self, **{k: v for k, v in locals().items() if k not in ("self", "__class__")})
        self.msaa, self.shadows = bool(msaa), bool(shadows)
        self.dtype = _validate.float_dtype(dtype)
        self.scenario, vehicle = env_plant(inertia, inertia_scale, plant, scenario)
        moments = vehicle.inertia_array
        self.torque_scale_Nm = _validate.gain(torque_scale_Nm, "torque_scale_Nm", high=math.inf)
        self._action_overflow = 0.5 * float(np.finfo(np.float64).max) / self.torque_scale_Nm  # |a| below: a * scale cannot overflow
        self.rate_weight = _validate.nonnegative(rate_weight, "rate_weight")
        self.torque_weight = _validate.nonnegative(torque_weight, "torque_weight")
        self.init_max_angle_rad = angle_bound(init_max_angle_rad, "init_max_angle_rad")
        self.init_max_rate_rad_s = rate_bound(init_max_rate_rad_s, "init_max_rate_rad_s")
        self.render_mode, self.width, self.height, self.camera = render_settings(render_mode, self.metadata["render_modes"], width, height, camera)

        # the simulator's plant, as a batch of one: same model, same ctrl write, same
        # divergence rule as quadattitude.simulate
        self.plant = BatchPlant([vehicle], control_dt=CONTROL_DT)
        self.model = self.plant.model

        R_bound = np.full(9, _R_ENTRY_BOUND)
        omega_bound = np.full(3, _OMEGA_OBS_BOUND)
        high = np.concatenate([R_bound, omega_bound])
        self.observation_space = spaces.Box(low=-high.astype(self.dtype), high=high.astype(self.dtype), dtype=self.dtype)
        self._obs_high = high
        # |u| that takes |Omega| from 0 to the observation bound in one step about the
        # lightest axis: no finite controller needs more, so the torque cost is capped there
        self._torque_cost_cap = float(_OMEGA_OBS_BOUND * np.min(moments) / CONTROL_DT)
        self._scalars = np.empty((1, 6))  # env_readout's tr R, |Omega|, capped |u|, the reward's terms, the reward
        self._one = np.ones(1, dtype=bool)  # env_readout's rows: the batch of one
        self._total = np.zeros(1)  # env_readout's running sum (unused here)
        self._zero_torque = np.zeros(3)
        self._torque_cmd = np.zeros((1, 3))  # the plant's command, N m, (batch of one, 3)
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(3,), dtype=self.dtype)

        self._steps: int | None = None  # None until the first reset
        self._episode_seed: int | None = None
        self._terminated = False
        self._frames = Frames(self.width, self.height, self.camera, self.msaa, self.shadows)

    # -- physics accessors (read-only views of the MuJoCo state) --------------------------

    @property
    def dt(self) -> float:
        """Duration of one step, s: the control period and MJCF timestep."""
        return self.plant.control_dt

    @property
    def inertia(self) -> NDArray[np.float64]:
        """The plant's principal moments, kg m^2, (3,)."""
        return self.plant.params[0].inertia_array

    @property
    def quat_wxyz(self) -> NDArray[np.float64]:
        """Attitude as a unit quaternion, scalar first, body to world (MuJoCo's qpos)."""
        return self.plant.quat_wxyz[0]

    @property
    def attitude(self) -> NDArray[np.float64]:
        """R, the rotation from the body frame to the world frame, (3, 3)."""
        return self.plant.R[0].copy()

    @property
    def omega_body(self) -> NDArray[np.float64]:
        """Omega, the body rate in the body frame, rad/s (MuJoCo's qvel)."""
        return self.plant.omega_body[0].copy()

    @property
    def time_s(self) -> float:
        """Time of the state the env is in, s: steps taken times dt (as
        :class:`~quadattitude.Trajectory`'s t); after a step MuJoCo rejected (the episode's
        last), the time of the last accepted state, where ``simulate``'s trajectory ends too."""
        steps = self._steps or 0
        end = int(self.plant.end[0])
        return min(steps, end) * CONTROL_DT

    # -- the Gymnasium API ----------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start an episode from a random, given or the paper's initial state (see the class doc)."""
        super().reset(seed=seed)
        quat_wxyz, omega_body = initial_state(self.np_random, {} if options is None else options, self.init_max_angle_rad, self.init_max_rate_rad_s)
        self._episode_seed = seed
        seeds = None
        if self.plant.params[0].noisy or self.plant.params[0].disturbed:
            # reset(seed=s) draws the streams of simulate(..., seed=s); unseeded, from np_random
            seeds = [episode_seed(self.episode_seed(), 0)]
        self.plant.reset(quat_wxyz[None], omega_body[None], seeds)
        self.plant.sense()
        self._steps = 0
        self._terminated = False
        obs, info, _ = self._readout(self._zero_torque, 0.0)
        return obs, info

    def step(self, action: ArrayLike) -> tuple[NDArray[np.float64], SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold the torque ``action * torque_scale_Nm`` for one control period (one ``mj_step``)."""
        if self._steps is None:
            raise RuntimeError("call reset() before step()")
        if self._terminated:
            raise RuntimeError("the episode has terminated (the state diverged); call reset() to start a new one")
        if type(action) is np.ndarray and action.dtype is _FLOAT64 and action.shape == (3,):
            x, y, z = action.tolist()  # checked below: three Python floats check fastest
        else:
            x, y, z = _validate.finite_vector(action, (3,), "action").tolist()
        s, big = self.torque_scale_Nm, self._action_overflow
        torque_cmd = self._torque_cmd
        if abs(x) <= big and abs(y) <= big and abs(z) <= big:  # finite, and so is the torque
            torque_cmd[0, 0], torque_cmd[0, 1], torque_cmd[0, 2] = x * s, y * s, z * s
        else:  # a NaN or an infinity (ValueError), or near the float limit: an infinite torque
            a = _validate.finite_vector(np.array((x, y, z)), (3,), "action")
            with np.errstate(over="ignore"):
                np.multiply(a, s, out=torque_cmd[0])
        torque_applied = self.plant.actuate(torque_cmd)[0].copy()
        self.plant.step()
        self.plant.sense()
        self._steps += 1
        diverged = self.plant.done  # the batch of one has stopped: its row diverged

        # the time of the new state (time_s's rule, which only a diverged step needs)
        # the costs of a diverged step are capped at the observation bound (rate) and at
        # the torque that bound takes one step to reach (torque), so every reward is finite
        obs, info, (cost_rate, cost_torque, reward) = self._readout(torque_applied, self.time_s if diverged else self._steps * CONTROL_DT)
        self._terminated = diverged
        info.update(cost_rate=cost_rate, cost_torque=cost_torque, torque_applied_Nm=torque_applied, diverged=diverged)
        if diverged:
            info["diverged_reason"] = self.plant.reason(0)
            if self.plant.end_kind(0) is EndKind.MUJOCO_WARNING:
                info["mujoco_warning"] = self.plant.end_detail(0)
        return obs, float(reward), diverged, False, info

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame (height, width, 3) uint8 of the current attitude, from ``camera``."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() was called without a render_mode; make the env with render_mode='rgb_array'"
            )
            return None
        return self._frames.render(self.plant.quat_wxyz[0])

    def close(self) -> None:
        """Free the renderer's OpenGL context; closing twice is harmless."""
        self._frames.close()

    def episode_seed(self) -> int:
        """The seed of this episode's random effects: ``reset``'s seed, else one drawn from
        ``np_random`` (once per episode); the delay wrapper seeds its varying delay from it."""
        if self._episode_seed is None:
            self._episode_seed = int(self.np_random.integers(2**63))
        return self._episode_seed

    # -- internals ------------------------------------------------------------------------

    def _readout(self, torque_applied: NDArray[np.float64], t_s: float) -> tuple[NDArray[np.float64], dict[str, Any], list[float]]:
        """The observation, the state's info and the reward's (cost_rate, cost_torque, reward)
        for the applied torque, from one kernel call (:func:`quadattitude.plant.env_readout`,
        the vector env's too).

        The observation is what the controller of ``quadattitude.simulate`` sees: the
        measured state (the true one with perfect sensors), bit for bit. Only the terminal
        state of a diverged episode can leave the declared box (a huge torque or a
        non-finite state); it is clipped into it, and info keeps the true state. Metrics,
        reward and termination use the true state, never the measured one.
        """
        p = self.plant
        obs = np.empty((1, 12))
        env_readout(p.R_measured, p.omega_measured, p.R, p.omega_body, torque_applied[None], self._obs_high, self._torque_cost_cap,
                    _OMEGA_OBS_BOUND, self.rate_weight, self.torque_weight, self._one, obs, self._scalars, self._total)
        obs = obs[0]
        tr, rate_norm, _, cost_rate, cost_torque, reward = self._scalars[0].tolist()
        # psi and theta from one trace, bit for bit as so3.psi and so3.attitude_error_angle
        # (np.trace adds the diagonal in the kernel's order; this clip lets a NaN through)
        c = 0.5 * (tr - 1.0)
        c = -1.0 if c < -1.0 else (1.0 if c > 1.0 else c)
        info = {
            "t_s": t_s,
            "R_true": p.R[0].copy(),
            "omega_body_true": p.omega_body[0].copy(),
            "psi": 0.5 * (3.0 - tr),
            "attitude_error_rad": float(np.arccos(c)),
            "rate_norm_rad_s": rate_norm,
        }
        return (obs if self.dtype == np.float64 else obs.astype(self.dtype)), info, [cost_rate, cost_torque, reward]


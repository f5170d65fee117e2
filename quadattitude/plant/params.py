"""The plant's parameters: one validated, frozen record per vehicle.

A :class:`PlantParams` is everything the :class:`~quadattitude.plant.BatchPlant` simulates
about one vehicle: eq. (1)'s inertia, and the real-world effects (each off by default, so
the default plant is the paper's ideal one):

* actuators: a per-axis torque limit (MuJoCo's ``ctrlrange``) and a first-order motor lag
  (MuJoCo's actuator dynamics, ``dyntype="filter"``);
* sensors: gyro white noise, a turn-on gyro bias and attitude-estimate noise, so that the
  controller sees a measured state while the metrics use the true one;
* disturbances: a constant body-frame torque and an Ornstein-Uhlenbeck gust torque, applied
  through MuJoCo (``qfrc_applied`` on the ball joint, whose dofs are body-frame rotations).

Random effects draw from one generator per vehicle, seeded by the episode's seed
(:func:`episode_seed`), so the same seed gives the same streams on any executor.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT, PAPER_INERTIA

__all__ = ["PlantParams", "PlantEffects", "EFFECT_FIELDS", "DIVERGED_RATE", "episode_seed", "gyro_sigma_per_sample", "STREAM_EVALUATE", "STREAM_TUNE", "STREAMS"]

#: Rate norm above which an episode has diverged and stops, in rad/s. 100 rad/s is about
#: 16 rev/s, far outside attitude stabilisation (the paper starts at 0.55 rad/s), yet only
#: 0.1 rad of rotation per 1 ms step, so the integration is still accurate when it stops.
DIVERGED_RATE: float = 100.0


def _moments(value: ArrayLike) -> tuple[float, float, float]:
    m = _validate.inertia(value, "inertia")
    return (float(m[0]), float(m[1]), float(m[2]))


#: The random streams. Evaluation (sweeps, the score card, margin, ``simulate``, the env)
#: and tuning draw their initial conditions and noise from disjoint streams, so a tuned entry
#: is never scored on the starts or the noise it was tuned on, whatever the seeds.
STREAM_EVALUATE: int = 0
STREAM_TUNE: int = 2
STREAMS: dict[str, int] = {"evaluate": STREAM_EVALUATE, "tune": STREAM_TUNE}


def episode_seed(seed: int, episode: int = 0, stream: int = STREAM_EVALUATE) -> np.random.SeedSequence:
    """The seed sequence of one episode's random effects: ``SeedSequence([seed, episode])``
    for evaluation, with ``spawn_key=(STREAM_TUNE,)`` for tuning.

    A sweep derives every episode's from (its ``--seed``, the index of its initial
    condition), so every controller, delay and inertia of a grid sees the same noise from
    the same start (common random numbers) and the numbers do not depend on the executor,
    the batch or ``--jobs``; ``simulate(..., seed=s)`` and the env's ``reset(seed=s)`` use
    episode 0. The delay process draws from the child ``spawn_key + (1,)``
    (``quadattitude.sim.loop.make_delay_line``), which no stream's own key equals.
    """
    key = () if stream == STREAM_EVALUATE else (int(stream),)
    return np.random.SeedSequence([int(seed), int(episode)], spawn_key=key)


def gyro_sigma_per_sample(density: float, dt: float = CONTROL_DT) -> float:
    """Discrete standard deviation (rad/s) of white gyro noise of ``density`` rad/s/sqrt(Hz)
    sampled every ``dt`` s: density * sqrt(1 / dt) (sqrt(1000) = 31.6 at 1 kHz)."""
    return float(density) / math.sqrt(dt)


#: The effect fields, in their order: what a :class:`~quadattitude.plant.Scenario` names and
#: a :class:`PlantParams` simulates.
EFFECT_FIELDS: tuple[str, ...] = (
    "torque_limit_Nm", "actuation", "motor_tau_s", "gyro_noise_density", "gyro_bias_sigma", "attitude_noise_rad",
    "attitude_noise_tau_s", "disturbance_torque_Nm", "gust_sigma_Nm", "gust_tau_s",
)


@dataclass(frozen=True, kw_only=True)
class PlantEffects:
    """The real-world effects on one vehicle, each off by default (the paper's ideal plant):
    declared once, here, for both :class:`PlantParams` (which simulates them) and
    :class:`~quadattitude.plant.Scenario` (which names them). Keywords only.

    Parameters
    ----------
    torque_limit_Nm
        Per-axis box ``|u_i| <= limit``, N m (MuJoCo's ``ctrlrange``); None: unlimited.
    actuation
        ``"torque"``: body-torque motors (``models/quadrotor.xml``). ``"rotors"``: four
        thrust motors of an X airframe clipped to [0, T_max] (``models/quadrotor_rotors.xml``,
        ``quadattitude.plant.rotors``); the lag then acts on each rotor's thrust.
    motor_tau_s
        Time constant of a first-order lag between command and torque, s; 0: none; else at
        least 0.359 ms, the shortest lag the model's RK4 at 1 ms integrates stably.
    gyro_noise_density
        White gyro noise, rad/s/sqrt(Hz); the per-sample sigma at 1 kHz is
        ``density * sqrt(1000)`` (``gyro_sigma_per_sample``).
    gyro_bias_sigma
        Standard deviation of a constant turn-on gyro bias per axis, drawn per episode, rad/s.
    attitude_noise_rad
        Attitude-estimate error: the measured R is ``R exp(hat(n))``, n of standard deviation
        sigma per axis, in rad.
    attitude_noise_tau_s
        Correlation time of that error, s: 0 makes n white (independent per sample);
        tau > 0 makes it first-order Gauss-Markov, ``n_{k+1} = phi n_k + sigma sqrt(1 - phi^2)
        z_k`` with ``phi = exp(-dt / tau)``, started from its stationary distribution (an
        estimator's error is low-passed by its correction gain: see the scenarios' sources).
    disturbance_torque_Nm
        Constant disturbance torque in the body frame, N m (3,).
    gust_sigma_Nm, gust_tau_s
        Ornstein-Uhlenbeck gust torque per body axis: stationary standard deviation (N m)
        and correlation time (s); started from its stationary distribution.
    """

    torque_limit_Nm: float | None = None
    actuation: str = "torque"
    motor_tau_s: float = 0.0
    gyro_noise_density: float = 0.0
    gyro_bias_sigma: float = 0.0
    attitude_noise_rad: float = 0.0
    attitude_noise_tau_s: float = 0.0
    disturbance_torque_Nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_Nm: float = 0.0
    gust_tau_s: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.torque_limit_Nm is not None:
            set_(self, "torque_limit_Nm", _validate.number(self.torque_limit_Nm, "torque_limit_Nm", low=0.0, low_open=True, unit="N m"))
        if self.actuation not in ("torque", "rotors"):
            raise ValueError(f"actuation must be 'torque' or 'rotors', got {self.actuation!r}")
        if self.actuation == "rotors" and self.torque_limit_Nm is not None:
            raise ValueError("torque_limit_Nm applies to actuation = 'torque'; rotors are limited by their thrust range")
        for name in ("gyro_noise_density", "gyro_bias_sigma", "attitude_noise_rad", "attitude_noise_tau_s", "gust_sigma_Nm", "gust_tau_s"):
            set_(self, name, _validate.nonnegative(getattr(self, name), name))
        # MuJoCo integrates the filter actuator with the model's RK4 at 1 ms
        set_(self, "motor_tau_s", _validate.lag_time_constant(self.motor_tau_s, "motor_tau_s", CONTROL_DT))
        d = _validate.finite_vector(self.disturbance_torque_Nm, (3,), "disturbance_torque_Nm")
        set_(self, "disturbance_torque_Nm", (float(d[0]), float(d[1]), float(d[2])))
        if self.gust_sigma_Nm > 0 and self.gust_tau_s <= 0:
            raise ValueError(f"gust_tau_s must be > 0 s when gust_sigma_Nm = {self.gust_sigma_Nm:g} N m, got {self.gust_tau_s!r}")

    @property
    def actuator_key(self) -> tuple[str, float | None, float]:
        """What the MuJoCo model itself depends on (one model per batch)."""
        return (self.actuation, self.torque_limit_Nm, self.motor_tau_s)

    @property
    def noisy(self) -> bool:
        """Whether the measured state differs from the true one."""
        return self.gyro_noise_density > 0 or self.gyro_bias_sigma > 0 or self.attitude_noise_rad > 0

    @property
    def disturbed(self) -> bool:
        """Whether a disturbance torque acts."""
        return any(self.disturbance_torque_Nm) or self.gust_sigma_Nm > 0

    def effects(self) -> dict[str, Any]:
        """The effect fields and their values, in :data:`EFFECT_FIELDS` order."""
        return {f: getattr(self, f) for f in EFFECT_FIELDS}


@dataclass(frozen=True)
class PlantParams(PlantEffects):
    """Parameters of one simulated vehicle: its inertia and divergence rule, and the effects
    of :class:`PlantEffects` (keywords: ``torque_limit_Nm``, ``actuation``, ``motor_tau_s``,
    the IMU errors and the disturbances).

    Parameters
    ----------
    inertia
        Principal moments of inertia (kg m^2) about the body axes, the I of eq. (1);
        default the paper's diag(0.082, 0.0845, 0.1377) (section 5).
    diverged_rate_rad_s
        ``|Omega|`` above which the episode counts as diverged and stops (default 100 rad/s).
    """

    inertia: tuple[float, float, float] = field(default=tuple(float(x) for x in PAPER_INERTIA))  # type: ignore[assignment]
    diverged_rate_rad_s: float = DIVERGED_RATE

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia", _moments(self.inertia))
        object.__setattr__(self, "diverged_rate_rad_s", _validate.number(self.diverged_rate_rad_s, "diverged_rate_rad_s", low=0.0,
                                                                         low_open=True, unit="rad/s"))
        super().__post_init__()

    @property
    def inertia_array(self) -> NDArray[np.float64]:
        """The principal moments as a new array (3,), kg m^2."""
        return np.array(self.inertia)

    @classmethod
    def scaled(cls, scale: float | ArrayLike, base: ArrayLike = PAPER_INERTIA, **kw: Any) -> PlantParams:
        """A plant whose inertia is ``scale * base`` per axis (the sweep's inertia scale)."""
        return cls(inertia=np.asarray(scale, dtype=float) * np.asarray(base, dtype=float), **kw)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d = {"inertia": list(self.inertia), "diverged_rate_rad_s": self.diverged_rate_rad_s,
             **{f: d[f] for f in EFFECT_FIELDS}}
        d["disturbance_torque_Nm"] = list(self.disturbance_torque_Nm)
        return d

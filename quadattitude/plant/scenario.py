"""Scenarios: named scenarios (the plant's real-world effects and a success band), and user files.

A :class:`Scenario` is a frozen, validated record of the effects of :class:`PlantParams`
(saturation, motor lag, IMU errors, disturbances) plus the band in which an episode counts as
settled. ``paper`` is today's ideal scenario. :func:`scenario` takes a name of the suite
(:data:`SCENARIOS`) or a TOML file whose fields override a named base::

    base = "gusty"
    gust_sigma_Nm = 0.04

Every number of the suite cites its source (``sources``), and every success band says how it
follows from what the scenario contains.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate
from ..model import CONTROL_DT
from .params import PlantEffects, PlantParams

__all__ = ["Scenario", "SCENARIOS", "scenario", "scenario_names"]

#: What a scenario name may be: it names output directories (``bench``'s ``OUT/<name>/``), so
#: letters, digits, '_', '-' and '.', starting with a letter or digit, at most 64 characters.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")



@dataclass(frozen=True)
class Scenario(PlantEffects):
    """A scenario to run episodes in: the plant's effects and what counts as success.

    The effect fields (keywords) are :class:`~quadattitude.plant.params.PlantEffects`', the
    ones :class:`~quadattitude.plant.PlantParams` simulates (same names, units, defaults:
    all off, and checks). The delay process: the true lag of each step lies in
    ``[D + delay_min_s, D + delay_max_s]`` (whole control periods, at least 0) around the
    episode's nominal delay D, the one delay-compensating controllers are told; it is drawn
    per episode and redrawn each step with probability ``1 - delay_hold_prob``
    (:class:`~quadattitude.sim.delay.JitterDelayLine`). ``delay_hold_prob = 1`` is one random
    delay per episode; the defaults are the constant FIFO delay D. ``success_angle_deg`` and ``success_rate_rad_s`` are the settling band: an
    episode has settled at t_s when the true attitude error stays below the angle and the
    true ``|Omega|`` below the rate from t_s to the end (``paper``: 1 deg, 0.01 rad/s).
    ``sources`` and ``band_reason`` document the numbers.
    """

    name: str = "paper"
    description: str = "the paper's ideal scenario: unlimited torque, perfect sensors, no disturbance"
    delay_min_s: float = 0.0
    delay_max_s: float = 0.0
    delay_hold_prob: float = 1.0
    success_angle_deg: float = 1.0
    success_rate_rad_s: float = 0.01
    success_dwell_s: float | None = None
    band_reason: str = "the paper's convergence to (I, 0): theta < 1 deg, |Omega| < 0.01 rad/s"
    sources: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.fullmatch(self.name) or ".." in self.name:
            raise ValueError(f"scenario name must be 1-64 letters, digits, '_', '-' or '.', starting with a letter or digit "
                             f"(it names output directories), got {self.name!r}")
        super().__post_init__()  # the effects' checks, with the plant's messages
        object.__setattr__(self, "success_angle_deg", _validate.number(self.success_angle_deg, "success_angle_deg", low=0.0, high=180.0, low_open=True, unit="deg"))
        object.__setattr__(self, "success_rate_rad_s", _validate.number(self.success_rate_rad_s, "success_rate_rad_s", low=0.0, low_open=True, unit="rad/s"))
        if self.success_dwell_s is not None:
            object.__setattr__(self, "success_dwell_s", _validate.number(self.success_dwell_s, "success_dwell_s", low=0.0, high=1000.0, low_open=True, unit="s"))
        object.__setattr__(self, "sources", tuple(str(s) for s in self.sources))
        lo = _validate.number(self.delay_min_s, "delay_min_s", unit="s")
        hi = _validate.number(self.delay_max_s, "delay_max_s", unit="s")
        if lo > hi:
            raise ValueError(f"delay_min_s = {lo!r} s must be <= delay_max_s = {hi!r} s")
        for name, v in (("delay_min_s", lo), ("delay_max_s", hi)):
            _validate.delay_steps(abs(v), CONTROL_DT, name)
        object.__setattr__(self, "delay_min_s", lo)
        object.__setattr__(self, "delay_max_s", hi)
        object.__setattr__(self, "delay_hold_prob", _validate.number(self.delay_hold_prob, "delay_hold_prob", low=0.0, high=1.0))

    @property
    def band_text(self) -> str:
        """The success band and its rule in words: ``theta < 5 deg, |Omega| < 0.11 rad/s, first dwell of 1 s``."""
        rule = "to the end" if self.success_dwell_s is None else f"first dwell of {self.success_dwell_s:g} s"
        return f"theta < {self.success_angle_deg:g} deg, |Omega| < {self.success_rate_rad_s:g} rad/s, {rule}"

    @property
    def delay_process(self) -> tuple[float, float, float] | None:
        """``(delay_min_s, delay_max_s, delay_hold_prob)``, or None for the constant delay."""
        if self.delay_min_s == 0 and self.delay_max_s == 0:
            return None
        return (self.delay_min_s, self.delay_max_s, self.delay_hold_prob)

    def run_terms(self) -> dict[str, Any]:
        """What this scenario sets in :func:`~quadattitude.run_batch` besides the plants: the
        success band, its dwell and the delay process (keyword arguments). Every study
        turns a scenario into a run here, and nowhere else."""
        return {"success_band": (self.success_angle_deg, self.success_rate_rad_s), "delay_process": self.delay_process,
                "success_dwell_s": self.success_dwell_s}

    def plant_params(self, **kw: Any) -> PlantParams:
        """The :class:`PlantParams` of this scenario (``kw``: inertia, diverged_rate_rad_s)."""
        return PlantParams(**self.effects(), **kw)

    def plant_for(self, inertia_scale: Any, base: PlantParams | None = None) -> PlantParams:
        """The plant of one episode: the base plant's inertia times ``inertia_scale`` (per
        axis, plant / model), with this scenario's effects. The ``paper`` scenario keeps the base
        plant's own effects (a user's :class:`PlantParams`); the others replace them and keep
        its divergence threshold. ``base`` defaults to ``PlantParams()``."""
        base = PlantParams() if base is None else base
        inertia = np.asarray(inertia_scale, dtype=float) * base.inertia_array
        if self == SCENARIOS["paper"]:
            return dataclasses.replace(base, inertia=inertia)
        return self.plant_params(inertia=inertia, diverged_rate_rad_s=base.diverged_rate_rad_s)

    def defining(self) -> dict[str, Any]:
        """What defines the scenario, as JSON data: every field but the prose (``description``,
        ``band_reason``, ``sources``). Tuned files are matched to a scenario by this, so that
        rewording a reason does not invalidate a tuning."""
        return defining_fields(self.as_dict())

    @property
    def fingerprint(self) -> str:
        """16 hex digits of the SHA-256 of :meth:`defining` as canonical JSON: what a tuned file
        records of the scenario it was tuned for (``bench`` refuses it for another definition)."""
        return fingerprint_of(self.defining())

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d = {"name": d.pop("name"), "description": d.pop("description"), **d}  # then the effects, in their order
        d["disturbance_torque_Nm"] = list(self.disturbance_torque_Nm)
        d["sources"] = list(self.sources)
        return d


_PX4_IMU = "PX4 Gazebo IMU plugin defaults, modelled on an ADIS16448: gyroscopeNoiseDensity 3.39e-4 rad/s/sqrt(Hz), gyroscopeTurnOnBiasSigma 8.7e-3 rad/s"
_PX4_ESTIMATOR = (
    "attitude-estimate error correlation time 5 s: 1 / ATT_W_ACC, PX4 attitude_estimator_q's complementary-filter "
    "accelerometer weight 0.2 (1/s), the bandwidth at which the estimator corrects its tilt"
)
#: The settling rule of the noisy scenarios: the first dwell of 1 s in the band (two gust
#: correlation times; the loop's slow time constant at the default gains is about 0.7 s).
NOISY_DWELL_S: float = 1.0

#: The named suite. Bands at the default gains k_R = 2, k_Omega = 1.5 (see ``band_reason``).
SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(),
        Scenario(
            name="saturated",
            description="body torque limited to 1 N m per axis (the paper's scenario asks for up to 2.17 N m)",
            torque_limit_Nm=1.0,
            sources=("limit: about half the 2.17 N m peak of the paper's scenario, so that both controllers saturate in the first second",),
        ),
        Scenario(
            name="motor-lag",
            description="first-order motor lag of 50 ms between command and torque",
            motor_tau_s=0.05,
            sources=("PX4 SIH SIH_T_TAU = 0.05 s (thrust time constant); identified Crazyflie motors: 0.072 s",),
        ),
        Scenario(
            name="noisy-imu",
            description="gyro white noise and turn-on bias of an ADIS16448-class IMU, 0.3 deg attitude-estimate error correlated over 5 s",
            gyro_noise_density=3.39e-4,
            gyro_bias_sigma=8.7e-3,
            attitude_noise_rad=0.005,
            attitude_noise_tau_s=5.0,
            success_angle_deg=3.0,
            success_rate_rad_s=0.05,
            success_dwell_s=NOISY_DWELL_S,
            band_reason=(
                "first dwell of 1 s; no disturbance, so the perfect-knowledge reference is at rest by D + 0 s and succeeds "
                "in 100 % at every delay; the band holds what an estimator-free loop leaves: a gyro bias b holds Lee's loop "
                "at e_R = -(k_Omega / k_R) b (0.37 deg per 8.7 mrad/s at the default gains, 2 deg at 3 sigma over three axes) "
                "plus the 0.3 deg estimate error: 3 deg; the rate band is 5 x the 0.0107 rad/s per-sample gyro sigma"
            ),
            sources=(_PX4_IMU, "attitude-estimate error 0.005 rad: an assumption, the order of a tuned EKF's tilt error at hover", _PX4_ESTIMATOR),
        ),
        Scenario(
            name="gusty",
            description="constant 0.05 N m about x and Ornstein-Uhlenbeck gusts of 0.02 N m (0.5 s correlation) per axis",
            disturbance_torque_Nm=(0.05, 0.0, 0.0),
            gust_sigma_Nm=0.02,
            gust_tau_s=0.5,
            success_angle_deg=4.0,
            success_rate_rad_s=0.1,
            success_dwell_s=NOISY_DWELL_S,
            band_reason=(
                "first dwell of 1 s; the rate band is set by the delay: the gust over the last D seconds acts before any "
                "torque decided after it, a rate error of sd 0.037 / 0.036 / 0.022 rad/s about x / y / z at D = 0.3 s that no causal controller "
                "removes; 0.1 rad/s lets the perfect-knowledge reference dwell in >= 99 % of episodes at every D <= 0.3 s "
                "(0.05 rad/s fails it from D = 0.2 s on); the angle band keeps what a loop without integral action leaves: "
                "sin(theta) = |d| / k_R (1.43 deg at k_R = 2) plus 3 sigma / k_R = 1.7 deg of gusts: 4 deg"
            ),
            sources=("disturbance sizes: assumptions, 5 % and 2 % of the torque the paper's scenario uses (about 1 N m)",),
        ),
        Scenario(
            name="rotors",
            description="four thrust motors of an X airframe (PX4 x500: 2 kg, 0.175 m, 8.55 N each) in [0, T_max], torque allocated with yaw given up first",
            actuation="rotors",
            sources=(
                "PX4 Gazebo x500: mass 2.0 kg, rotors at (+-0.175, +-0.175) m, motorConstant 8.54858e-6 x maxRotVelocity 1000^2 = 8.55 N, momentConstant 0.016 m",
                "inertia: the paper's (section 5), not x500's 0.022/0.022/0.040 kg m^2, so that the attitude problem stays the paper's",
            ),
        ),
        Scenario(
            name="jitter",
            description="the lag varies within D - 10 ms .. D + 20 ms, redrawn on 5 % of the steps; controllers are told D",
            delay_min_s=-0.01,
            delay_max_s=0.02,
            delay_hold_prob=0.95,
            sources=(
                "semantics: Isaac Lab's and mjlab's delay buffers (lag resampled with probability 1 - hold, applied index never decreasing)",
                "range and hold probability: assumptions, the order of the scheduling and bus jitter of an onboard loop at 1 kHz",
            ),
        ),
        Scenario(
            name="realistic",
            description="rotors with 50 ms motor lag, the noisy IMU, the gusts and the delay jitter together",
            actuation="rotors",
            motor_tau_s=0.05,
            gyro_noise_density=3.39e-4,
            gyro_bias_sigma=8.7e-3,
            attitude_noise_rad=0.005,
            attitude_noise_tau_s=5.0,
            disturbance_torque_Nm=(0.05, 0.0, 0.0),
            gust_sigma_Nm=0.02,
            gust_tau_s=0.5,
            delay_min_s=-0.01,
            delay_max_s=0.02,
            delay_hold_prob=0.95,
            success_angle_deg=5.0,
            success_rate_rad_s=0.11,
            success_dwell_s=NOISY_DWELL_S,
            band_reason=(
                "first dwell of 1 s; the rate band from the gust over the longest lag, D + 20 ms, and the later arrival "
                "the rotors allow (about 2.8 s): 0.11 rad/s lets the perfect-knowledge reference dwell in >= 99.9 % of "
                "episodes at every D <= 0.3 s (0.1 rad/s would give 98 % at 0.3 s, and 0.05 rad/s fails from 0.2 s on); "
                "the angle band is gusty's 4 deg plus the 2 deg the IMU's bias and estimate error add at 3 sigma, "
                "rounded down to 5 deg"
            ),
            sources=("the sources of rotors, motor-lag, noisy-imu, gusty and jitter",),
        ),
    )
}


#: The fields of a scenario record that document it rather than define it.
PROSE_FIELDS: tuple[str, ...] = ("description", "band_reason", "sources")


def defining_fields(record: dict[str, Any]) -> dict[str, Any]:
    """A scenario record (``Scenario.as_dict()``, or one read from a file) without its prose."""
    return {k: v for k, v in record.items() if k not in PROSE_FIELDS}


def fingerprint_of(defining: dict[str, Any]) -> str:
    """The fingerprint of a scenario's defining fields (:attr:`Scenario.fingerprint`)."""
    import hashlib
    import json

    return hashlib.sha256(json.dumps(defining, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def scenario_names() -> list[str]:
    """The named scenarios, in suite order."""
    return list(SCENARIOS)


def scenario(spec: str | Path | Scenario) -> Scenario:
    """A :class:`Scenario` from a suite name, a TOML file (fields over ``base``), or itself.

    Refused with a one-line ``ValueError`` naming the field or the file: unknown names and
    fields, values out of range, a TOML that does not parse.
    """
    if isinstance(spec, Scenario):
        return spec
    text = str(spec)
    if text in SCENARIOS:
        return SCENARIOS[text]
    path = Path(text)
    if not text.endswith(".toml"):
        raise ValueError(f"unknown scenario {text!r}; named scenarios: {', '.join(SCENARIOS)} (or a .toml file)")
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"scenario file {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"scenario file {path} does not parse as TOML: {exc}") from None
    except RecursionError:
        raise ValueError(f"scenario file {path} nests its arrays or tables too deeply to read") from None
    base_name = data.pop("base", "paper")
    if not isinstance(base_name, str) or base_name not in SCENARIOS:
        raise ValueError(f"scenario file {path}: base {base_name!r} is not the name of a named scenario ({', '.join(SCENARIOS)})")
    fields = {f.name for f in dataclasses.fields(Scenario)} - {"sources"}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ValueError(f"scenario file {path}: unknown field(s) {', '.join(unknown)}; fields: base, {', '.join(sorted(fields))}")
    if "name" not in data and path.stem in SCENARIOS:
        raise ValueError(f"scenario file {path} is named {path.stem!r} like a named scenario; set name = \"...\" in it or rename the file")
    if isinstance(data.get("name"), str) and data["name"] in SCENARIOS:
        raise ValueError(f"scenario file {path}: name {data['name']!r} is a named scenario's; a file's scenario needs a name of its own")
    data.setdefault("name", path.stem)
    if data.get("success_dwell_s") == "end":
        data["success_dwell_s"] = None
    if "description" not in data:  # not the base's description for a scenario the file changed
        changed = sorted(set(data) - {"name", "band_reason"})
        data["description"] = f"{SCENARIOS[base_name].description}; {path.name} sets " + (", ".join(changed) if changed else "nothing else")
    if {"success_angle_deg", "success_rate_rad_s", "success_dwell_s"} & set(data) and "band_reason" not in data:
        data["band_reason"] = f"set in {path.name}; not derived (quadattitude.analysis.ceiling gives its perfect-knowledge ceiling)"
    if "disturbance_torque_Nm" in data and isinstance(data["disturbance_torque_Nm"], list):
        data["disturbance_torque_Nm"] = tuple(data["disturbance_torque_Nm"])
    try:
        return dataclasses.replace(SCENARIOS[base_name], **data)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"scenario file {path}: {exc}") from None

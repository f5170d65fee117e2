"""The perfect-knowledge ceiling: the best success rate any causal controller can reach in a scenario.

A controller under input delay decides at t the torque that acts from t + L on (L the
lag). Whatever it knows at t, the state at t + L also depends on what the scenario does in
between, which nobody can counter: the innovations of the gust torque over the last L
seconds. The reference controller of this module knows everything a controller could know
(the model, the true state, the constant disturbance, the gust's current value, the lag)
and uses any torque within the scenario's authority: it brings the vehicle to rest at (I, 0)
as fast as the authority allows, and from then on cancels the predicted disturbance and
state exactly, so that its remaining error is only the unpredictable part. That error is
a bound for every causal controller (it is the conditional spread of the state given
everything known when the torque was decided), so its success rate in a scenario's band is
the **ceiling** of that scenario at that delay: a band the ceiling passes at >= 99 % is
passable by construction, and an entry's shortfall from it is the entry's.

**Arrival** (:func:`arrival_time_s`): the time by which the reference is at rest at (I, 0)
from any start of the benchmark (attitude anywhere on SO(3), |Omega(0)| <= 1 rad/s), an
upper bound: the longest lag, then stopping the rate axis by axis, then the rotation as
three principal-axis rotations of at most pi each (any rotation is R_x(a) R_y(b) R_x(c)),
each rest-to-rest bang-bang in ``2 sqrt(theta I_i / u_i)``, with ``u_i`` the axis's
authority less the constant disturbance and 4 gust sigmas, plus one motor time constant per
phase; unlimited torque: the lag alone.

**Unpredictable error** (:func:`innovation_kernels`, linearised at rest, per body axis):
the plant applies the gust g_k = phi g_{k-1} + sigma sqrt(1 - phi^2) z_k held over each
1 ms step (:class:`~quadattitude.plant.BatchPlant`). What is unknown at the decision j0 of
the torque acting at step m is the part of g_j0 .. g_m-1 due to z after j0, so

    delta_Omega_m = sum_n c_n z_(m-n),  c_n = (dt kick / I)(1 - phi^n) / (1 - phi),  n = 1 .. N,

and delta_theta_m, its running sum times dt (N = L / dt, kick = sigma sqrt(1 - phi^2)). For
D = 0.3 s in ``realistic`` (L = 0.32 s) the per-axis rate spread is 0.041 / 0.040 / 0.024
rad/s. ``ceiling()`` draws these stationary processes from arrival to the horizon and
judges them by the scenario's own rule (:mod:`quadattitude.sim.metrics`: a first dwell of W s, or
in the band at the end). Sensor errors do not enter: the reference sees the true state.

``tests/test_ceiling.py`` recomputes the ceilings on small samples and checks the kernels
against the closed-form variance of the integrated Ornstein-Uhlenbeck innovation,
``2 sigma^2 tau [L - 2 tau (1 - e^(-L/tau)) + tau/2 (1 - e^(-2L/tau))] / I^2``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _validate
from .initial import RANDOM_RATE_MAX
from ..model import CONTROL_DT, PAPER_INERTIA
from ..plant.scenario import Scenario
from ..plant.scenario import scenario as as_scenario
from ..stats import wilson_interval

__all__ = ["Ceiling", "percent", "ceiling", "ceilings", "arrival_time_s", "innovation_kernels", "axis_authority_Nm", "PATHS"]

#: Sample paths per ceiling: the Wilson interval of a 99 % rate is then +-0.3 points.
PATHS: int = 4000


@dataclass(frozen=True)
class Ceiling:
    """The perfect-knowledge success rate of one scenario at one delay."""

    scenario: str
    delay_s: float
    #: fraction of the reference's episodes that succeed by the scenario's rule
    success_rate: float
    #: 95 % Wilson interval of that fraction (exact, [1, 1], when no noise enters)
    success_ci: tuple[float, float]
    #: the reference's arrival time at rest at (I, 0), an upper bound (s)
    arrival_s: float
    #: per-axis standard deviation of the unpredictable rate error (rad/s); zeros without gusts
    rate_sd: tuple[float, float, float]
    #: "closed form" (no noise enters) or "Monte Carlo, N paths"
    method: str

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def text(self) -> str:
        """The rate as the card prints it: ``100 %`` only when every episode succeeds."""
        return percent(self.success_rate)


def percent(rate: float) -> str:
    """A success rate in percent, with two decimals unless it is exactly 0 or 1."""
    return f"{100 * rate:.0f} %" if rate in (0.0, 1.0) else f"{100 * rate:.2f} %"


def axis_authority_Nm(scenario: Scenario) -> NDArray[np.float64]:
    """The largest torque (N m) the scenario's actuators give about each body axis alone:
    ``torque_limit_Nm`` per axis, the rotor allocator's single-axis maxima
    (:mod:`quadattitude.plant.rotors`, read from the model), or inf."""
    if scenario.actuation == "rotors":
        from ..plant.models import actuator_model
        from ..plant.rotors import allocate

        _, tau = allocate(actuator_model("rotors", None, 0.0), 1e3 * np.eye(3))
        return np.abs(np.diag(tau))
    limit = math.inf if scenario.torque_limit_Nm is None else scenario.torque_limit_Nm
    return np.full(3, limit)


def arrival_time_s(scenario: Scenario, delay_s: float, inertia: NDArray[np.float64] | None = None) -> float:
    """The bound on the reference's time to rest at (I, 0) from any benchmark start (module
    docstring); inf when the disturbance leaves no authority on some axis."""
    I = np.asarray(PAPER_INERTIA if inertia is None else inertia, dtype=float)
    lag = delay_s + max(scenario.delay_max_s, 0.0)
    u = axis_authority_Nm(scenario) - np.abs(np.asarray(scenario.disturbance_torque_Nm)) - 4.0 * scenario.gust_sigma_Nm
    if np.all(np.isinf(u)):
        return lag
    if np.any(u <= 0):
        return math.inf
    stop = float(np.sum(RANDOM_RATE_MAX * I / u))
    turn = 2.0 * (2.0 * math.sqrt(math.pi * I[0] / u[0])) + 2.0 * math.sqrt(math.pi * I[1] / u[1])
    return lag + stop + turn + 4 * scenario.motor_tau_s


def innovation_kernels(scenario: Scenario, lag_s: float, inertia: NDArray[np.float64] | None = None,
                       control_dt: float = CONTROL_DT) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(c, d)`` (3, N + 1): the rate (rad/s) and attitude (rad) responses at lag n = 0 .. N
    of a unit gust innovation, per body axis (module docstring); zeros without gusts."""
    I = np.asarray(PAPER_INERTIA if inertia is None else inertia, dtype=float)
    N = int(round(lag_s / control_dt))
    n = np.arange(N + 1, dtype=float)
    if scenario.gust_sigma_Nm <= 0:
        return np.zeros((3, N + 1)), np.zeros((3, N + 1))
    phi = math.exp(-control_dt / scenario.gust_tau_s)
    kick = scenario.gust_sigma_Nm * math.sqrt(1.0 - phi * phi)
    c = (control_dt * kick / I[:, None]) * (1.0 - phi ** n[None, :]) / (1.0 - phi)
    d = control_dt * np.cumsum(c, axis=1)
    return c, d


def ceiling(
    scenario: str | Scenario, delay_s: float, *, horizon_s: float = 10.0, paths: int = PATHS, seed: int = 0,
    control_dt: float = CONTROL_DT,
) -> Ceiling:
    """The perfect-knowledge ceiling of ``scenario`` at true delay ``delay_s`` over a horizon.

    Without gusts nothing unpredictable enters: the ceiling is 1 when the reference arrives
    and then holds its band long enough for the scenario's rule (the dwell, or one sample for
    "to the end") within the horizon, else 0. With gusts it is the Monte Carlo fraction of
    ``paths`` episodes (``seed`` seeds them; the same arguments give the same number).
    """
    w = as_scenario(scenario)
    delay_s = _validate.number(delay_s, "delay_s", low=0.0, unit="s")
    horizon_s = _validate.number(horizon_s, "horizon_s", low=0.0, low_open=True, unit="s")
    paths = _validate.integer(paths, "paths", low=1, high=10**7)
    arrive = arrival_time_s(w, delay_s)
    dwell = 0.0 if w.success_dwell_s is None else w.success_dwell_s
    lag = delay_s + max(w.delay_max_s, 0.0)
    if w.gust_sigma_Nm <= 0 or not math.isfinite(arrive) or arrive + dwell > horizon_s:
        ok = math.isfinite(arrive) and arrive + dwell <= horizon_s
        return Ceiling(w.name, delay_s, float(ok), (float(ok), float(ok)), arrive, (0.0, 0.0, 0.0), "closed form")
    N = int(round(lag / control_dt))
    first = int(math.ceil(arrive / control_dt - 1e-9))
    L = int(round(horizon_s / control_dt)) - first + 1  # samples from arrival to the horizon
    wn = 1 if w.success_dwell_s is None else int(round(w.success_dwell_s / control_dt)) + 1
    good, sd = _paths(w, N, L, wn, paths, seed, control_dt)
    return Ceiling(w.name, delay_s, good / paths, wilson_interval(good, paths), arrive,
                   (float(sd[0]), float(sd[1]), float(sd[2])), f"Monte Carlo, {paths} paths")


def _paths(w: Scenario, N: int, L: int, wn: int, paths: int, seed: int, dt: float) -> tuple[int, NDArray[np.float64]]:
    """How many of ``paths`` reference episodes succeed, and the per-axis rate spread.

    The FIR sums of :func:`innovation_kernels` by recursion, O(1) per step: with S0 the
    moving sum of the last N innovations, S1 the same weighted by their lag and E the
    same weighted by phi^lag, ``delta_Omega = K (S0 - E) / (1 - phi)`` and ``delta_theta = dt K
    (S1 - q S0 + q E) / (1 - phi)``, ``q = phi / (1 - phi)``, ``K = dt kick / I``. A path is
    decided as soon as it holds the band for ``wn`` samples (the dwell; ``wn`` = 1 with the
    "to the end" rule, decided by the last sample instead); the walk stops when all are.
    """
    phi = math.exp(-dt / w.gust_tau_s)
    kick = w.gust_sigma_Nm * math.sqrt(1.0 - phi * phi)
    K = dt * kick / np.asarray(PAPER_INERTIA, dtype=float)
    q = phi / (1.0 - phi)
    rate_band2 = w.success_rate_rad_s**2
    angle_band2 = math.radians(w.success_angle_deg) ** 2
    to_end = w.success_dwell_s is None
    rng = np.random.default_rng(seed)
    ring = np.zeros((N + 1, paths, 3))  # z of the last N + 1 steps, z_m at m % (N + 1)
    S0 = np.zeros((paths, 3))
    S1 = np.zeros((paths, 3))
    E = np.zeros((paths, 3))
    run = np.zeros(paths, dtype=np.int64)
    done = np.zeros(paths, dtype=bool)
    var = np.zeros(3)
    seen = 0
    block = np.empty((0, paths, 3))
    warm = N  # the process is stationary once N innovations are in
    phi_top = phi ** (N + 1)
    for m in range(warm + L):
        k = m - warm
        if k >= 0:
            rate = K * (S0 - E) / (1.0 - phi)
            angle = dt * K * (S1 - q * S0 + q * E) / (1.0 - phi)
            var += np.sum(rate**2, axis=0)
            seen += paths
            inside = (np.sum(rate**2, axis=1) < rate_band2) & (np.sum(angle**2, axis=1) < angle_band2)
            if to_end:
                if k == L - 1:
                    done = inside
            else:
                run = np.where(inside, run + 1, 0)
                done |= run >= wn
                if done.all():
                    break
        if m % 1000 == 0:
            block = rng.standard_normal((1000, paths, 3))
        z = block[m % 1000]
        out = ring[(m - N) % (N + 1)] if m >= N else 0.0
        S1 += S0 + z - (N + 1) * out
        S0 += z - out
        E = phi * (E + z) - phi_top * out
        ring[m % (N + 1)] = z
    return int(np.sum(done)), np.sqrt(var / max(seen, 1))


def ceilings(scenario: str | Scenario, delays_s: tuple[float, ...] | list[float], **kw: Any) -> list[Ceiling]:
    """``ceiling()`` at each delay."""
    return [ceiling(scenario, d, **kw) for d in delays_s]

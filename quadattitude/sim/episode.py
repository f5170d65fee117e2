"""One episode of the delayed closed loop: :func:`~quadattitude.simulate` and its :class:`~quadattitude.Trajectory`.

:func:`~quadattitude.simulate` is :func:`~quadattitude.run_batch` (:mod:`quadattitude.sim.loop`)
for a batch of one, with the full trajectory recorded: eq. (1), ``I Omega' = -Omega x I
Omega + U(t - D)``, on MuJoCo at 1 ms, from the paper's initial condition (section 5) unless
told otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..controllers import Controller, make_controller
from ..model import CONTROL_DT, PAPER_INERTIA, PAPER_OMEGA0, PAPER_R0
from ..plant import PlantParams
from ..plant.limits import ActuatorLimits
from ..plant.params import episode_seed
from ..plant.scenario import Scenario
from ..plant.scenario import scenario as as_scenario
from ..so3 import attitude_error_angle
from .loop import horizon_steps, run_batch
from .metrics import EpisodeMetrics, episode_metrics

__all__ = ["Trajectory", "simulate"]


@dataclass
class Trajectory:
    """One simulated episode; sample k is time ``t[k]``.

    ``torque_cmd[k]`` is the command issued at ``t[k]`` and ``torque_applied[k]`` the
    torque the body receives over ``[t[k], t[k] + dt)``, i.e. ``torque_cmd[k - N]`` (or
    the pre-history). A diverged episode ends at the sample where it diverged.
    """

    t: NDArray[np.float64]
    R: NDArray[np.float64]
    omega: NDArray[np.float64]
    torque_cmd: NDArray[np.float64]
    torque_applied: NDArray[np.float64]
    delay: float
    control_dt: float
    diverged: bool
    controller: str = ""
    inertia: NDArray[np.float64] = field(default_factory=lambda: PAPER_INERTIA.copy())
    #: why a diverged episode stopped (the plant's reason), '' otherwise
    reason: str = ""
    #: the scenario it ran in (``quadattitude.Scenario``'s name) and its success band (deg, rad/s)
    scenario: str = "paper"
    success_band: tuple[float, float] = (1.0, 0.01)
    #: control periods in which any actuator was at its limit
    saturated_steps: int = 0
    #: the scenario's settling rule: None, in the band to the end; W, a first dwell of W s
    success_dwell_s: float | None = None

    @property
    def attitude_error_deg(self) -> NDArray[np.float64]:
        """theta(t) = arccos((tr R - 1) / 2) in degrees."""
        return np.degrees(attitude_error_angle(self.R))

    def metrics(self) -> EpisodeMetrics:
        """Convergence, settling time, effort, ... (see :mod:`quadattitude.sim.metrics`)."""
        return episode_metrics(
            self.t, self.R, self.omega, self.torque_applied, self.control_dt, self.diverged, self.reason,
            success_angle_deg=self.success_band[0], success_rate=self.success_band[1], saturated_steps=self.saturated_steps,
            success_dwell_s=self.success_dwell_s,
        )




def simulate(
    controller: str | Controller,
    delay: float,
    horizon: float = 10.0,
    *,
    R0: ArrayLike | None = None,
    omega0: ArrayLike | None = None,
    inertia: ArrayLike | None = None,
    torque_history: ArrayLike | None = None,
    control_dt: float = CONTROL_DT,
    plant: PlantParams | None = None,
    scenario: str | Scenario = "paper",
    seed: int = 0,
    **controller_options: Any,
) -> Trajectory:
    """Simulate one episode of the delayed attitude loop (eq. 1) on MuJoCo.

    Parameters
    ----------
    controller
        A registered name (``"lee"``, ``"predictor"``, ``"predictor-omega"``, ...) or an
        object following :class:`~quadattitude.controllers.Controller`.
    delay
        True input delay D in s: finite, >= 0, a whole multiple of ``control_dt``.
    horizon
        Episode length in s (default 10).
    R0, omega0
        Initial attitude (body to world) and body rate in rad/s; default: the paper's
        (section 5), a 90 degree rotation about y and Omega(0) = (0.2, 0.1, 0.5).
    inertia
        The plant's principal moments in kg m^2 (default: the paper's
        diag(0.082, 0.0845, 0.1377)).
    plant
        The whole plant as a :class:`~quadattitude.plant.PlantParams` (instead of
        ``inertia`` and ``scenario``'s effects).
    scenario
        The scenario: a named scenario (``quadattitude.plant.SCENARIOS``: ``"paper"``,
        ``"saturated"``, ``"motor-lag"``, ``"noisy-imu"``, ``"gusty"``, ``"rotors"``,
        ``"jitter"``, ``"realistic"``), a TOML file, or a
        :class:`~quadattitude.plant.Scenario`. Its effects act on the plant (with ``inertia``), and
        its success band judges settling.
    seed
        Seed of the episode's random effects (``SeedSequence([seed, 0])``); the env's
        ``reset(seed=seed)`` draws the same streams.
    torque_history
        Pre-history U(theta), theta in [-D, 0): (N, 3) in N m, oldest first; zeros if None.
    control_dt
        Control period in s; must equal the MJCF timestep (1 ms).
    ``**controller_options``
        Options for a named controller: ``k_R``, ``k_Omega``, ``inertia_model`` (I_hat)
        and, for the predictors, ``delay_model`` (D_hat, default ``delay``).

    Returns
    -------
    Trajectory
        Arrays t, R, omega, torque_cmd, torque_applied and ``metrics()``.

    Examples
    --------
    >>> traj = simulate("predictor", delay=0.1, k_R=2.0, k_Omega=1.5)
    >>> traj.metrics()["converged"]
    True
    """
    control_dt = _validate.control_period(control_dt)
    n_delay = _validate.delay_steps(delay, control_dt, "delay")
    delay = n_delay * control_dt
    horizon_steps(horizon, control_dt)
    R0 = _validate.rotation(PAPER_R0 if R0 is None else R0, "R0")
    omega0 = _validate.finite_vector(PAPER_OMEGA0 if omega0 is None else omega0, (3,), "omega0")
    if plant is not None:
        if inertia is not None:
            raise ValueError("pass either inertia or plant, not both")
        if not isinstance(plant, PlantParams):
            raise ValueError(f"plant must be a quadattitude.plant.PlantParams, got {plant!r}")
    scenario = as_scenario(scenario)
    if plant is None:
        plant = scenario.plant_params(inertia=PAPER_INERTIA if inertia is None else inertia)
    plant_inertia = plant.inertia_array
    seed = _validate.integer(seed, "seed", low=0)
    history = None
    if torque_history is not None:
        history = _validate.finite_vector(torque_history, (n_delay, 3), "torque_history")
    if isinstance(controller, str):
        ctrl_obj = make_controller(controller, delay=delay, control_dt=control_dt, actuator_limits=ActuatorLimits.of(plant), **controller_options)
        name = controller
    else:
        if controller_options:
            raise ValueError(
                f"controller options {sorted(controller_options)} apply to a named controller; "
                "configure the controller object itself instead"
            )
        if not isinstance(controller, Controller):
            raise ValueError(f"controller must be a registered name or have reset() and __call__(), got {controller!r}")
        ctrl_obj = controller
        name = repr(controller)
    res = run_batch(
        [(ctrl_obj, [0])], delay, horizon, R0[None], omega0[None], [plant],
        torque_history=None if history is None else history[None],
        control_dt=control_dt, record_full=True, seeds=[episode_seed(seed, 0)],
        success_band=(scenario.success_angle_deg, scenario.success_rate_rad_s), delay_process=scenario.delay_process,
        success_dwell_s=scenario.success_dwell_s,
    )
    e = int(res.end[0]) + 1
    assert res.R is not None and res.omega is not None and res.torque_cmd is not None and res.torque_applied is not None
    return Trajectory(
        t=res.t[:e].copy(), R=res.R[0, :e].copy(), omega=res.omega[0, :e].copy(),
        torque_cmd=res.torque_cmd[0, :e].copy(), torque_applied=res.torque_applied[0, :e].copy(),
        delay=delay, control_dt=control_dt, diverged=bool(res.diverged[0]), controller=name,
        inertia=plant_inertia, reason=res.reason[0], scenario=scenario.name, success_band=res.success_band,
        saturated_steps=int(res.saturated_steps[0]) if res.saturated_steps is not None else 0,
        success_dwell_s=scenario.success_dwell_s,
    )

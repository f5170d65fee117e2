"""Integral action on the attitude error, with anti-windup, for the baselines (option ``k_I``).

The state is ``z = int f e_R dt`` (eq. 2's e_R, rad s), summed once per control period, and
the law gains the term ``-k_I z``:

    U = U_PD - k_I z,   z_{k+1} = clamp(z_k + dt f_k e_R(R_k), +- i_limit_Nm / k_I),
    f_k = max(0, 1 - (|e_R| / i_zone)^2)

At an equilibrium of the loop z stops moving, so e_R = 0 (where f = 1): a constant body
torque d is held by ``k_I z = d`` with no attitude error (without it, Lee's loop rests at
``sin(theta) = |d| / k_R``). Anti-windup, as PX4's rate controller does it:

* the integrator fades out for large errors, ``f`` (PX4's ``i_factor = max(0, 1 - (e /
  400 deg/s)^2)`` on the rate error; here on |e_R| with the zone ``i_zone``, default
  sin 15 deg): the transient from a far start (the benchmark's random attitudes) does not
  charge it, or a 10 s episode would end with the charge still draining at the slow rate
  k_I / k_R;
* it does not grow while the command saturates the vehicle's declared limits (conditional
  integration, :meth:`ActuatorLimits.saturated`);
* ``|k_I z_i|`` never exceeds ``i_limit_Nm`` (PX4's ``MC_*R_INT_LIM`` = 0.3 of the normalised
  torque, 1.27 N m about roll and pitch on the x500's rotors: :mod:`quadattitude.controllers.px4`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .. import _validate
from ..so3 import attitude_error_vector
from .base import Option

__all__ = ["AttitudeIntegral", "K_I_OPTION", "K_I_TUNABLE_OPTION", "I_LIMIT_OPTION", "I_ZONE_OPTION", "I_ZONE_TUNABLE_OPTION",
           "DEFAULT_K_I", "DEFAULT_I_LIMIT_NM", "DEFAULT_I_ZONE"]

#: Default k_I of the entries with integral action (``lee-i``, ``pd-i``), N m / (rad s): the
#: integral time k_R / k_I = 4 s at k_R = 2, five times the loop's slow time constant (about
#: 0.7 s at the default gains), the usual margin that keeps the integrator from ringing.
DEFAULT_K_I: float = 0.5
#: Default clamp of the integral torque, N m: PX4's MC_RR_INT_LIM / MC_PR_INT_LIM = 0.3 of the
#: normalised torque, 0.3 x 4.23 N m per unit for the x500's rotors (quadattitude.controllers.px4).
DEFAULT_I_LIMIT_NM: float = 1.27
#: Default zone of the integrator, |e_R| = sin 15 deg: three times the 5 deg band of the scenarios
#: with a disturbance, so that it is fully on wherever a band is held and off in the transient.
DEFAULT_I_ZONE: float = math.sin(math.radians(15.0))


class AttitudeIntegral:
    """The integral term of one controller batch: ``torque(R, u_pd)`` returns ``u_pd - k_I z``
    and advances z (module docstring)."""

    def __init__(self, k_I: float, i_limit_Nm: float, control_dt: float, limits: object, i_zone: float = DEFAULT_I_ZONE) -> None:
        self.k_I = _validate.number(k_I, "k_I", low=0.0, high=_validate.MAX_GAIN)
        self.i_limit_Nm = _validate.number(i_limit_Nm, "i_limit_Nm", low=0.0, low_open=True)
        self.i_zone = _validate.number(i_zone, "i_zone", low=0.0, low_open=True)
        self.control_dt = float(control_dt)
        self.limits = limits
        self.z: NDArray[np.float64] | None = None

    @property
    def active(self) -> bool:
        return self.k_I > 0.0

    def reset(self) -> None:
        self.z = None

    def torque(self, R: NDArray[np.float64], u_pd: NDArray[np.float64]) -> NDArray[np.float64]:
        """``u_pd - k_I z`` (B, 3), N m; then ``z += dt f e_R(R)`` where the command does not saturate."""
        if self.z is None or len(self.z) != len(R):
            self.z = np.zeros((len(R), 3))
        u = u_pd - self.k_I * self.z
        grow = ~self.limits.saturated(u)  # type: ignore[attr-defined]
        z_max = self.i_limit_Nm / self.k_I if math.isfinite(self.i_limit_Nm) else math.inf
        e = attitude_error_vector(R)
        fade = np.maximum(0.0, 1.0 - np.sum(e * e, axis=1, keepdims=True) / self.i_zone**2)
        stepped = np.clip(self.z + self.control_dt * fade * e, -z_max, z_max)
        self.z[grow] = stepped[grow]
        return u


K_I_OPTION = Option(
    "k_I", "float", 0.0, low=0.0, high=1e6,
    doc="integral gain on e_R, N m/(rad s) (0: no integral action, the paper's law); anti-windup: frozen while saturated, |k_I z| <= i_limit_Nm",
)
K_I_TUNABLE_OPTION = Option(
    "k_I", "float", DEFAULT_K_I, low=0.0, low_open=True, high=1e6, tunable=True, search=(0.01, 10.0), log=True,
    doc="integral gain on e_R, N m/(rad s) (default 0.5: integral time 4 s at k_R = 2); frozen while saturated, |k_I z| <= i_limit_Nm",
)
I_ZONE_OPTION = Option(
    "i_zone", "float", DEFAULT_I_ZONE, low=0.0, low_open=True,
    doc="the integrator's zone in |e_R| (sin of the angle): it integrates f e_R, f = max(0, 1 - (|e_R| / i_zone)^2) (default sin 15 deg)",
)
I_ZONE_TUNABLE_OPTION = Option(
    "i_zone", "float", DEFAULT_I_ZONE, low=0.0, low_open=True, tunable=True, search=(0.02, 1.0), log=True,
    doc="the integrator's zone in |e_R| (sin of the angle): it integrates f e_R, f = max(0, 1 - (|e_R| / i_zone)^2) (default sin 15 deg)",
)
I_LIMIT_OPTION = Option(
    "i_limit_Nm", "float", DEFAULT_I_LIMIT_NM, low=0.0, low_open=True,
    doc="clamp of the integral torque |k_I z| per axis, N m (default 1.27: PX4's MC_RR_INT_LIM 0.3 of the x500's normalised torque)",
)

"""The MJCF models of the plant, with MuJoCo's own actuator limits and dynamics, and MuJoCo's
warning handler while quadattitude runs."""

from __future__ import annotations

import functools

import mujoco

from ..model import load_model, model_path

__all__ = ["actuator_model"]


def _silent_warning(message: str) -> None:
    """MuJoCo's warning handler while quadattitude runs: nothing on the terminal and no
    ``MUJOCO_LOG.TXT`` in the working directory. The warning still counts in
    ``mjData.warning``, which :meth:`BatchPlant.sense` reads into the episode's reason."""


def _install_warning_handler() -> None:
    # only over MuJoCo's default (print and append to MUJOCO_LOG.TXT): a user's own
    # handler stays in place
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_silent_warning)


_install_warning_handler()


@functools.lru_cache(maxsize=1)
def _base_model() -> mujoco.MjModel:
    return load_model()


@functools.lru_cache(maxsize=16)
def actuator_model(actuation: str, torque_limit_Nm: float | None, motor_tau_s: float) -> mujoco.MjModel:
    """``models/quadrotor.xml`` (or ``quadrotor_rotors.xml``) with MuJoCo's own actuator
    limits and dynamics.

    ``torque_limit_Nm``: ``ctrlrange = [-limit, limit]`` on the three torque motors (MuJoCo
    clamps the control). ``motor_tau_s``: ``dyntype="filter"``, ``dynprm = tau``, the
    first-order lag act' = (ctrl - act) / tau whose state act is the torque. Not
    ``filterexact``: under this model's RK4 integrator MuJoCo 4 applies the exact update
    inside every Runge-Kutta stage and the step response is off by 4e-3 (measured), while
    ``filter`` integrated by RK4 follows 1 - exp(-t / tau) to 5e-10.
    """
    if actuation == "torque" and torque_limit_Nm is None and motor_tau_s == 0:
        return _base_model()
    path = model_path() if actuation == "torque" else model_path().with_name("quadrotor_rotors.xml")
    spec = mujoco.MjSpec.from_file(str(path))
    for a in spec.actuators:
        if torque_limit_Nm is not None:
            a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            a.ctrlrange = [-torque_limit_Nm, torque_limit_Nm]
        if motor_tau_s > 0:
            a.dyntype = mujoco.mjtDyn.mjDYN_FILTER
            a.dynprm[0] = motor_tau_s
    return spec.compile()

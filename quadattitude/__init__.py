"""quadattitude: quadrotor attitude control under input time delay, on MuJoCo.

A benchmark for "Attitude Stabilization of Quadrotor with Input Time Delay": the plant
R' = R hat(Omega), I Omega' = -Omega x I Omega + U(t - D) (eq. 1), Lee's geometric
controller and the paper's predictor feedback, behind one controller interface.
"""

from __future__ import annotations

import os as _os
import sys as _sys

# MuJoCo picks its OpenGL backend when it is first imported. With no display and no choice
# made, take offscreen EGL, so the env's rgb_array mode and quadattitude.plots.video render on a
# headless machine (a missing EGL leaves MuJoCo importable; only rendering then fails).
if _sys.platform.startswith("linux") and not _os.environ.get("MUJOCO_GL") and not _os.environ.get("DISPLAY") and "mujoco" not in _sys.modules:
    _os.environ["MUJOCO_GL"] = "egl"

from ._startup import gc_paused as _gc_paused
from ._version import __version__

with _gc_paused():  # the imports build ~1e5 long-lived objects: no collection walks them meanwhile
    from .controllers import (
        DEFAULT_K_OMEGA,
        DEFAULT_K_R,
        Controller,
        ControllerSpec,
        Lee,
        Option,
        PD,
        Predictor,
        PredictorLag,
        PredictorOmega,
        available_controllers,
        controller_spec,
        load_plugin,
        make_controller,
        register,
    )
    from .sim.delay import DelayLine
    from .analysis.margins import lee_delay_margin
    from .sim.metrics import EpisodeMetrics
    from .model import CONTROL_DT, PAPER_INERTIA, PAPER_OMEGA0, PAPER_R0, load_model, model_path
    from .plant import SCENARIOS, BatchPlant, PlantParams, Scenario
    from .sim import Trajectory, controller_groups, run_batch, simulate
    from .env import AttitudeEnv, ControllerPolicy, register_envs
    from .env.wrappers import InputDelay

register_envs()

__all__ = [
    "simulate",
    "AttitudeEnv",
    "ControllerPolicy",
    "InputDelay",
    "register_envs",
    "run_batch",
    "controller_groups",
    "BatchPlant",
    "PlantParams",
    "Scenario",
    "SCENARIOS",
    "Trajectory",
    "EpisodeMetrics",
    "Controller",
    "Lee",
    "PD",
    "Predictor",
    "PredictorOmega",
    "PredictorLag",
    "register",
    "make_controller",
    "controller_spec",
    "ControllerSpec",
    "Option",
    "load_plugin",
    "available_controllers",
    "DelayLine",
    "lee_delay_margin",
    "load_model",
    "model_path",
    "PAPER_INERTIA",
    "PAPER_R0",
    "PAPER_OMEGA0",
    "CONTROL_DT",
    "DEFAULT_K_R",
    "DEFAULT_K_OMEGA",
]

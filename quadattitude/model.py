"""The MJCF quadrotor: where it lives, how it is loaded, and the paper's constants.

The plant is ``models/quadrotor.xml`` (shipped inside the wheel as ``quadattitude/models``):
one body on a ball joint at its centre of mass, three body-frame torque motors, RK4 at 1 ms.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate

__all__ = [
    "PAPER_INERTIA",
    "PAPER_R0",
    "PAPER_OMEGA0",
    "CONTROL_DT",
    "STANDARD_DELAYS",
    "model_dir",
    "model_path",
    "load_model",
    "set_inertia",
]

#: Principal moments of inertia (kg m^2) of the paper's quadrotor (section 5).
PAPER_INERTIA: NDArray[np.float64] = np.array([0.082, 0.0845, 0.1377])
#: The paper's initial attitude R(0) (section 5): 90 degrees about the body y axis.
PAPER_R0: NDArray[np.float64] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
#: The paper's initial body rate Omega(0) in rad/s (section 5).
PAPER_OMEGA0: NDArray[np.float64] = np.array([0.2, 0.1, 0.5])
#: Control period in s: the MJCF timestep, one physics step per control step.
CONTROL_DT: float = 0.001
#: The delays of the paper's claim, D = 0.05 to 0.3 s (abstract, section 6), in its steps of
#: 0.05 s: the default grid of sweeps, the bench suites, the robustness maps and the Monte Carlo.
STANDARD_DELAYS: tuple[float, ...] = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30)


def model_dir() -> Path:
    """Folder holding ``quadrotor.xml`` and ``scene.xml``.

    From a wheel it is the package's ``models`` folder; from a source checkout or an
    editable install it is the repository's top-level ``models/``.
    """
    packaged = resources.files("quadattitude") / "models"
    if packaged.is_dir() and (packaged / "quadrotor.xml").is_file():
        return Path(str(packaged))
    source = Path(__file__).resolve().parent.parent / "models"
    if (source / "quadrotor.xml").is_file():
        return source
    raise FileNotFoundError(
        f"quadattitude's MJCF models were not found in {packaged} or {source}; reinstall the package"
    )


def model_path(scene: bool = False) -> Path:
    """Path of ``quadrotor.xml`` (or ``scene.xml``, which adds a floor, light and camera)."""
    return model_dir() / ("scene.xml" if scene else "quadrotor.xml")


def set_inertia(model: mujoco.MjModel, inertia: ArrayLike) -> None:
    """Set the quadrotor body's principal moments (kg m^2) in ``model``, in place."""
    moments = _validate.inertia(inertia, "inertia")
    body = model.body("quadrotor")
    body.inertia[:] = moments
    mujoco.mj_setConst(model, mujoco.MjData(model))


def load_model(inertia: ArrayLike | None = None, scene: bool = False) -> mujoco.MjModel:
    """Compile the quadrotor MJCF, optionally with other principal moments of inertia."""
    model = mujoco.MjModel.from_xml_path(str(model_path(scene)))
    if inertia is not None:
        set_inertia(model, inertia)
    return model

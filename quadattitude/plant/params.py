"""The plant's parameters: one validated, frozen record per vehicle.

A :class:`PlantParams` is what differs between the vehicles of one batch; the
:class:`~quadattitude.plant.BatchPlant` applies it to its MuJoCo batch. Today that is the
inertia (eq. 1's I) and the divergence bound; actuator, sensor and disturbance models are
added here and applied in ``mujoco_plant.py``, so that the simulator, the sweep and the
Gymnasium env all get them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import PAPER_INERTIA

__all__ = ["PlantParams", "DIVERGED_RATE"]

#: Rate norm above which an episode has diverged and stops, in rad/s. 100 rad/s is about
#: 16 rev/s, far outside attitude stabilisation (the paper starts at 0.55 rad/s), yet only
#: 0.1 rad of rotation per 1 ms step, so the integration is still accurate when it stops.
DIVERGED_RATE: float = 100.0


def _moments(value: ArrayLike) -> tuple[float, float, float]:
    m = _validate.inertia(value, "inertia")
    return (float(m[0]), float(m[1]), float(m[2]))


@dataclass(frozen=True)
class PlantParams:
    """Parameters of one simulated vehicle.

    Parameters
    ----------
    inertia
        Principal moments of inertia (kg m^2) about the body axes, the I of eq. (1);
        default the paper's diag(0.082, 0.0845, 0.1377) (section 5). Positive, finite and
        obeying the triangle inequality; a diagonal 3x3 matrix is accepted too.
    diverged_rate_rad_s
        |Omega| above which the episode counts as diverged and stops (default
        :data:`DIVERGED_RATE`).
    """

    inertia: tuple[float, float, float] = field(default=tuple(float(x) for x in PAPER_INERTIA))  # type: ignore[assignment]
    diverged_rate_rad_s: float = DIVERGED_RATE

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia", _moments(self.inertia))
        rate = _validate.number(self.diverged_rate_rad_s, "diverged_rate_rad_s", low=0.0, low_open=True, unit="rad/s")
        object.__setattr__(self, "diverged_rate_rad_s", rate)

    @property
    def inertia_array(self) -> NDArray[np.float64]:
        """The principal moments as a new array (3,), kg m^2."""
        return np.array(self.inertia)

    @classmethod
    def scaled(cls, scale: float | ArrayLike, base: ArrayLike = PAPER_INERTIA, **kw: Any) -> PlantParams:
        """A plant whose inertia is ``scale * base`` per axis (the sweep's inertia scale)."""
        return cls(inertia=np.asarray(scale, dtype=float) * np.asarray(base, dtype=float), **kw)

    def as_dict(self) -> dict[str, Any]:
        return {"inertia": list(self.inertia), "diverged_rate_rad_s": self.diverged_rate_rad_s}

"""A pure rate damper, shipped as an installable quadattitude controller plugin.

The controller commands ``U = -gain * Omega``: a torque against the body rate, no
attitude feedback. It brings the vehicle to rest (|Omega| -> 0) at whatever attitude it
happens to be, so it never settles in a success band that asks for the attitude too; it
is here as the smallest complete plugin, not as a good attitude controller.

The distribution declares it in ``pyproject.toml``::

    [project.entry-points."quadattitude.controllers"]
    damper = "quadattitude_damper:Damper"

quadattitude loads the entry point the first time the name ``damper`` is looked up
(``available_controllers()``, ``make_controller("damper")``, ``--controllers damper``)
and registers the class with the options of its ``OPTIONS`` attribute.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadattitude import Option

__all__ = ["Damper"]


class Damper:
    """Rate damper U = -gain * Omega (no attitude feedback).

    Parameters
    ----------
    gain
        Damping gain in N m s/rad, > 0 (default 0.5).
    """

    #: The declared options: their types, valid ranges and which ones a tuner may search.
    #: ``quadattitude tune --controller damper`` searches ``gain`` in [0.05, 5] on a log scale.
    OPTIONS = [
        Option("gain", "float", 0.5, low=0.0, low_open=True, tunable=True, search=(0.05, 5.0), log=True,
               doc="damping gain, N m s/rad"),
    ]

    def __init__(self, gain: float = 0.5) -> None:
        self.gain = float(gain)

    def reset(self, torque_history: ArrayLike | None = None) -> None:
        """A new episode: the damper has no memory, so nothing to clear."""

    def __call__(self, R: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
        """Torque (B, 3) in N m for attitudes R (B, 3, 3) and body rates omega_body (B, 3) in rad/s."""
        return -self.gain * np.atleast_2d(np.asarray(omega_body, dtype=float))

    def __repr__(self) -> str:
        return f"Damper(gain={self.gain:g})"

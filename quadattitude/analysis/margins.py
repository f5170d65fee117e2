"""Delay margins of Lee's controller, linearised about (I, 0).

Per body axis i the linearised loop is ``I_i theta'' = -k_R theta(t - D) - k_Omega
theta'(t - D)``, characteristic quasi-polynomial ``I_i s^2 + (k_Omega s + k_R) e^{-sD}``.
It is stable at D = 0 for positive gains and loses stability when a root crosses the
imaginary axis at the gain-crossover frequency ``w_c``, where
``|k_Omega j w + k_R| = I_i w^2``:

    w_c^2 = (k_Omega^2 + sqrt(k_Omega^4 + 4 I_i^2 k_R^2)) / (2 I_i^2),
    D* = atan(k_Omega w_c / k_R) / w_c.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import PAPER_INERTIA

__all__ = ["lee_delay_margin", "crossover_frequency"]


def crossover_frequency(k_R: float, k_Omega: float, inertia: ArrayLike | None = None) -> NDArray[np.float64]:
    """Gain-crossover frequency w_c in rad/s per axis, (3,)."""
    k_R = _validate.gain(k_R, "k_R")
    k_O = _validate.gain(k_Omega, "k_Omega")
    I = _validate.inertia(PAPER_INERTIA if inertia is None else inertia)
    return np.sqrt((k_O**2 + np.sqrt(k_O**4 + 4 * I**2 * k_R**2)) / (2 * I**2))


def lee_delay_margin(k_R: float, k_Omega: float, inertia: ArrayLike | None = None) -> NDArray[np.float64]:
    """Delay margin D* in s of the linearised Lee loop per body axis, (3,).

    With the default gains k_R = 2, k_Omega = 1.5 and the paper's inertia this is
    about (0.0817, 0.0840, 0.1321) s: the loop is unstable at D = 0.1 s about x and y.
    """
    w = crossover_frequency(k_R, k_Omega, inertia)
    return np.arctan(float(k_Omega) * w / float(k_R)) / w

"""Initial conditions: the paper's, and random ones uniform on SO(3).

One sampler serves the Gymnasium env's ``reset(seed=...)`` and the sweep's
``--initial random:N``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .. import _validate
from ..model import PAPER_OMEGA0, PAPER_R0
from ..so3 import quat_wxyz_to_matrix

__all__ = ["RANDOM_RATE_MAX", "sample_initial_state", "initial_conditions"]

#: Bound on ``|Omega(0)|`` in rad/s of random initial conditions (uniform in the ball); the
#: paper starts at ``|Omega(0)| = 0.55`` rad/s.
RANDOM_RATE_MAX: float = 1.0


def sample_initial_state(
    rng: np.random.Generator, max_angle_rad: float = math.pi, max_rate_rad_s: float = RANDOM_RATE_MAX
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A random initial ``(quat_wxyz, omega_body)``.

    The attitude is drawn from the uniform (Haar) distribution on SO(3) restricted to
    rotations by at most ``max_angle_rad`` from the identity: ``max_angle_rad = pi`` is
    uniform on SO(3). The body rate is uniform in the ball ``|Omega| <= max_rate_rad_s``.
    """
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    # Haar measure in axis-angle form: uniform axis, angle density (1 - cos a) / pi on
    # [0, pi]. Rejection from the proposal 3 a^2 / A^3 on [0, A], accepting with
    # (1 - cos a) / (a^2 / 2), which is in (0.405, 1]: fewer than 2.5 draws on average.
    while True:
        angle = max_angle_rad * rng.random() ** (1.0 / 3.0)
        if rng.random() * 0.5 * angle * angle <= 1.0 - math.cos(angle):
            break
    quat_wxyz = np.concatenate([[math.cos(0.5 * angle)], math.sin(0.5 * angle) * axis])
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    omega_body = max_rate_rad_s * rng.random() ** (1.0 / 3.0) * direction
    return quat_wxyz, omega_body


def initial_conditions(
    kind: str, n: int, seed: int, stream: int = 0,
) -> list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
    """``[(id, R0, omega0)]``: the paper's (``kind="paper"``), or n random ones.

    Random ones are n successive draws of :func:`sample_initial_state` (attitude uniform on
    SO(3), ``|Omega| <= RANDOM_RATE_MAX``) from ``numpy.random.default_rng(seed)`` for evaluation
    (``stream`` 0, ``quadattitude.plant.params.STREAM_EVALUATE``), and from
    ``default_rng(SeedSequence(seed, spawn_key=(stream,)))`` for another stream (tuning's,
    ``STREAM_TUNE``): two independent generators, so tuning
    and evaluation never share a start. Ids are ``random-0`` ... ``random-<n-1>``.
    """
    if kind == "paper":
        return [("paper", PAPER_R0.copy(), PAPER_OMEGA0.copy())]
    if kind != "random":
        raise ValueError(f"initial conditions are 'paper' or 'random', got {kind!r}")
    n = _validate.integer(n, "random:N (number of initial conditions)", low=1, high=_validate.MAX_INITIAL)
    rng = np.random.default_rng(seed if stream == 0 else np.random.SeedSequence(int(seed), spawn_key=(int(stream),)))
    out = []
    for i in range(n):
        quat_wxyz, omega_body = sample_initial_state(rng)
        out.append((f"random-{i}", quat_wxyz_to_matrix(quat_wxyz), omega_body))
    return out

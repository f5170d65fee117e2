"""Interval estimates of the Monte Carlo: a binomial proportion and a median."""

from __future__ import annotations

import math
import statistics

import numpy as np
from numpy.typing import ArrayLike

from . import _validate

__all__ = ["wilson_interval", "median_interval"]


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion ``successes / n``."""
    n = _validate.positive_int(n, "n")
    successes = _validate.integer(successes, "successes", low=0, high=n)
    conf = _validate.confidence(confidence)
    z = statistics.NormalDist().inv_cdf(0.5 + conf / 2)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at p = 0 or 1 the interval touches the boundary exactly; round-off must not cross it
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def median_interval(values: ArrayLike, confidence: float = 0.95, *, censored: bool = False) -> tuple[float, float, float]:
    """Distribution-free interval for the median from order statistics.

    Returns ``(low, high, coverage)``: ``[x_(j), x_(n - j + 1)]`` with the largest j whose
    coverage ``P(j <= Binomial(n, 1/2) <= n - j)`` is at least ``confidence``; with too few
    values for that (n < 6 at 95 %) it is the full range and ``coverage`` says what it has.
    The interval only uses the ordering, so with ``censored=True`` a value may be ``+inf``
    (an event that did not happen by the horizon, e.g. an episode that never settled): an
    end of the interval is then ``inf`` when its order statistic is censored.
    """
    x = np.sort(np.asarray(values, dtype=float).ravel())
    ok = (np.isfinite(x) | (x == np.inf)) if censored else np.isfinite(x)
    if x.size == 0 or not np.all(ok):
        what = "finite or +inf (censored)" if censored else "finite"
        raise ValueError(f"median_interval needs one or more {what} values")
    conf = _validate.confidence(confidence)
    n = x.size
    cdf = np.cumsum([math.comb(n, k) for k in range(n + 1)]) / 2.0**n  # P(B <= k)
    j_best, cov_best = 1, 1.0 - 2 * (cdf[0] if n >= 1 else 0.0)
    for j in range(1, n // 2 + 1):
        cov = 1.0 - 2 * cdf[j - 1]  # P(j <= B <= n - j)
        if cov >= conf:
            j_best, cov_best = j, cov
        else:
            break
    return float(x[j_best - 1]), float(x[n - j_best]), float(cov_best)

"""Batched section search: many monotone brackets narrowed together, one batch per pass."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._common import ProgressCallback


@dataclass
class _Side:
    """One monotone search from a good value towards a range edge.

    Coordinates are search coordinates (delay steps, D_hat steps, log scale). ``good`` is
    the last value judged good, ``bad`` the first judged bad beyond it (None: none yet).
    """

    key: Any
    good: float
    edge: float
    tol: float
    integer: bool
    bad: float | None = None
    done: bool = False

    def snap(self, x: float) -> float:
        if self.integer:
            return float(round(x))
        return math.log(float(f"{math.exp(x):.4g}"))

    def candidates(self, m: int) -> list[float]:
        if self.done:
            return []
        if self.bad is not None and abs(self.bad - self.good) <= self.tol + 1e-12:
            self.done = True
            return []
        if self.bad is None:
            raw = np.linspace(self.good, self.edge, m + 1)[1:]
        else:
            raw = np.linspace(self.good, self.bad, m + 2)[1:-1]
        seen = {self.good, self.bad}
        out = []
        for x in raw:
            s = self.snap(float(x))
            if s not in seen and (s - self.good) * (self.edge - self.good) > 0:
                seen.add(s)
                out.append(s)
        if not out:
            self.done = True
        return out

    def update(self, results: dict[float, bool]) -> None:
        """Narrow the bracket with the judged points (value -> good)."""
        direction = 1.0 if self.edge >= self.good else -1.0
        for x in sorted(results, key=lambda v: direction * (v - self.good)):
            if self.bad is not None and direction * (x - self.bad) >= 0:
                break
            if results[x]:
                self.good = x
            else:
                self.bad = x
                break
        if self.bad is None and self.good == self.edge:
            self.done = True

    def passes_left(self, m: int) -> int:
        width = abs((self.edge if self.bad is None else self.bad) - self.good)
        if self.done or width <= self.tol:
            return 0
        return max(1, math.ceil(math.log(max(width / self.tol, 1.0 + 1e-9)) / math.log(m + 1)))


def _search(
    sides: list[_Side],
    judge: Callable[[list[tuple[Any, float]]], list[bool]],
    m: int,
    progress: ProgressCallback | None = None,
    passes_done: int = 0,
) -> None:
    """Run section search on all sides at once: one ``judge`` call per pass."""
    done_passes = passes_done
    while True:
        todo = [(s, x) for s in sides for x in s.candidates(m)]
        if not todo:
            break
        if progress is not None:
            left = max(s.passes_left(m) for s in sides)
            progress(done_passes / (done_passes + left + 1))
        verdict = judge([(s.key, x) for s, x in todo])
        by_side: dict[int, dict[float, bool]] = {}
        for (s, x), ok in zip(todo, verdict):
            by_side.setdefault(id(s), {})[x] = ok
        for s in sides:
            if id(s) in by_side:
                s.update(by_side[id(s)])
        done_passes += 1
    if progress is not None:
        progress(1.0)

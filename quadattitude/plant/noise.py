"""The plant's random streams: standard normals drawn per vehicle in chunks, so that each row's
noise depends only on its own generator and its own sample count."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["NOISE_CHUNK", "next_normals"]

#: Samples of noise drawn at once per vehicle (9 standard normals each: gyro, attitude, gust).
NOISE_CHUNK: int = 1000


def next_normals(z_chunk: NDArray[np.float64], at: NDArray[np.int64], sync: bool, rngs: Sequence[np.random.Generator],
                 row_index: NDArray[np.int64], rows: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
    """The next sample of 9 standard normals per row, (B, 9), from each row's generator,
    advancing only ``rows`` (all when None; the other rows' entries are not theirs)."""
    if rows is None and sync:  # one sample index for all: a view of the chunk
        i = int(at[0])
        if i == NOISE_CHUNK:
            for b, g in enumerate(rngs):
                z_chunk[b] = g.standard_normal((NOISE_CHUNK, 9))
            at[:] = i = 0
        at += 1
        return z_chunk[:, i]
    need = at == NOISE_CHUNK if rows is None else (at == NOISE_CHUNK) & rows
    for b in np.flatnonzero(need).tolist():
        z_chunk[b] = rngs[b].standard_normal((NOISE_CHUNK, 9))
    at[need] = 0
    z = z_chunk[row_index, np.minimum(at, NOISE_CHUNK - 1)]
    if rows is None:
        at += 1
    else:
        at[rows] += 1
    return z

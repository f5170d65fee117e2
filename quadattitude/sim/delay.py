"""The FIFO actuation-delay line: the sampled transport PDE of the paper's eq. (6).

The paper models the input delay as ``u_t(x, t) = u_x(x, t)``, ``u(D, t) = U(t)``, so that
the plant receives ``u(0, t) = U(t - D)``. Sampled at the control period ``dt`` with
``N = D / dt`` this is a FIFO of N commands: the torque applied during control step k is
exactly the command issued at step ``k - N``. Before the first N commands have come out,
the line delivers the pre-history ``U(theta)``, ``theta in [-D, 0)`` (zeros by default).

This one class is the delay of the simulator, the Gymnasium wrapper and the sweep harness.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..model import CONTROL_DT

__all__ = ["DelayLine", "JitterDelayLine", "delay_generator"]


class DelayLine:
    """FIFO delay of ``delay_s`` seconds for a batch of command streams.

    Parameters
    ----------
    delay_s
        Delay D in s: one value for every stream, or one per stream (length ``batch_size``).
        Each must be finite, >= 0 and a whole multiple of ``control_dt``.
    control_dt
        Control period in s (default: the model's 1 ms timestep).
    n_inputs
        Size of one command (3 body torques).
    batch_size
        Number of independent streams B. ``None`` means a single stream: :meth:`push` then
        takes and returns arrays of shape (n_inputs,).

    Examples
    --------
    >>> line = DelayLine(0.002, control_dt=0.001, n_inputs=1)
    >>> [float(line.push([u])[0]) for u in (1.0, 2.0, 3.0)]
    [0.0, 0.0, 1.0]
    """

    def __init__(
        self,
        delay_s: float | Sequence[float] | NDArray[np.float64],
        control_dt: float = CONTROL_DT,
        n_inputs: int = 3,
        batch_size: int | None = None,
    ) -> None:
        self.control_dt = _validate.control_period(control_dt)
        n_inputs = _validate.positive_int(n_inputs, "n_inputs")
        if batch_size is not None:
            batch_size = _validate.positive_int(batch_size, "batch_size")
        self.n_inputs = int(n_inputs)
        self._single = batch_size is None
        B = 1 if batch_size is None else int(batch_size)
        if np.ndim(delay_s) == 0:
            steps = [_validate.delay_steps(delay_s, self.control_dt)] * B
        else:
            delays = list(np.asarray(delay_s, dtype=object).ravel())
            if len(delays) != B:
                raise ValueError(f"delay_s has {len(delays)} values for a batch of {B} streams")
            steps = [_validate.delay_steps(d, self.control_dt, f"delay_s[{i}]") for i, d in enumerate(delays)]
        self.batch_size = B
        self._steps = np.array(steps, dtype=np.int64)
        # ring of L = max(N) + 1 slots: step k writes slot k % L, then reads (k - N_b) % L,
        # so N = 0 reads the command just written and no slot is overwritten before it is read
        self._L = int(self._steps.max()) + 1
        self._buf = np.zeros((B, self._L, self.n_inputs))
        self._rows = np.arange(B)
        # push's gather: one slot for all rows when they share N (a view), else a take from
        # the flattened ring (row b's slots start at b * L)
        n = self.delay_steps
        self._uniform = n if isinstance(n, int) else None
        self._flat = self._buf.reshape(B * self._L, self.n_inputs)
        self._flat_base = self._rows * self._L
        self._ring = self._buf[0]
        self._shape = (self.n_inputs,) if self._single else (B, self.n_inputs)
        self._k = 0
        self.reset()

    def __setstate__(self, state: dict[str, Any]) -> None:
        # a copy or an unpickled line: its views must view its own buffer, not a copy of it
        self.__dict__.update(state)
        self._flat = self._buf.reshape(self.batch_size * self._L, self.n_inputs)
        self._ring = self._buf[0]

    @property
    def delay_steps(self) -> int | NDArray[np.int64]:
        """N = D / dt: an int when every stream has the same delay, else an array (B,)."""
        if np.all(self._steps == self._steps[0]):
            return int(self._steps[0])
        return self._steps.copy()

    @property
    def delay_s(self) -> float | NDArray[np.float64]:
        """D in s, as :attr:`delay_steps` times the control period."""
        n = self.delay_steps
        return n * self.control_dt if isinstance(n, int) else n.astype(np.float64) * self.control_dt

    def reset(self, history: ArrayLike | Sequence[ArrayLike] | None = None) -> None:
        """Empty the line and load the pre-history ``U(theta)``, ``theta in [-D, 0)``.

        ``history`` is zeros when ``None``. Otherwise, oldest first (``history[0]`` is the
        command of ``theta = -D``, ``history[-1]`` that of ``theta = -dt``): shape
        (N, n_inputs) for a single stream or one shared by all streams, (B, N, n_inputs)
        for a batch with a common N, or a sequence of B arrays (N_b, n_inputs).
        """
        self._buf[:] = 0.0
        self._k = 0
        if history is None:
            return
        B, m = self.batch_size, self.n_inputs
        per_row: list[NDArray[np.float64]]
        if isinstance(history, (list, tuple)) and len(history) == B and B > 1 and np.ndim(history[0]) == 2:
            per_row = [np.asarray(h, dtype=float) for h in history]
        else:
            h = np.asarray(history, dtype=float)
            if h.ndim == 2:
                per_row = [h] * B
            elif h.ndim == 3 and h.shape[0] == B:
                per_row = list(h)
            else:
                raise ValueError(f"history must have shape (N, {m}) or ({B}, N, {m}), got {h.shape}")
        for b, h in enumerate(per_row):
            n = int(self._steps[b])
            if h.shape != (n, m):
                raise ValueError(
                    f"history for stream {b} must have shape ({n}, {m}) for a delay of {n} steps "
                    f"({n * self.control_dt:g} s), got {h.shape}"
                )
            if not np.all(np.isfinite(h)):
                raise ValueError(f"history for stream {b} must be finite")
            if n:
                slots = np.arange(-n, 0) % self._L
                self._buf[b, slots] = h

    def reset_rows(self, rows: ArrayLike, history: ArrayLike | None = None) -> None:
        """Empty the streams of the boolean mask ``rows`` (B,), the others going on: from the
        next :meth:`push` on, a reset stream delivers its pre-history (zeros, or ``history``
        (n, N, n_inputs) for its n rows, oldest first), then its own commands, exactly as
        after :meth:`reset` (the vector env's autoreset of one sub-env). Needs one delay."""
        mask = np.asarray(rows, dtype=bool)
        if mask.shape != (self.batch_size,):
            raise ValueError(f"rows must be a boolean mask of shape ({self.batch_size},), got {mask.shape}")
        # the next push at step k reads slot (k - N) % L, which only a push after the
        # reset can have filled: the N slots before k hold the pre-history
        self._buf[mask] = 0.0
        if history is not None:
            n = self.delay_steps
            if not isinstance(n, int):
                raise ValueError("reset_rows with a history needs one delay for every stream")
            h = np.asarray(history, dtype=float)
            if h.shape != (int(mask.sum()), n, self.n_inputs):
                raise ValueError(f"history must have shape ({int(mask.sum())}, {n}, {self.n_inputs}), got {h.shape}")
            if n:
                slots = (self._k + np.arange(-n, 0)) % self._L
                self._buf[np.ix_(np.flatnonzero(mask), slots)] = h

    def push(self, command: ArrayLike) -> NDArray[np.float64]:
        """Issue this step's command and return the command applied during this step.

        ``command`` is (n_inputs,) for a single stream, (B, n_inputs) for a batch. The
        return value is a new array of the same shape: the command issued N steps ago.
        """
        u = np.asarray(command, dtype=float)
        if u.shape != self._shape:
            raise ValueError(f"command must have shape {self._shape}, got {u.shape}")
        L, k = self._L, self._k
        if self._single:  # one stream: its ring (L, n_inputs), a view of the buffer
            self._ring[k % L] = u
            self._k = k + 1
            return self._ring[(k - self._uniform) % L].copy()
        self._buf[:, k % L] = u
        if self._uniform is not None:
            out = self._buf[:, (k - self._uniform) % L].copy()
        else:
            idx = (k - self._steps) % L
            idx += self._flat_base
            out = self._flat.take(idx, axis=0)
        self._k = k + 1
        return out

    def in_flight(self) -> NDArray[np.float64]:
        """Commands issued but not yet applied, oldest first: (N, n_inputs) or (B, N, n_inputs).

        Entry 0 is applied at the next :meth:`push`. Needs one delay for every stream.
        """
        n = self.delay_steps
        if not isinstance(n, int):
            raise ValueError("in_flight() needs one delay for every stream; this line has several")
        slots = (self._k - n + np.arange(n)) % self._L
        out = self._buf[:, slots].copy()
        return out[0] if self._single else out


class JitterDelayLine:
    """A delay whose lag varies: resampled each step, held with a probability, never reordering.

    The semantics of Isaac Lab's and mjlab's delay buffers on the 1 ms grid. Row b's lag is
    drawn uniformly from the whole periods ``[lag_min_steps[b], lag_max_steps[b]]`` at
    :meth:`reset`; at every later step it is kept with probability ``hold_prob`` and redrawn
    otherwise. The command applied at step k is the one issued at
    ``a_k = max(a_{k-1}, k - lag_k)``: the newest command the lag lets through, and never
    an older one than the last applied, so commands are applied in the order they were
    issued and the applied lag ``k - a_k`` stays within the range. Before the first command
    gets through, the line delivers zeros (the paper's zero pre-history).

    ``hold_prob = 1`` draws one lag per episode (a random constant delay); a range of one
    value is exactly :class:`DelayLine`.

    Randomness: one generator per row (:meth:`reset`), drawn in chunks of
    ``CHUNK`` x 2 uniforms (hold decision, new lag), so the streams are the same on any
    executor.
    """

    CHUNK = 1000

    @classmethod
    def around(
        cls, nominal_steps: ArrayLike, process: tuple[float, float, float], control_dt: float, *, n_inputs: int = 3, batch_size: int = 1
    ) -> JitterDelayLine:
        """The line of a scenario's delay process ``(delay_min_s, delay_max_s, delay_hold_prob)``:
        lags in ``nominal + [min, max]`` whole periods, at least 0."""
        lo_s, hi_s, hold = process
        n = np.asarray(nominal_steps, dtype=np.int64)
        lo = np.maximum(n + int(round(lo_s / control_dt)), 0)
        hi = np.maximum(n + int(round(hi_s / control_dt)), 0)
        return cls(lo, hi, hold, n_inputs=n_inputs, batch_size=batch_size)

    def __init__(
        self,
        lag_min_steps: ArrayLike,
        lag_max_steps: ArrayLike,
        hold_prob: float,
        *,
        n_inputs: int = 3,
        batch_size: int = 1,
    ) -> None:
        self.batch_size = B = _validate.positive_int(batch_size, "batch_size")
        self.n_inputs = _validate.positive_int(n_inputs, "n_inputs")
        lo = np.broadcast_to(np.asarray(lag_min_steps, dtype=np.int64), (B,)).copy()
        hi = np.broadcast_to(np.asarray(lag_max_steps, dtype=np.int64), (B,)).copy()
        if np.any(lo < 0) or np.any(hi < lo):
            raise ValueError(f"lags must satisfy 0 <= min <= max, got min {lo.tolist()} and max {hi.tolist()}")
        self.hold_prob = _validate.number(hold_prob, "delay_hold_prob", low=0.0, high=1.0)
        self._lo, self._hi = lo, hi
        self._L = int(hi.max()) + 1
        self._buf = np.zeros((B, self._L, self.n_inputs))
        self._rows = np.arange(B)
        self.reset([np.random.default_rng(b) for b in range(B)])

    def reset(self, rngs: list[np.random.Generator]) -> None:
        """Empty the line (zero pre-history) and draw each row's first lag from its generator."""
        if len(rngs) != self.batch_size:
            raise ValueError(f"{len(rngs)} generators for a batch of {self.batch_size}")
        self._rngs = list(rngs)
        self._buf[:] = 0.0
        self._k = 0
        self._u = np.empty((self.batch_size, self.CHUNK, 2))
        self._at = np.full(self.batch_size, self.CHUNK, dtype=np.int64)  # each row's next uniform
        self._start = np.zeros(self.batch_size, dtype=np.int64)  # the step each row was reset at
        self.lag = self._draw(self._next()[:, 1])
        self._applied = np.full(self.batch_size, np.iinfo(np.int64).min // 2, dtype=np.int64)

    def reset_rows(self, rows: ArrayLike, rngs: Sequence[np.random.Generator]) -> None:
        """Restart the rows of the boolean mask ``rows`` (B,), one generator each (in row
        order), the others going on: each restarted row then applies what a line
        :meth:`reset` with that generator would (its first lag drawn now, zeros until its
        first command gets through)."""
        mask = np.asarray(rows, dtype=bool)
        ids = np.flatnonzero(mask)
        if mask.shape != (self.batch_size,) or len(rngs) != len(ids):
            raise ValueError(f"reset_rows needs a mask of shape ({self.batch_size},) and one generator per row it sets, "
                             f"got {mask.shape} and {len(rngs)}")
        for b, g in zip(ids.tolist(), rngs):
            self._rngs[b] = g
        self._buf[mask] = 0.0
        self._at[mask] = self.CHUNK
        self._start[mask] = self._k
        self.lag = np.where(mask, self._draw(self._next(mask)[:, 1]), self.lag)
        self._applied[mask] = np.iinfo(np.int64).min // 2

    def _next(self, rows: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """The next (hold, lag) uniforms of every row, advancing only ``rows`` (all when None);
        the entries of the other rows are not theirs to use."""
        at = self._at
        need = at == self.CHUNK if rows is None else (at == self.CHUNK) & rows
        if need.any():
            for b in np.flatnonzero(need).tolist():
                self._u[b] = self._rngs[b].random((self.CHUNK, 2))
            at[need] = 0
        u = self._u[self._rows, np.minimum(at, self.CHUNK - 1)]
        if rows is None:
            at += 1
        else:
            at[rows] += 1
        return u

    def _draw(self, u: NDArray[np.float64]) -> NDArray[np.int64]:
        return self._lo + np.minimum((u * (self._hi - self._lo + 1)).astype(np.int64), self._hi - self._lo)

    def push(self, command: ArrayLike) -> NDArray[np.float64]:
        """Issue this step's commands (B, n_inputs); return the ones applied during this step."""
        u = np.asarray(command, dtype=float)
        if u.shape != (self.batch_size, self.n_inputs):
            raise ValueError(f"command must have shape {(self.batch_size, self.n_inputs)}, got {u.shape}")
        k = self._k
        live = self._start < k  # rows past the first step since their reset: they may redraw
        if live.any():
            every = bool(live.all())
            z = self._next(None if every else live)
            redraw = z[:, 0] >= self.hold_prob
            if not every:
                redraw &= live
            if redraw.any():
                self.lag = np.where(redraw, self._draw(z[:, 1]), self.lag)
        self._buf[:, k % self._L] = u
        a = np.maximum(self._applied, k - self.lag)
        self._applied = a
        # commands issued before a row's reset are not its own: its pre-history is zeros
        out = np.where((a >= self._start)[:, None], self._buf[self._rows, a % self._L], 0.0)
        self._k += 1
        return out

    @property
    def applied_lag_steps(self) -> NDArray[np.int64]:
        """(B,) the lag k - a_k of the command applied at the last push, in control periods."""
        return (self._k - 1) - self._applied


def delay_generator(seed: np.random.SeedSequence) -> np.random.Generator:
    """The generator of an episode's delay process: the child ``spawn_key + (1,)`` of the
    episode's seed sequence (the plant's noise draws from the sequence itself)."""
    return np.random.default_rng(np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key) + (1,)))

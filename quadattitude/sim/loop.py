"""The delayed closed loop on MuJoCo: many episodes in lockstep on one plant batch.

Control step k at ``t_k = k dt`` reads the measured state ``(R, Omega)(t_k)`` from MuJoCo,
asks the controller for ``U(t_k)``, passes it through the FIFO :class:`~quadattitude.DelayLine` and holds
the delayed torque ``U(t_k - D)`` on the body-torque actuators for one physics step. This
is eq. (1), ``I Omega' = -Omega x I Omega + U(t - D)``, with a zero-order hold at 1 ms.

:func:`~quadattitude.run_batch` runs many episodes at once on ``mujoco.batch.Batch`` (every
study runs it through :mod:`quadattitude.runner`); :func:`~quadattitude.simulate`
(:mod:`quadattitude.sim.episode`) is a batch of one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..controllers import Controller, controller_spec, make_controller
from ..model import CONTROL_DT
from ..plant import BatchPlant, PlantParams, record_sample
from ..plant.limits import ActuatorLimits
from ..plant.params import episode_seed
from ..so3 import matrix_to_quat_wxyz
from .delay import DelayLine, JitterDelayLine, delay_generator
from .metrics import EpisodeMetrics, metrics_from_series

__all__ = ["BatchResult", "run_batch", "controller_groups", "horizon_steps", "make_delay_line", "PROGRESS_EVERY"]

#: Control steps between two progress callbacks of :func:`~quadattitude.run_batch`.
PROGRESS_EVERY: int = 500


@dataclass
class BatchResult:
    """Outcome of :func:`~quadattitude.run_batch`: per-episode series (B, n + 1) and divergence flags.

    Rows stop at ``end[b]`` (inclusive); later samples of a diverged row repeat nothing
    and are NaN. ``R``, ``omega``, ``torque_cmd`` and ``torque_applied`` are present
    when the run recorded full trajectories.
    """

    t: NDArray[np.float64]
    angle_rad: NDArray[np.float64]
    rate: NDArray[np.float64]
    torque_norm: NDArray[np.float64]
    end: NDArray[np.int64]
    diverged: NDArray[np.bool_]
    control_dt: float
    R: NDArray[np.float64] | None = None
    omega: NDArray[np.float64] | None = None
    torque_cmd: NDArray[np.float64] | None = None
    torque_applied: NDArray[np.float64] | None = None
    #: why each diverged row stopped ('' for the others), from the plant
    reason: list[str] = field(default_factory=list)
    #: (angle deg, rate rad/s): the scenario's success band the metrics judge settling by
    success_band: tuple[float, float] = (1.0, 0.01)
    #: (B,) control periods in which any actuator of the row was at its limit
    saturated_steps: NDArray[np.int64] | None = None
    #: the settling rule (:mod:`quadattitude.sim.metrics`): None, to the end; W, a dwell of W s
    success_dwell_s: float | None = None

    def metrics(self, b: int) -> EpisodeMetrics:
        """Metrics of episode ``b``."""
        e = int(self.end[b]) + 1
        return metrics_from_series(
            self.t[:e], self.angle_rad[b, :e], self.rate[b, :e], self.torque_norm[b, :e],
            self.control_dt, bool(self.diverged[b]), self.reason[b] if self.reason else "",
            success_angle_deg=self.success_band[0], success_rate=self.success_band[1],
            saturated_steps=0 if self.saturated_steps is None else int(self.saturated_steps[b]),
            success_dwell_s=self.success_dwell_s,
        )


def horizon_steps(horizon: float, control_dt: float) -> int:
    """Number of control steps in ``horizon`` s, which must be positive and finite."""
    return _validate.horizon_steps(horizon, control_dt)


def controller_groups(
    rows: Sequence[tuple[str, float, float | None]],
    options: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    control_dt: float = CONTROL_DT,
    rank: Sequence[str] | None = None,
    row_options: Sequence[Mapping[str, Any] | None] | None = None,
    actuator_limits: ActuatorLimits | None = None,
) -> tuple[list[int], list[tuple[Controller, range]]]:
    """One controller per name for a lockstep batch: the order of the rows and the groups.

    ``rows`` are ``(controller name, true delay D, D_hat or None)``, one per episode. The
    rows are ordered by (name's position in ``rank``, D_hat, original index): contiguous rows
    of one name share one controller built with ``options[name]``, the per-row delays as
    an array and, for controllers that compensate a delay, the per-row D_hat (rows with
    equal D_hat are adjacent, which fills the predictor's vector blocks). ``row_options``
    (one mapping or None per row, e.g. tuned gains per delay) override ``options`` for their
    rows; rows with different ones get different controllers. Returns ``(order, groups)``:
    ``order[i]`` is the original index of batch row i, and ``groups`` is what
    :func:`~quadattitude.run_batch` takes.
    """
    names = list(dict.fromkeys(r[0] for r in rows)) if rank is None else list(rank)
    extra = [None] * len(rows) if row_options is None else list(row_options)
    keys = [() if e is None else tuple(sorted((k, repr(v)) for k, v in e.items())) for e in extra]
    order = sorted(range(len(rows)), key=lambda i: (names.index(rows[i][0]), keys[i], rows[i][2] or 0.0, i))
    groups: list[tuple[Controller, range]] = []
    start = 0
    while start < len(order):
        name, key = rows[order[start]][0], keys[order[start]]
        stop = start
        while stop < len(order) and rows[order[stop]][0] == name and keys[order[stop]] == key:
            stop += 1
        block = [rows[i] for i in order[start:stop]]
        opts = dict((options or {}).get(name, {}))
        opts.update(extra[order[start]] or {})
        if controller_spec(name).compensates_delay and "delay_model" not in opts:
            opts["delay_model"] = np.array([d if dm is None else dm for _, d, dm in block])
        ctrl = make_controller(name, delay=np.array([d for _, d, _ in block]), control_dt=control_dt, actuator_limits=actuator_limits, **opts)
        groups.append((ctrl, range(start, stop)))
        start = stop
    return order, groups


def _plants(plant: ArrayLike | Sequence[PlantParams], B: int) -> list[PlantParams]:
    if isinstance(plant, PlantParams):
        return [plant] * B
    if isinstance(plant, Sequence) and plant and isinstance(plant[0], PlantParams):
        if len(plant) != B:
            raise ValueError(f"{len(plant)} plants for a batch of {B}")
        return list(plant)  # type: ignore[arg-type]
    inertia = np.broadcast_to(np.asarray(plant, dtype=float), (B, 3))
    first = PlantParams(inertia=inertia[0])
    return [first if np.array_equal(row, inertia[0]) else PlantParams(inertia=row) for row in inertia]


def make_delay_line(
    delays: NDArray[np.float64],
    control_dt: float,
    batch_size: int,
    delay_process: tuple[float, float, float] | None = None,
    seeds: Sequence[np.random.SeedSequence] | None = None,
) -> DelayLine | JitterDelayLine:
    """The delay line of a batch: the FIFO of ``delays``, or the scenario's varying delay.

    The varying one has lags ``delay + [delay_min_s, delay_max_s]`` (at least 0) and row b
    draws from ``SeedSequence(seed_b.entropy, spawn_key=seed_b.spawn_key + (1,))``, a child of
    the seed the plant's noise uses.
    """
    if delay_process is None:
        return DelayLine(delays, control_dt=control_dt, n_inputs=3, batch_size=batch_size)
    n = np.rint(np.asarray(delays, dtype=float) / control_dt).astype(np.int64)
    line = JitterDelayLine.around(n, delay_process, control_dt, n_inputs=3, batch_size=batch_size)
    seq = [episode_seed(0, b) for b in range(batch_size)] if seeds is None else list(seeds)
    line.reset([delay_generator(s) for s in seq])
    return line


def run_batch(
    groups: Sequence[tuple[Controller, ArrayLike]],
    delay: ArrayLike,
    horizon: float,
    R0: ArrayLike,
    omega0: ArrayLike,
    inertia: ArrayLike | Sequence[PlantParams] | PlantParams,
    *,
    torque_history: ArrayLike | None = None,
    control_dt: float = CONTROL_DT,
    record_full: bool = False,
    nthread: int = 1,
    progress: Callable[[int], None] | None = None,
    seeds: Sequence[np.random.SeedSequence] | None = None,
    success_band: tuple[float, float] = (1.0, 0.01),
    delay_process: tuple[float, float, float] | None = None,
    success_dwell_s: float | None = None,
) -> BatchResult:
    """Run B delayed closed loops in lockstep on one :class:`~quadattitude.plant.BatchPlant`.

    Each control step: the plant senses the state, each controller group computes its
    commands from the measured state, the :class:`~quadattitude.DelayLine` delays them, the plant
    actuates the delayed command and reports what it applied, and the plant steps.
    Metrics come from the plant's true state and applied torque.

    Parameters
    ----------
    groups
        ``(controller, rows)`` pairs: the controller drives the episodes ``rows`` (indices
        into the batch) as one controller batch. Every row belongs to exactly one group
        (:func:`~quadattitude.controller_groups` builds them).
    delay
        True input delay D in s, (B,) or one value.
    horizon
        Episode length in s.
    R0, omega0
        Initial attitudes (B, 3, 3) and body rates (B, 3) in rad/s.
    inertia
        The plants: one :class:`~quadattitude.plant.PlantParams` per row (or one for all),
        or principal moments (B, 3) in kg m^2. Inputs are trusted: validate at the caller.
    torque_history
        Pre-history U(theta) on [-D, 0), (B, N, 3), shared N; None for zeros.
    record_full
        Keep R, omega and both torques per sample (memory B x n x 21 doubles).
    nthread
        Threads of the MuJoCo batch.
    progress
        Called with the number of episode-steps advanced since its last call, every
        ``PROGRESS_EVERY`` control steps.
    seeds
        One ``SeedSequence`` per row for the plant's random effects (noise, bias, gusts).
    success_band
        (angle in deg, rate in rad/s) within which the metrics count an episode as settled.
    delay_process
        ``(delay_min_s, delay_max_s, delay_hold_prob)``: the true lag varies around ``delay``
        (a :class:`~quadattitude.sim.delay.JitterDelayLine`, drawing from a child of each row's
        seed); ``delay`` stays what the controllers are told. None: the FIFO delay.
    success_dwell_s
        The settling rule: None, in the band to the end; W, the first dwell of W s
        (:mod:`quadattitude.sim.metrics`).
    """
    R0 = np.asarray(R0, dtype=float)
    B = len(R0)
    n = horizon_steps(horizon, control_dt)
    delays = np.broadcast_to(np.asarray(delay, dtype=float), (B,))
    line = make_delay_line(delays, control_dt, B, delay_process, seeds)
    if torque_history is not None:
        if delay_process is not None:
            raise ValueError("a torque_history needs the constant delay; this scenario's delay varies")
        line.reset(torque_history)

    covered = np.zeros(B, dtype=int)
    group_rows: list[tuple[Controller, slice | NDArray[np.int64]]] = []
    reset_failed: dict[int, str] = {}
    for controller, rows in groups:
        r = np.asarray(rows, dtype=np.int64)
        covered[r] += 1
        # contiguous rows become a slice: the controller then gets views, not copies
        if r.size and np.array_equal(r, np.arange(r[0], r[0] + r.size)):
            group_rows.append((controller, slice(int(r[0]), int(r[0]) + r.size)))
        else:
            group_rows.append((controller, r))
        try:
            if torque_history is None:
                controller.reset()
            else:
                controller.reset(np.asarray(torque_history, dtype=float)[r])
        except Exception as exc:  # the controller's bug ends its episodes at t = 0, with the reason, not the batch
            reset_failed[len(group_rows) - 1] = f"controller reset() raised {type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
    if np.any(covered != 1):
        raise ValueError("every episode must belong to exactly one controller group")

    plant = BatchPlant(_plants(inertia, B), control_dt=control_dt, nthread=nthread)
    plant.reset(matrix_to_quat_wxyz(R0), np.asarray(omega0, dtype=float), seeds)

    t = np.arange(n + 1) * control_dt
    angle = np.full((B, n + 1), np.nan)
    rate = np.full((B, n + 1), np.nan)
    tnorm = np.full((B, n + 1), np.nan)
    m = n + 1 if record_full else 0
    R_rec = np.full((B, m, 3, 3), np.nan)
    w_rec = np.full((B, m, 3), np.nan)
    cmd_rec = np.full((B, m, 3), np.nan)
    app_rec = np.full((B, m, 3), np.nan)
    u_cmd = np.zeros((B, 3))
    # what each controller reads: read-only views of the plant's measured state (the same
    # buffers every step), so a controller that writes into its inputs cannot move the plant
    calls = []
    for controller, r in group_rows:
        if isinstance(r, slice):
            R_view, w_view = plant.R_measured[r], plant.omega_measured[r]
            R_view.flags.writeable = False
            w_view.flags.writeable = False
        else:
            R_view = w_view = None  # fancy indexing copies each step
        mask = np.zeros(B, dtype=bool)
        mask[r] = True
        calls.append((controller, r, R_view, w_view, int(mask.sum()), mask))
    for i in sorted(reset_failed, reverse=True):
        plant.stop(calls[i][5], reset_failed[i])
        del calls[i]
    for k in range(n + 1):
        R, w = plant.sense()
        failed = None
        for i, (controller, r, R_view, w_view, size, mask) in enumerate(calls):
            try:
                out = controller(R[r] if R_view is None else R_view, w[r] if w_view is None else w_view)
            except Exception as exc:  # the controller's bug ends its episodes, with the reason, not the batch
                why = f"controller raised {type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
            else:
                try:
                    out = np.asarray(out, dtype=np.float64)  # no copy for a float64 array
                except (TypeError, ValueError) as exc:
                    why = f"controller returned a non-numeric command ({' '.join(str(exc).split())[:120]})"
                else:
                    if out.shape == (size, 3):
                        u_cmd[r] = out
                        continue
                    why = f"controller returned shape {out.shape} for {size} vehicles, not ({size}, 3)"
            plant.stop(mask, why)
            u_cmd[r] = 0.0
            failed = (failed or []) + [i]
        if failed:
            calls = [c for i, c in enumerate(calls) if i not in failed]
        u_app = plant.actuate(line.push(u_cmd))
        record_sample(k, plant.R, plant.omega_body, u_cmd, u_app, plant.end, angle, rate, tnorm, R_rec, w_rec, cmd_rec, app_rec)
        if plant.done:
            break
        if progress is not None and k and k % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY * B)
        if k == n:
            break
        plant.step()

    end = np.minimum(plant.end, n)
    out = BatchResult(
        t=t, angle_rad=angle, rate=rate, torque_norm=tnorm, end=end, diverged=plant.diverged.copy(),
        control_dt=control_dt, reason=[plant.reason(b) for b in range(B)],
        success_band=(float(success_band[0]), float(success_band[1])), saturated_steps=plant.saturated_steps.copy(),
        success_dwell_s=success_dwell_s,
    )
    if record_full:
        out.R, out.omega, out.torque_cmd, out.torque_applied = R_rec, w_rec, cmd_rec, app_rec
    return out

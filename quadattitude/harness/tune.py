"""Tuning: the same effort for every controller, per scenario and per delay.

:func:`tune` searches a registered controller's *tunable* options (as its spec declares
them, within their search ranges, on a log scale where declared) with CMA-ES (the ``cma``
package, ``pip install "quadattitude[tune]"``). Each generation's candidates run as one
lockstep batch through :func:`quadattitude.run_batch`, over a fixed set of initial conditions.

**Objective** (minimised): the mean over the initial conditions of a per-episode cost, the
settling time for an episode that settles (in the scenario's success band, by the horizon),
and ``horizon + penalty_s * rms / 180 deg`` for one that does not, ``rms`` being its RMS
attitude error over the horizon (a diverged episode charged 180 deg after it stopped, as in
the score card). Every unsettled episode thus costs at least the horizon, more than any
settled one, and the objective keeps a slope where nothing settles yet (a flat penalty gives
CMA-ES nothing to follow there). Default penalty: one more horizon.

**Training and test are disjoint.** The initial conditions and the noise of tuning come
from the tuning stream (:data:`quadattitude.plant.params.STREAM_TUNE`), those of sweeps and
the score card from the evaluation stream, for any seeds: a tuned entry is never scored on
the starts or the noise draws it was tuned on.

**Robustness** (``robust_delay``, ``robust_inertia``; both 0.1 by default, the CLI's too):
the objective's episodes do not all run at the nominal point. Start i runs condition
``i mod K`` of the design {true delay D, (1 + robust_delay) D} x {plant inertia (1 -
robust_inertia), (1 + robust_inertia)} x the model's (K = 4; a factor of 0 drops its
axis), the controller always told the nominal D and the model inertia. A candidate that
loses the loop 10 % past its delay thus pays for it, in the same batch and at the same cost.

Delays are tuned in increasing order, each search starting from the best options of the
delay before it: the optimum moves continuously with D. The first starts from the declared
defaults, unless they settle none of the tuning starts there and the centre of the search box
(the midpoint of every (log) range) settles some: from a start where nothing settles, the
objective is nearly flat (PX4's defaults, made for a vehicle without a delay, are unstable at
D = 0.05 s). The two probes are outside the budget; every entry gets them, and they are
candidates for the first delay's best.

**Never worse than the start.** Each delay's start (the first delay's probe, then the previous
delay's best) is injected, unchanged, into the search's first generation: it is evaluated at
the new delay, competes for the best and is ranked by CMA-ES with the samples drawn around it.
A continuation step that lands only on worse points thus keeps the options it started from
instead of returning the least bad of them. It takes one slot of the budget. The same seed
gives the same ``tuned.json``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate
from ..controllers import controller_spec
from ..controllers.base import Option
from ..sim.initial import initial_conditions
from ..model import CONTROL_DT
from ..plant import Scenario
from ..plant.params import STREAM_TUNE
from ..plant.scenario import scenario as as_scenario
from ..runner import Episode, Executor, run_episodes
from .scorecard import DIVERGED_ANGLE_DEG, charged_rms_deg
from .tune_log import EvaluationLog
from .tuned import TUNED_FORMAT

__all__ = ["TuneResult", "EvaluationLog", "tune", "require_cma", "objective", "robust_conditions", "evaluate_candidates", "ROBUST_DELAY", "ROBUST_INERTIA"]

#: Default spread of the robust objective: the true delay up to 10 % longer than the nominal
#: one, the plant inertia 10 % either side of the model's.
ROBUST_DELAY: float = 0.1
ROBUST_INERTIA: float = 0.1


def robust_conditions(robust_delay: float, robust_inertia: float) -> list[tuple[float, float]]:
    """The design of the robust objective: ``(delay factor, inertia scale)`` pairs, the
    product of {1, 1 + robust_delay} and {1 - robust_inertia, 1 + robust_inertia} (an axis
    with a spread of 0 is the nominal point alone)."""
    d = _validate.number(robust_delay, "--robust-delay", low=0.0, high=1.0)
    e = _validate.number(robust_inertia, "--robust-inertia", low=0.0, high=0.5, high_open=True)
    delays = [1.0, 1.0 + d] if d > 0 else [1.0]
    scales = [1.0 - e, 1.0 + e] if e > 0 else [1.0]
    return [(f, s) for f in delays for s in scales]


def require_cma() -> Any:
    try:
        import cma
    except ImportError:
        raise ValueError('tuning needs the optimiser extra: pip install "quadattitude[tune]" (the cma package)') from None
    return cma


@dataclass(frozen=True)
class TuneResult:
    """The tuned options of one controller in one scenario, per delay."""

    controller: str
    scenario: Scenario
    per_delay: dict[float, dict[str, Any]]
    n_initial: int
    seed: int
    budget: int
    horizon_s: float
    penalty_s: float
    fixed_options: dict[str, Any] = field(default_factory=dict)
    robust_delay: float = 0.0
    robust_inertia: float = 0.0
    #: the bench suite this was tuned for (``quadattitude tune-suite``), None for a lone tune
    suite_id: str | None = None
    #: each delay's start a member of its first generation, the probes candidates (:func:`tune`)
    keep_start: bool = True

    def options_for(self, delay_s: float) -> dict[str, Any]:
        """The tuned options at ``delay_s`` (a delay that was tuned, to 1 us)."""
        for d, entry in self.per_delay.items():
            if abs(d - delay_s) < 1e-6:
                return dict(entry["options"])
        raise ValueError(f"delay {delay_s:g} s was not tuned; tuned delays: {', '.join(f'{d:g}' for d in self.per_delay)}")

    def as_dict(self) -> dict[str, Any]:
        return {
            "format": TUNED_FORMAT,
            "controller": self.controller,
            "scenario": self.scenario.as_dict(),
            "fingerprint": self.scenario.fingerprint,
            **({"suite": self.suite_id} if self.suite_id is not None else {}),
            "objective": f"mean over {self.n_initial} initial conditions (random, seed {self.seed}, the tuning stream) of the settling time; "
                         f"not settled = horizon {self.horizon_s:g} s + {self.penalty_s:g} s x RMS attitude error over the horizon / 180 deg "
                         "(diverged: 180 deg after it stopped); start i runs robust condition i mod K (true delay factor, plant inertia scale) "
                         f"of {robust_conditions(self.robust_delay, self.robust_inertia)}; "
                         "delays in increasing order, each started from the previous delay's best"
                         + ("; every delay's start is a member of its first generation, and the start probes are candidates"
                            if self.keep_start else ""),
            "stream": "tune",
            "robust": {"delay": self.robust_delay, "inertia": self.robust_inertia,
                       "conditions": [list(c) for c in robust_conditions(self.robust_delay, self.robust_inertia)]},
            "n_initial": self.n_initial,
            "seed": self.seed,
            "budget": self.budget,
            **({"keep_start": True} if self.keep_start else {}),
            "horizon_s": self.horizon_s,
            "penalty_s": self.penalty_s,
            "fixed_options": self.fixed_options,
            "delays": [{"delay_s": d, **entry} for d, entry in self.per_delay.items()],
        }

    def markdown(self) -> str:
        names = [o for o in next(iter(self.per_delay.values()))["options"]]
        head = "| D (s) | " + " | ".join(names) + " | objective (s) | converged | evaluations |"
        lines = [head, "|---|" + "---|" * (len(names) + 3)]
        for d, e in self.per_delay.items():
            lines.append(
                f"| {d:g} | " + " | ".join(f"{e['options'][n]:.4g}" for n in names)
                + f" | {e['objective']:.3f} | {e['converged']}/{self.n_initial} | {e['evaluations']} |"
            )
        return "\n".join(lines)


def objective(settling: Sequence[float | None], horizon_s: float, penalty_s: float, rms_deg: Sequence[float] | None = None) -> float:
    """Mean per-episode cost: the settling time, or for None (not settled)
    ``horizon_s + penalty_s * rms / 180`` with that episode's horizon RMS error in deg
    (``rms_deg``; without it, 180: the flat penalty ``horizon_s + penalty_s``)."""
    rms = [DIVERGED_ANGLE_DEG] * len(settling) if rms_deg is None else list(rms_deg)
    if len(rms) != len(settling):
        raise ValueError(f"objective: {len(settling)} settling times but {len(rms)} RMS errors")
    cost = [horizon_s + penalty_s * min(max(r, 0.0), DIVERGED_ANGLE_DEG) / DIVERGED_ANGLE_DEG if t is None else t
            for t, r in zip(settling, rms)]
    return float(np.mean(cost))


def _encode(opts: Sequence[Option], values: Mapping[str, float]) -> list[float]:
    return [math.log(values[o.name]) if o.log else float(values[o.name]) for o in opts]


def _decode(opts: Sequence[Option], x: Sequence[float]) -> dict[str, float]:
    out = {}
    for o, v in zip(opts, x):
        lo, hi = o.search  # type: ignore[misc]
        value = math.exp(v) if o.log else float(v)
        out[o.name] = float(min(max(value, lo), hi))  # the declared range, whatever the optimiser does
    return out


def tune(
    controller: str,
    delays_s: Sequence[float],
    *,
    scenario: str | Scenario = "paper",
    n_initial: int = 16,
    seed: int = 0,
    budget: int = 200,
    horizon_s: float = 10.0,
    penalty_s: float | None = None,
    fixed_options: Mapping[str, Any] | None = None,
    popsize: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
    robust_delay: float = ROBUST_DELAY,
    robust_inertia: float = ROBUST_INERTIA,
    log: EvaluationLog | None = None,
    keep_start: bool = True,
) -> TuneResult:
    """Tune ``controller``'s tunable options for ``scenario``, separately at each delay.

    ``budget`` caps the candidate evaluations per delay (each is ``n_initial`` episodes);
    ``fixed_options`` are set and not searched. CMA-ES starts, at the smallest delay, at the
    options' defaults, and at each further delay at the previous delay's best, with a step
    of a quarter of each option's (log) search range; ``seed`` seeds it, the initial conditions
    and the episodes' noise. ``progress(done, total)`` counts evaluations. ``executor``
    (:func:`~quadattitude.runner.episode_executor`) runs each generation's episodes on
    worker processes or Ray; the result does not depend on it. ``robust_delay`` and
    ``robust_inertia`` set the robust objective's spread (module docstring; 0 and 0: every
    episode at the nominal point). ``log`` (an :class:`EvaluationLog`) keeps every evaluation
    as it is made and supplies the ones it already holds: CMA-ES, seeded, asks for the same
    candidates again, so a run resumed from a killed one's log replays it without simulating
    and ends at the same result as one never interrupted. ``keep_start`` (default) makes each
    delay's start a member of its first generation and the probes candidates (module
    docstring: never worse than the start); ``False`` is the protocol without it, which the
    files of ``quadattitude-bench/2`` were tuned with.
    """
    cma = require_cma()
    spec = controller_spec(controller)
    fixed, opts = searched_options(spec, fixed_options)
    scenario = as_scenario(scenario)
    n_initial = _validate.positive_int(n_initial, "--initial random:N")
    seed = _validate.integer(seed, "--seed", low=0)
    budget = _validate.integer(budget, "--budget", low=1, high=100_000)
    steps = _validate.horizon_steps(horizon_s, CONTROL_DT, "--horizon")
    horizon_s = steps * CONTROL_DT
    penalty = horizon_s if penalty_s is None else _validate.nonnegative(penalty_s, "penalty_s")
    delays = sorted({_validate.delay_steps(d, CONTROL_DT, "--delays value") * CONTROL_DT for d in delays_s})
    conditions = robust_conditions(robust_delay, robust_inertia)
    for d in delays:
        _validate.delay_steps(round(max(f for f, _ in conditions) * d / CONTROL_DT) * CONTROL_DT, CONTROL_DT, "--robust-delay x --delays")
    ics = initial_conditions("random", n_initial, seed, STREAM_TUNE)
    R0 = np.array([r for _, r, _ in ics])
    w0 = np.array([w for _, _, w in ics])
    lo = [math.log(o.search[0]) if o.log else o.search[0] for o in opts]  # type: ignore[index]
    hi = [math.log(o.search[1]) if o.log else o.search[1] for o in opts]  # type: ignore[index]
    x0 = [min(max(v, a), b) for v, a, b in zip(_encode(opts, {o.name: o.default for o in opts}), lo, hi)]
    # a step of a quarter of each option's own (log) search range: CMA-ES's global sigma times
    # per-coordinate scales, so that a linear range of 0.2 s beside a log range of 7 does not
    # shrink the search of the other options to the narrow one's
    widths = [float(b - a) for a, b in zip(lo, hi)]
    sigma0 = 0.25
    total = budget * len(delays)
    done = 0
    known: dict[tuple[float, tuple[float, ...]], tuple[float, int]] = {} if log is None else log.known()
    per_delay: dict[float, dict[str, Any]] = {}

    def probe(d: float, x: Sequence[float]) -> tuple[float, int]:
        """One point's objective and settled count at ``d`` (from the log when it holds it)."""
        key = (round(d, 9), tuple(float(v) for v in x))
        if key not in known:
            (j,), (k,) = evaluate_candidates(controller, [_decode(opts, x)], fixed, d, scenario, R0, w0, horizon_s, penalty, seed, executor, conditions)
            known[key] = (j, k)
            if log is not None:
                log.append([{"delay_s": key[0], "x": list(key[1]), "objective": j, "converged": k, "probe": True}])
        return known[key]

    # the first search starts from the declared defaults, unless they settle none of the
    # starts and the centre of the search box does: a start from which nothing settles gives
    # CMA-ES a flat objective to climb out of (two probes, outside the budget)
    start = "defaults"
    probed = [x0]
    if probe(delays[0], x0)[1] == 0:
        centre = [0.5 * (a + b) for a, b in zip(lo, hi)]
        probed.append(centre)
        if probe(delays[0], centre)[1] > 0:
            x0, start = centre, "centre of the search box"
    prev: float | None = None
    for d in delays:
        if prev is not None:  # continuation: start from the best options of the previous delay
            x0 = [min(max(v, a), b) for v, a, b in zip(_encode(opts, per_delay[prev]["options"]), lo, hi)]
        prev = d
        es = cma.CMAEvolutionStrategy(
            x0, sigma0, {"bounds": [lo, hi], "CMA_stds": widths, "seed": seed + 1, "popsize": popsize or 4 + int(3 * math.log(len(opts))),
                         "verbose": -9},
        )
        # the start is a member of the first generation (injected as is): it is evaluated at
        # this delay, so the result is never worse than the options it started from, and CMA-ES
        # ranks it with the samples around it
        best: tuple[float, dict[str, float], int] | None = None
        if keep_start:
            es.inject([x0], force=True)
        if keep_start and prev == delays[0]:  # the probes are candidates too
            for x in probed:
                j, k = probe(d, x)
                if best is None or j < best[0]:
                    best = (j, _decode(opts, x), k)
        used = 0
        while used < budget:
            X = es.ask()
            X = X[: budget - used]
            cands = [_decode(opts, x) for x in X]
            keys = [(round(d, 9), tuple(float(v) for v in x)) for x in X]
            todo = [i for i, key in enumerate(keys) if key not in known]
            if todo:
                Jn, cn = evaluate_candidates(controller, [cands[i] for i in todo], fixed, d, scenario, R0, w0, horizon_s, penalty, seed, executor, conditions)
                for i, j, k in zip(todo, Jn, cn):
                    known[keys[i]] = (j, k)
                if log is not None:
                    log.append([{"delay_s": keys[i][0], "x": list(keys[i][1]), "objective": known[keys[i]][0],
                                 "converged": known[keys[i]][1]} for i in todo])
            J = [known[key][0] for key in keys]
            conv = [known[key][1] for key in keys]
            used += len(cands)
            done += len(cands)
            for c, j, k in zip(cands, J, conv):
                if best is None or j < best[0]:
                    best = (j, c, k)
            if progress is not None:
                progress(done, total)
            if len(X) < es.popsize:
                break
            es.tell(X, J)
        assert best is not None
        per_delay[d] = {"options": {**fixed, **best[1]}, "objective": best[0], "converged": best[2], "evaluations": used,
                        "start": start if prev == delays[0] else "the previous delay's best"}
    return TuneResult(controller, scenario, per_delay, n_initial, seed, budget, horizon_s, penalty, dict(fixed),
                      float(robust_delay), float(robust_inertia), keep_start=keep_start)


def searched_options(spec: Any, fixed_options: Mapping[str, Any] | None) -> tuple[dict[str, Any], list[Option]]:
    """The fixed options (parsed) and the options left to search, for ``spec``; ``ValueError``
    for a fixed ``delay_model`` (tuning tells the controller the nominal D) or nothing left."""
    fixed = spec.resolve(dict(fixed_options or {}))
    if spec.compensates_delay and "delay_model" in fixed:
        raise ValueError(f"--set {spec.name}.delay_model={_validate.show(fixed['delay_model'])}: tuning tells the controller the "
                         "nominal D (the robust spread varies the true one)")
    opts = [o for o in spec.tunable() if o.name not in fixed]
    if not opts:
        raise ValueError(f"controller {spec.name!r} has no tunable options left to tune "
                         f"(declared: {', '.join(o.name for o in spec.options) or 'none'})")
    return fixed, opts


def evaluate_candidates(
    controller: str, cands: list[dict[str, float]], fixed: Mapping[str, Any], delay: float, scenario: Scenario,
    R0: np.ndarray, w0: np.ndarray, horizon_s: float, penalty_s: float, seed: int, executor: Executor | None = None,
    conditions: Sequence[tuple[float, float]] = ((1.0, 1.0),),
) -> tuple[list[float], list[int]]:
    """Objective and number settled for each candidate: its episodes from every initial
    condition, start i under robust condition ``i mod len(conditions)`` (true delay factor,
    plant inertia scale; the controller is told ``delay`` and the model inertia), in
    lockstep batches of the runner (split across ``executor``'s workers), on the tuning
    stream."""
    n = len(R0)
    compensates = controller_spec(controller).compensates_delay
    eps = []
    for c_i, cand in enumerate(cands):
        for i in range(n):
            factor, scale = conditions[i % len(conditions)]
            true_delay = round(factor * delay / CONTROL_DT) * CONTROL_DT
            eps.append(Episode((c_i, i), controller, true_delay, delay if compensates else None, (float(scale),) * 3,
                               R0[i], w0[i], i, {**fixed, **cand}, scenario.name))
    metrics = run_episodes(eps, scenario, horizon_s, seed, executor=executor, stream=STREAM_TUNE)
    J: list[float] = []
    conv: list[int] = []
    for c_i in range(len(cands)):
        ms = [metrics[(c_i, i)] for i in range(n)]
        rms = [charged_rms_deg(m.rms_angle_deg, m.diverged, m.end_time, horizon_s) for m in ms]
        J.append(objective([m.settling_time for m in ms], horizon_s, penalty_s, rms))
        conv.append(sum(m.converged for m in ms))
    return J, conv

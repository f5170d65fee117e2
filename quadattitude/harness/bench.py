"""``quadattitude bench``: the versioned benchmark suite, run as sweeps and scored.

A :class:`BenchSuite` names the controllers, scenarios, delays and initial conditions of
the benchmark. :func:`run_bench` runs it as one sweep per scenario (``OUT/<scenario>/``,
each an ordinary sweep directory: ``config.json`` and the durable ``results.csv``, so
``resume=True`` finishes a killed run), every episode from the same random initial
conditions, with the plant's inertia equal to the model's and D_hat = D, and scores the
rows (:mod:`quadattitude.harness.scorecard`). A tuned.json (``quadattitude tune``) gives
its controller its tuned options, per delay, in the scenario it was tuned for; elsewhere a
controller runs with its documented defaults, and the card says which.

The suites (:mod:`quadattitude.harness.suites`): ``quadattitude-bench/2``, the default, and
``quadattitude-bench/1``, each with a ``-quick`` variant. A suite's own tuned files (shipped in
the package) are used unless the run asks for defaults; a ``--tuned`` file replaces the one
for its controller and scenario. Changing an axis makes the id ``<id>+custom`` and the card
records the axes actually run.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .. import _validate
from ..controllers import load_plugin
from ..plant.scenario import defining_fields
from ..plant.scenario import scenario as as_scenario
from .scorecard import ScoreCard, score_card
from .lock import OutputLock, SweepRefused
from .store import _differences, _versions
from .suites import DEFAULT_SUITE, MAX_BENCH_EPISODES, SUITES, BenchSuite, packaged_tuned
from .store import read_results
from .sweep import SweepConfig, check_output, sweep_in_held
from .tuned import load_tuned

__all__ = ["BenchSuite", "SUITES", "DEFAULT_SUITE", "run_bench", "bench_in_held", "bench_configs", "MAX_BENCH_EPISODES", "packaged_tuned"]

def _tuned_by_scenario(
    paths: Sequence[str], suite: BenchSuite, packaged: Sequence[str] = (),
) -> dict[str, dict[str, tuple[str, tuple[tuple[float, dict[str, Any]], ...]]]]:
    """``{scenario: {controller: (path, ((delay_s, options), ...))}}`` from tuned.json files:
    the suite's ``packaged`` ones first, then ``paths`` (which replace them)."""
    paths = list(packaged) + list(paths)
    scenarios = {name: as_scenario(name) for name in suite.scenarios}
    by_name = {w.name: w for w in scenarios.values()}
    out: dict[str, dict[str, tuple[str, tuple[tuple[float, dict[str, Any]], ...]]]] = {}
    for path in paths:
        data = load_tuned(path)
        name, scenario = data["controller"], data["scenario"]
        sc = scenario.get("name") if isinstance(scenario, dict) else None
        if name not in suite.controllers:
            raise ValueError(f"--tuned {path} tunes {name!r}, which is not in the suite's controllers ({', '.join(suite.controllers)})")
        if sc not in by_name:
            raise ValueError(f"--tuned {path} was tuned in scenario {sc!r}, which is not in the suite's scenarios ({', '.join(by_name)})")
        if "fingerprint" in data and data["fingerprint"] != by_name[sc].fingerprint:
            raise ValueError(f"--tuned {path} was tuned for another definition of {sc!r} (fingerprint {data['fingerprint']}, "
                             f"this suite's {by_name[sc].fingerprint})")
        if by_name[sc].defining() != defining_fields(scenario):
            raise ValueError(f"--tuned {path} was tuned in a different {sc!r} scenario than this suite's (its parameters differ)")
        if name in out.get(sc, {}):
            if path in packaged or out[sc][name][0] not in packaged:
                raise ValueError(f"--tuned: {out[sc][name][0]} and {path} both tune {name} in {sc}")
            # the user's file replaces the suite's own
        per_delay = tuple((float(e["delay_s"]), dict(e["options"])) for e in data["delays"])
        missing = [d for d in suite.delays_s if not any(abs(td - d) < 1e-6 for td, _ in per_delay)]
        if missing and path in packaged:
            continue  # a run at other delays than the suite's own: the entry runs with its defaults there
        if missing:
            raise ValueError(f"--tuned {path}: {name} was not tuned at D = {missing[0]:g} s (tuned: {', '.join(f'{td:g}' for td, _ in per_delay)})")
        out.setdefault(sc, {})[name] = (path, per_delay)
    return out


def bench_configs(
    suite: BenchSuite, tuned_paths: Sequence[str] = (), plugins: Sequence[str] = (), use_packaged: bool = True,
) -> dict[str, tuple[SweepConfig, dict[str, str]]]:
    """Per scenario: its sweep configuration and each controller's options source
    (``use_packaged``: with the suite's own tuned files, :func:`packaged_tuned`)."""
    packaged = packaged_tuned(suite) if use_packaged else []
    tuned = _tuned_by_scenario(tuned_paths, suite, packaged)
    out = {}
    for spec in suite.scenarios:
        name = as_scenario(spec).name
        per = tuned.get(name, {})
        config = SweepConfig(
            controllers=suite.controllers,
            delays=suite.delays_s,
            inertia_scales=((1.0, 1.0, 1.0),),
            delay_mismatch=(1.0,),
            initial="random",
            n_initial=suite.n_initial,
            seed=suite.seed,
            horizon=suite.horizon_s,
            plugins=tuple(plugins),
            scenarios=(spec,),
            tuned=tuple((c, d) for c, (_, d) in per.items()),
        )
        sources = {c: ("defaults" if c not in per else f"tuned: {suite.tuned_dir}/{Path(per[c][0]).name} (the suite's)"
                       if per[c][0] in packaged else f"tuned: {per[c][0]}") for c in suite.controllers}
        out[name] = (config, sources)
    return out


def run_bench(
    suite: BenchSuite,
    out_dir: str | os.PathLike[str],
    *,
    tuned_paths: Sequence[str] = (),
    plugins: Sequence[str] = (),
    jobs: int | None = 1,
    resume: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
    start_method: str = "fork",
    force: bool = False,
    notify: Callable[[str], None] | None = None,
    executor: str = "local",
    ray_address: str | None = None,
    use_packaged: bool = True,
) -> ScoreCard:
    """Run ``suite`` into ``out_dir`` (``bench.json`` and one sweep directory per scenario).

    ``progress(scenario, done_steps, total_steps)`` follows each scenario's sweep. Refuses
    (``SweepRefused``, nothing written) a directory holding another bench or a score card
    unless ``resume`` and the same suite, or ``force`` (which replaces it). One run owns
    ``out_dir`` at a time. ``executor`` (``"local"`` or ``"ray"``, with ``ray_address``)
    runs every scenario's sweep as :func:`~quadattitude.harness.sweep.sweep_into` says, Ray
    through one connection for the whole run. ``use_packaged``: the suite's own tuned files
    (False: every entry without a ``--tuned`` file runs with its defaults).
    """
    out = Path(out_dir)
    check_output(out, resume, force, "bench run")
    with OutputLock(out):
        return bench_in_held(suite, out, tuned_paths=tuned_paths, plugins=plugins, jobs=jobs, resume=resume, progress=progress,
                             start_method=start_method, force=force, notify=notify, executor=executor, ray_address=ray_address,
                             use_packaged=use_packaged)


def bench_in_held(
    suite: BenchSuite,
    out: Path,
    *,
    tuned_paths: Sequence[str] = (),
    plugins: Sequence[str] = (),
    jobs: int | None = 1,
    resume: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
    start_method: str = "fork",
    force: bool = False,
    notify: Callable[[str], None] | None = None,
    executor: str = "local",
    ray_address: str | None = None,
    use_packaged: bool = True,
) -> ScoreCard:
    """:func:`run_bench` for a caller that checked the directory (:func:`~quadattitude.harness.sweep.check_output`)
    and holds ``out``'s :class:`~quadattitude.harness.lock.OutputLock` (the ``bench`` command,
    until the card's files are written)."""
    for module in plugins:
        load_plugin(module)  # the suite may name a plugin's controllers
    suite.validate()
    configs = bench_configs(suite, tuned_paths, plugins, use_packaged)
    for config, _ in configs.values():
        config.prepare()
    with contextlib.ExitStack() as locks:
        # every scenario's sweep stays ours until the card is scored
        if executor == "ray":
            from ..runner.ray import ray_session

            locks.enter_context(ray_session(ray_address, jobs, plugins))
        elif ray_address is not None:
            raise ValueError("--ray-address is for --executor ray")
        where = (executor, None if executor == "ray" else ray_address)
        return _run_locked(suite, out, configs, tuned_paths, plugins, jobs, resume, progress, start_method, force, notify, locks, where,
                           use_packaged)


def _run_locked(
    suite: BenchSuite, out: Path, configs: dict[str, tuple[SweepConfig, dict[str, str]]], tuned_paths: Sequence[str],
    plugins: Sequence[str], jobs: int | None, resume: bool, progress: Callable[[str, int, int], None] | None, start_method: str,
    force: bool, notify: Callable[[str], None] | None, locks: contextlib.ExitStack, where: tuple[str, str | None] = ("local", None),
    use_packaged: bool = True,
) -> ScoreCard:
    record = json.loads(json.dumps({"suite": suite.as_dict(), "tuned": list(tuned_paths), "plugins": list(plugins),
                                    "suite_tuned": use_packaged}))
    marker = out / "bench.json"
    if resume:
        if not marker.is_file():
            raise SweepRefused(f"--resume: {marker} does not exist; nothing to resume")
        try:
            old = json.loads(marker.read_text())
        except (OSError, json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise SweepRefused(f"--resume: cannot read {marker}: {exc}") from None
        diff = _differences(old, record) if isinstance(old, dict) else ["not a bench record"]
        if diff:
            raise SweepRefused(f"--resume: {out} holds a different bench run: " + "; ".join(diff))
    else:
        held = [p.name for p in (marker, out / "scorecard.md", out / "scorecard.json", out / "scorecard.png") if p.exists()]
        held += [n for n in configs if (out / n).exists()]
        if held and not force:
            raise SweepRefused(f"--out {out} already holds a bench run ({', '.join(held)}); use --resume to finish it, --force to replace it, or another --out")
        _validate.writable_dir(out, "--out")
        for stale in ("scorecard.md", "scorecard.json", "scorecard.png"):  # --force: no old card beside the new run
            (out / stale).unlink(missing_ok=True)
        tmp = marker.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(record, indent=2) + "\n")
        os.replace(tmp, marker)
    rows: list[dict[str, str]] = []
    options: dict[tuple[str, str, float], tuple[Mapping[str, Any], str]] = {}
    # every scenario's directory is ours before the first episode runs: a sweep started in
    # one meanwhile is refused, not the bench run halfway through
    existed = {name: (out / name).exists() for name in configs}
    for name in configs:
        locks.enter_context(OutputLock(out / name))
    for name, (config, sources) in configs.items():
        sub = out / name
        tick = None if progress is None else (lambda d, t, _n=name: progress(_n, d, t))
        # validated above, its directory locked: the sweep runs in it without checking or locking again
        csv_path = sweep_in_held(config, sub, jobs=jobs, resume=resume and existed[name], progress=tick, start_method=start_method,
                                 force=force, notify=notify, executor=where[0], ray_address=where[1])
        part = sorted(read_results(csv_path), key=lambda r: int(r["episode"]))
        rows.extend(part)
        for c in suite.controllers:
            for d in {float(r["delay"]) for r in part}:
                opts = config.tuned_for(c, d) or config.options_for(c)
                options[(c, name, round(d, 9))] = (opts, sources[c])
    from ..sim.ceiling import ceiling

    from ..plant.limits import ActuatorLimits

    scenarios = {name: config.scenarios_by_name()[name] for name, (config, _) in configs.items()}
    ceilings = {name: {d: ceiling(w, d, horizon_s=suite.horizon_s).as_dict() for d in suite.delays_s} for name, w in scenarios.items()}
    authority = {name: ActuatorLimits.of(w.plant_params()).max_torque_norm_Nm for name, w in scenarios.items()}
    ranked = [name for name, w in scenarios.items() if suite.ranked(w)]
    return score_card(rows, suite.as_dict(), options=options, versions=_versions(), ceilings=ceilings, ranked=ranked, authority=authority)

"""Tuned files (``tuned.json``, format ``quadattitude-tuned/1``): reading one, refusing a damaged
one or one tuned for another scenario, and the options it gives a controller at a delay.

``quadattitude tune`` and ``tune-suite`` write them (:class:`~quadattitude.harness.tune.TuneResult`);
``sweep --tuned``, ``episode --tuned`` and ``bench`` read them here. A file is data: nothing in
it is executed, its options are checked against the controller's declared ones before any
episode runs, and its scenario is matched by the fields that define it (the fingerprint).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from ..controllers import controller_spec
from ..plant import Scenario

__all__ = ["TUNED_FORMAT", "load_tuned", "check_tuned_scenario", "tuned_options"]

#: Identifies the file format of tuned.json.
TUNED_FORMAT: str = "quadattitude-tuned/1"


def load_tuned(path: str) -> dict[str, Any]:
    """Read a tuned.json (``ValueError`` naming the file when it is not one)."""
    try:
        with open(path) as fh:
            data = json.load(fh)
    except OSError as exc:
        raise ValueError(f"--tuned {path}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"--tuned {path} is not JSON: {exc}") from None
    except RecursionError:
        raise ValueError(f"--tuned {path}: nested too deep to be a tuned file") from None
    if not isinstance(data, dict) or data.get("format") != TUNED_FORMAT:
        raise ValueError(f"--tuned {path} is not a tuned.json written by quadattitude tune (format {TUNED_FORMAT})")
    problem = _layout_problem(data)
    if problem:
        raise ValueError(f"--tuned {path} is damaged: {problem}")
    _check_tuned_options(data, path)
    return data


def _check_tuned_options(data: Mapping[str, Any], path: str) -> None:
    """Refuse, before anything runs or is written, a tuned option its (registered) controller
    does not declare or whose value it refuses; an unregistered controller is left to the
    run, which names it."""
    try:
        spec = controller_spec(data["controller"])
    except ValueError:
        return
    for entry in data["delays"]:
        for key, value in entry["options"].items():
            if not spec.has_option(key):
                if spec.accepts_any:
                    continue
                raise ValueError(f"--tuned {path}: D = {float(entry['delay_s']):g} s sets {key!r}, which controller "
                                 f"{spec.name!r} does not have (its options: {', '.join(o.name for o in spec.options) or 'none'})")
            try:
                spec.option(key).parse(value, spec.name)
            except ValueError as exc:
                raise ValueError(f"--tuned {path}: D = {float(entry['delay_s']):g} s: {exc}") from None


def _layout_problem(data: Mapping[str, Any]) -> str | None:
    """What is missing or malformed in a tuned.json's data, or None."""
    if not isinstance(data.get("controller"), str):
        return "no 'controller' name"
    if not isinstance(data.get("scenario"), dict) or not isinstance(data["scenario"].get("name"), str):
        return "no 'scenario' record with a 'name'"
    if "fingerprint" in data:
        from ..plant.scenario import defining_fields, fingerprint_of

        if data["fingerprint"] != fingerprint_of(defining_fields(data["scenario"])):
            return f"its fingerprint {data['fingerprint']!r} is not that of its own scenario record (edited by hand?)"
    delays = data.get("delays")
    if not isinstance(delays, list) or not delays:
        return "no 'delays' list"
    for i, entry in enumerate(delays):
        if not isinstance(entry, dict):
            return f"delays[{i}] is not a record"
        d = entry.get("delay_s")
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d):
            return f"delays[{i}] has no numeric 'delay_s'"
        if not isinstance(entry.get("options"), dict):
            return f"delays[{i}] has no 'options' record"
        if "delay_model" in entry["options"]:
            return f"delays[{i}] sets delay_model, which the run defines (D_hat per episode: --delay-mismatch, bench's D_hat = D)"
        if any(abs(float(e["delay_s"]) - d) < 1e-6 for e in delays[:i]):
            return f"delays[{i}] repeats D = {d:g} s"
    return None


def check_tuned_scenario(data: Mapping[str, Any], path: str, scenario: Scenario) -> None:
    """Refuse (one-line ValueError) a tuned.json tuned for another scenario than ``scenario``: its
    options are that scenario's, and a row must not claim them for this one."""
    from ..plant.scenario import defining_fields

    tuned = defining_fields(data["scenario"])
    here = scenario.defining()
    if tuned == here:
        return
    name = tuned.get("name")
    if name != scenario.name:
        raise ValueError(f"--tuned {path} was tuned in scenario {name!r}, not this run's {scenario.name!r}")
    if "fingerprint" in data:
        raise ValueError(f"--tuned {path} was tuned for another definition of {name!r} (fingerprint {data['fingerprint']}, "
                         f"this run's {scenario.fingerprint})")
    differ = sorted(k for k in set(tuned) | set(here) if tuned.get(k) != here.get(k))
    raise ValueError(f"--tuned {path} was tuned in another {name!r} scenario than this run's (it differs in {', '.join(differ)})")


def tuned_options(data: Mapping[str, Any], delay_s: float) -> dict[str, Any]:
    """The options a tuned.json gives its controller at ``delay_s``."""
    for entry in data["delays"]:
        if abs(float(entry["delay_s"]) - delay_s) < 1e-6:
            return dict(entry["options"])
    tuned = ", ".join(f"{float(e['delay_s']):g}" for e in data["delays"])
    raise ValueError(f"--tuned: delay {delay_s:g} s was not tuned for {data['controller']} (tuned delays: {tuned})")

"""``quadattitude scenarios``: the named scenarios, their parameters, success bands and sources."""

from __future__ import annotations

import argparse
import json
from typing import Any


__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("scenarios", help="list the named scenarios with their parameters")
    p.add_argument("files", nargs="*", metavar="FILE.toml", help="also show these scenario files (fields over a named base)")
    p.add_argument("--json", action="store_true", help="print every scenario's full parameters as JSON")
    p.add_argument("--ceiling", action="store_true",
                   help="also compute each scenario's perfect-knowledge ceiling at the standard delays (seconds per noisy scenario)")
    return p


def run(a: argparse.Namespace) -> int:
    from ..plant.scenario import SCENARIOS, scenario

    scenarios = list(SCENARIOS.values()) + [scenario(f) for f in a.files]
    ceilings: dict[str, list] = {}
    if a.ceiling:
        from ..sim.ceiling import ceilings as compute
        from ..model import STANDARD_DELAYS

        ceilings = {w.name: compute(w, STANDARD_DELAYS) for w in scenarios}
    if a.json:
        print(json.dumps([{**w.as_dict(), **({"ceiling": [c.as_dict() for c in ceilings[w.name]]} if ceilings else {})} for w in scenarios], indent=1))
        return 0
    for w in scenarios:
        print(f"{w.name}: {w.description}")
        for key, value in w.as_dict().items():
            if key in ("name", "description", "sources", "band_reason"):
                continue
            print(f"    {key:22s} {value}")
        print(f"    success band: {w.band_text} ({w.band_reason})")
        for src in w.sources:
            print(f"    source: {src}")
        if ceilings:
            print("    ceiling (perfect knowledge): " + ", ".join(f"D = {c.delay_s:g} s: {c.text}" for c in ceilings[w.name]))
    return 0

"""A sweep directory: its configuration record, the durable results CSV, and resume.

``config.json`` records the configuration and the versions; ``results.csv`` gets one row
per finished episode, appended, flushed and fsync'd batch by batch (:class:`ResultsCsv`).
``prepare_output`` refuses a directory holding another sweep and, for ``--resume``, a
different configuration, naming what differs; :func:`read_results` drops a row cut short
by a kill.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any, TextIO

import mujoco
import numpy as np

from .. import _validate

__all__ = ["CSV_COLUMNS", "SweepRefused", "ResultsCsv", "read_results", "prepare_output", "config_record"]

CSV_COLUMNS: tuple[str, ...] = (
    "episode", "controller", "delay", "delay_model", "inertia_scale",
    "inertia_scale_x", "inertia_scale_y", "inertia_scale_z", "initial",
    "converged", "settling_time", "final_angle_deg", "final_rate", "max_angle_deg",
    "peak_torque", "effort", "diverged", "end_time", "wall_s",
    "scenario", "success_angle_deg", "success_rate", "rms_angle_deg", "saturation_fraction", "reason",
)


class SweepRefused(ValueError):
    """The output directory cannot take this sweep (exists, differs, unwritable)."""


def _versions() -> dict[str, str]:
    from .. import __version__

    return {"quadattitude": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__}


def config_record(config: Any) -> dict[str, Any]:
    """What ``config.json`` holds: the configuration (``config.as_dict()``) and the versions."""
    return {"config": config.as_dict(), "versions": _versions()}


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out.extend(_differences(a, b, f"{prefix}{key}."))
        elif a != b:
            out.append(f"{prefix}{key}: {json.dumps(a)} there, {json.dumps(b)} now")
    return out


def read_results(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """Rows of a results.csv; a last line cut short by a kill is ignored."""
    text = Path(path).read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(text.splitlines()))
    return [r for r in rows if None not in r and all(v is not None for v in r.values())]


def prepare_output(config: Any, out_dir: Path, resume: bool) -> set[int]:
    """Check and set up ``out_dir``; return the episode ids already done (for --resume).

    Refuses (``SweepRefused``) before writing anything when the directory holds another
    sweep or a different configuration, or cannot be written.
    """
    record = config_record(config)
    cfg_path, csv_path = out_dir / "config.json", out_dir / "results.csv"
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepRefused(f"--out {out_dir} exists and is not a directory")
    done: set[int] = set()
    if resume:
        if not cfg_path.is_file():
            raise SweepRefused(f"--resume: {cfg_path} does not exist; nothing to resume")
        try:
            old = json.loads(cfg_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SweepRefused(f"--resume: cannot read {cfg_path}: {exc}") from None
        diff = _differences(old, record)
        if diff:
            raise SweepRefused(f"--resume: {out_dir} was made with a different configuration: " + "; ".join(diff))
        if csv_path.is_file():
            rows = read_results(csv_path)
            done = {int(r["episode"]) for r in rows}
            # drop a partial last line left by a kill, so appends start on a fresh line
            with open(csv_path, "r+") as fh:
                text = fh.read()
                if text and not text.endswith("\n"):
                    fh.truncate(text.rfind("\n") + 1)
        return done
    if csv_path.exists() or cfg_path.exists():
        raise SweepRefused(f"--out {out_dir} already holds a sweep; use --resume to finish it or choose another --out")
    try:
        _validate.writable_dir(out_dir, "--out")
    except ValueError as exc:
        raise SweepRefused(str(exc)) from None
    tmp = cfg_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    os.replace(tmp, cfg_path)
    return done




class ResultsCsv:
    """``results.csv`` opened for appending: a header on a new file, durable batches of rows."""

    def __init__(self, path: Path) -> None:
        new_file = not path.exists() or path.stat().st_size == 0
        self._fh: TextIO = open(path, "a", newline="")
        self._writer = csv.DictWriter(self._fh, fieldnames=CSV_COLUMNS, lineterminator="\n")
        if new_file:
            self._writer.writeheader()
            self._sync()

    def append(self, rows: list[dict[str, str]]) -> None:
        """Write ``rows``, flush and fsync: after this returns they survive a kill."""
        self._writer.writerows(rows)
        self._sync()

    def _sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> ResultsCsv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""A sweep directory: its configuration record, the durable results CSV, and resume.

``config.json`` records the configuration and the versions; ``results.csv`` gets one row
per finished episode, appended, flushed and fsync'd batch by batch (:class:`ResultsCsv`).
``prepare_output`` refuses a directory holding another sweep (or a user's files of the
same names, unless forced) and, for ``--resume``, a different configuration, naming what
differs; on resume it sets damaged lines aside in ``results.damaged.txt`` (file, line and
reason first) and rebuilds a missing config.json. :class:`~quadattitude.harness.lock.OutputLock`
gives one run at a time a directory. :func:`read_results` drops a row cut short by a kill.
"""

from __future__ import annotations

import csv
import json
import os
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TextIO

import mujoco
import numpy as np

from .. import _validate
from .lock import OutputLock, SweepRefused

__all__ = [
    "CSV_COLUMNS", "SweepRefused", "ResultsCsv", "read_results", "iter_results", "scan_results", "set_aside_damage",
    "prepare_output", "config_record", "OutputLock", "SWEEP_FILES", "DAMAGED_NAME",
]

#: The columns of a sweep's ``results.csv``, in order (its header): one row per finished episode.
CSV_COLUMNS: tuple[str, ...] = (
    "episode", "controller", "delay", "delay_model", "inertia_scale",
    "inertia_scale_x", "inertia_scale_y", "inertia_scale_z", "initial",
    "converged", "settling_time", "final_angle_deg", "final_rate", "max_angle_deg",
    "peak_torque", "effort", "diverged", "end_time", "wall_s",
    "scenario", "success_angle_deg", "success_rate", "rms_angle_deg", "saturation_fraction", "reason",
    "success_dwell_s", "time_in_band", "rms_final_angle_deg", "rms_final_rate", "noise_seed",
)


def _versions() -> dict[str, str]:
    from .._version import __version__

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
    """Rows of a results.csv; a last line cut short by a kill is ignored, and so is any
    line that is not a whole row (``scan_results`` says which and why)."""
    rows, _ = scan_results(Path(path))
    return rows


def iter_results(path: str | os.PathLike[str]) -> Iterator[dict[str, str]]:
    """The rows of a results.csv one at a time, read line by line (memory stays flat
    however many there are); skips what :func:`read_results` skips."""
    for kind, item in _scan(Path(path), None):
        if kind == "row":
            yield item  # type: ignore[misc]


#: Where ``--resume`` sets aside the damaged lines of ``results.csv``.
DAMAGED_NAME = "results.damaged.txt"
#: Files a sweep writes into ``--out``; a fresh sweep refuses a directory holding any of
#: them unless forced.
SWEEP_FILES: tuple[str, ...] = ("config.json", "results.csv", "summary.md", "heatmap_settling.png")

_BOOL_COLUMNS = ("converged", "diverged")
_FLOAT_COLUMNS = ("delay", "settling_time", "final_angle_deg", "final_rate", "max_angle_deg", "peak_torque", "effort", "end_time", "wall_s",
                  "time_in_band", "rms_final_angle_deg", "rms_final_rate")


def scan_results(
    path: Path, check: Callable[[dict[str, str]], str | None] | None = None,
) -> tuple[list[dict[str, str]], list[tuple[int, str, str]]]:
    """Read ``path`` line by line: ``(rows, damaged)``, damaged = ``[(line number, why, text)]``.

    A line is damaged when it is not valid UTF-8, does not have the header's columns, has
    a non-integer or repeated episode id, a non-boolean or non-numeric field, or when
    ``check(row)`` returns a reason (the row does not belong to this sweep). A last line
    without its newline (a write cut short by a kill) is dropped and not reported.
    """
    rows: list[dict[str, str]] = []
    damaged: list[tuple[int, str, str]] = []
    for kind, item in _scan(path, check):
        (rows if kind == "row" else damaged).append(item)  # type: ignore[arg-type]
    return rows, damaged


def _scan(path: Path, check: Callable[[dict[str, str]], str | None] | None) -> Iterator[tuple[str, Any]]:
    seen: set[int] = set()
    with open(path, "rb") as fh:
        for number, raw in enumerate(fh, 1):
            if not raw.endswith(b"\n"):
                return  # a write cut short by a kill: only ever the last line
            raw = raw[:-1]
            if number == 1:
                try:
                    header = next(csv.reader([raw.decode("utf-8")]))
                except (UnicodeDecodeError, csv.Error, StopIteration):
                    header = []
                if tuple(header) != CSV_COLUMNS:
                    # a damaged header is set aside; the lines after it are read with the known columns
                    yield "damaged", (1, "not the results.csv header", raw.decode("utf-8", "replace"))
                continue
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                yield "damaged", (number, f"not UTF-8 ({exc.reason} at byte {exc.start})", raw.decode("utf-8", "replace"))
                continue
            try:
                fields = next(csv.reader([text]))
            except (csv.Error, StopIteration):
                fields = []
            if len(fields) != len(CSV_COLUMNS):
                yield "damaged", (number, f"{len(fields)} fields, not {len(CSV_COLUMNS)}", text)
                continue
            row = dict(zip(CSV_COLUMNS, fields))
            why = _row_problem(row, seen) or (check(row) if check else None)
            if why:
                yield "damaged", (number, why, text)
                continue
            seen.add(int(row["episode"]))
            yield "row", row


def _row_problem(row: dict[str, str], seen: set[int]) -> str | None:
    try:
        i = int(row["episode"])
    except ValueError:
        return f"episode id {_validate.show(row['episode'])} is not an integer"
    if i in seen:
        return f"episode {i} appears twice"
    for col in _BOOL_COLUMNS:
        if row[col] not in ("true", "false"):
            return f"{col} = {_validate.show(row[col])} is not true/false"
    for col in _FLOAT_COLUMNS:
        if row[col] == "" and col == "settling_time":
            continue
        try:
            float(row[col])
        except ValueError:
            return f"{col} = {_validate.show(row[col])} is not a number"
    return None


def set_aside_damage(
    csv_path: Path, damaged: list[tuple[int, str, str]], check: Callable[[dict[str, str]], str | None] | None = None,
) -> Path:
    """Append the damaged lines to ``results.damaged.txt`` (file, line number and reason
    first), then rewrite ``results.csv`` with its good rows only (streamed, atomically);
    return the side file."""
    side = csv_path.with_name(DAMAGED_NAME)
    with open(side, "a") as fh:
        for number, why, text in damaged:
            fh.write(f"# {csv_path.name} line {number}: {why}\n{text}\n")
        fh.flush()
        os.fsync(fh.fileno())
    tmp = csv_path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, lineterminator="\n")
        writer.writeheader()
        for kind, item in _scan(csv_path, check):
            if kind == "row":
                writer.writerow(item)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, csv_path)
    return side


def _drop_partial_last_line(csv_path: Path) -> None:
    """Cut a last line left without its newline by a kill, so appends start on a fresh line."""
    with open(csv_path, "r+b") as fh:
        size = fh.seek(0, os.SEEK_END)
        if size == 0:
            return
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return
        pos = size
        while pos > 0:
            step = min(4096, pos)
            fh.seek(pos - step)
            chunk = fh.read(step)
            nl = chunk.rfind(b"\n")
            if nl >= 0:
                fh.truncate(pos - step + nl + 1)
                return
            pos -= step
        fh.truncate(0)


def prepare_output(
    config: Any, out_dir: Path, resume: bool, *, force: bool = False,
    check: Callable[[dict[str, str]], str | None] | None = None, notify: Callable[[str], None] | None = None,
) -> set[int]:
    """Check and set up ``out_dir``; return the episode ids already done (for --resume).

    Refuses (``SweepRefused``) before writing anything when the directory holds another
    sweep (or any file a sweep writes, unless ``force``), a different configuration, or
    cannot be written. On resume, damaged lines of results.csv (``scan_results`` with
    ``check``) are set aside in ``results.damaged.txt`` and their episodes run again;
    a missing or unreadable config.json is rebuilt from ``config`` (the rows are checked
    against it). ``notify(message)`` reports what resume repaired.
    """
    record = config_record(config)
    cfg_path, csv_path = out_dir / "config.json", out_dir / "results.csv"
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepRefused(f"--out {out_dir} exists and is not a directory")
    tell = notify or (lambda message: warnings.warn(message, stacklevel=3))
    done: set[int] = set()
    if resume:
        old = None
        if cfg_path.is_file():
            try:
                old = json.loads(cfg_path.read_text())
            except (OSError, json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
                aside = cfg_path.with_name("config.json.damaged")
                os.replace(cfg_path, aside)
                tell(f"--resume: {cfg_path} was unreadable ({' '.join(str(exc).split())[:80]}); moved to {aside.name} and rebuilt from this run's options")
        if old is not None:
            diff = _differences(old, record) if isinstance(old, dict) else ["not a config.json"]
            if diff:
                raise SweepRefused(f"--resume: {out_dir} was made with a different configuration: " + "; ".join(diff))
        elif not csv_path.exists():
            held = [name for name in SWEEP_FILES if (out_dir / name).exists()]
            if held and not force:
                raise SweepRefused(f"--resume: {out_dir} holds no sweep but {', '.join(held)}; use --force (without --resume) to overwrite, or choose another --out")
            tell(f"--resume: {out_dir} holds no sweep yet; starting it")
        else:
            tell(f"--resume: {cfg_path} is missing; rebuilt from this run's options, rows checked against them")
        if csv_path.is_file():
            damaged = []
            for kind, item in _scan(csv_path, check):  # streamed: only the ids are kept
                if kind == "row":
                    done.add(int(item["episode"]))
                else:
                    damaged.append(item)
            if damaged:
                side = set_aside_damage(csv_path, damaged, check)
                lines = ", ".join(str(n) for n, _, _ in damaged[:5]) + (", ..." if len(damaged) > 5 else "")
                tell(f"--resume: {csv_path} had {len(damaged)} damaged line(s) ({lines}: {damaged[0][1]}); set aside in {side.name}, their episodes run again")
            else:
                _drop_partial_last_line(csv_path)
        if old is None:
            _write_config(cfg_path, record)
        return done
    held = [name for name in SWEEP_FILES if (out_dir / name).exists()]
    if held and not force:
        if csv_path.exists() or cfg_path.exists():
            raise SweepRefused(f"--out {out_dir} already holds a sweep; use --resume to finish it, --force to replace it, or another --out")
        raise SweepRefused(f"--out {out_dir} already holds {', '.join(held)}; use --force to overwrite or choose another --out")
    try:
        _validate.writable_dir(out_dir, "--out")
    except ValueError as exc:
        raise SweepRefused(str(exc)) from None
    if force:
        for name in ("results.csv", DAMAGED_NAME):
            (out_dir / name).unlink(missing_ok=True)
    _write_config(cfg_path, record)
    return done


def _write_config(cfg_path: Path, record: dict[str, Any]) -> None:
    tmp = cfg_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    os.replace(tmp, cfg_path)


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

"""The evaluation log of a tune run (``evaluations.jsonl``), which makes a killed run resumable."""

from __future__ import annotations

import json
import os
from importlib import metadata
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["EvaluationLog"]


class EvaluationLog:
    """``evaluations.jsonl`` of a tune run: a header line with what the run is (controller,
    scenario, starts, seed, budget, robust spread, ...), then one line per evaluated candidate
    (delay, search vector, objective, settled count), appended and fsync'd generation by
    generation. :meth:`open` refuses a log of another run (``ValueError`` naming what differs).

    The header also records the optimiser's version (``"cma"``): a replay matches logged
    candidates by value, and another version of CMA-ES draws other candidates from the same
    seed after the first generation, so a log resumed under it would be replayed only up to
    there and the rest re-tuned beside its dead lines: the result would no longer be the
    uninterrupted run's. Such a log is refused like another run's."""

    def __init__(self, path: str | os.PathLike[str], header: Mapping[str, Any]) -> None:
        self.path = Path(path)
        self.header = json.loads(json.dumps({**dict(header), "cma": _cma_version()}))
        self._known: dict[tuple[float, tuple[float, ...]], tuple[float, int]] = {}
        self._fresh = False

    @classmethod
    def open(cls, path: str | os.PathLike[str], header: Mapping[str, Any], resume: bool) -> EvaluationLog:
        """A fresh log at ``path`` (``resume=False``: replaces it), or the one there to go on
        with (``resume=True``; a line cut short by a kill is dropped)."""
        log = cls(path, header)
        if not resume:
            log._fresh = True  # written with the first evaluations: a run refused before them leaves nothing
            return log
        try:
            lines = log.path.read_bytes().split(b"\n")
        except OSError as exc:
            raise ValueError(f"--resume: cannot read {log.path}: {exc.strerror or exc}") from None
        try:
            first = json.loads(lines[0])["header"]
        except (ValueError, KeyError, TypeError, IndexError, RecursionError):
            raise ValueError(f"--resume: {log.path} is not a tune evaluation log") from None
        if first != log.header:
            differ = sorted(k for k in set(first) | set(log.header) if first.get(k) != log.header.get(k))
            raise ValueError(f"--resume: {log.path} is the log of another tune run (it differs in {', '.join(differ)})")
        for raw in lines[1:-1]:  # the last piece has no newline: empty, or cut short by a kill
            try:
                e = json.loads(raw)
                log._known[(float(e["delay_s"]), tuple(float(v) for v in e["x"]))] = (float(e["objective"]), int(e["converged"]))
            except (ValueError, KeyError, TypeError, RecursionError):
                continue
        with open(log.path, "wb") as fh:  # drop a torn last line before appending
            fh.write(b"\n".join(lines[:-1]) + b"\n")
        return log

    def known(self) -> dict[tuple[float, tuple[float, ...]], tuple[float, int]]:
        return dict(self._known)

    def append(self, entries: Sequence[Mapping[str, Any]]) -> None:
        with open(self.path, "w" if self._fresh else "a") as fh:
            if self._fresh:
                fh.write(json.dumps({"header": self.header}) + "\n")
                self._fresh = False
            for e in entries:
                fh.write(json.dumps(dict(e)) + "\n")
            fh.flush()
            os.fsync(fh.fileno())


def _cma_version() -> str | None:
    """The installed CMA-ES package's version (``None`` without it: tuning refuses then)."""
    try:
        return metadata.version("cma")
    except metadata.PackageNotFoundError:
        return None

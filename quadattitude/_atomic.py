"""Files that appear whole or not at all: written under a temporary name, renamed on success.

A figure, a video, a tuned file or a score card interrupted (Ctrl-C, a kill, a full disk)
must not be left under its final name half-written, where it looks like a result.
:func:`atomic_target` yields a temporary path beside the target (hidden, same suffix, so
writers that pick their format from the suffix still do) and renames it over the target
only when the block finishes; on any exception it removes the temporary file and re-raises.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_target", "write_text_atomic"]


@contextlib.contextmanager
def atomic_target(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path to write ``path``'s content to; renamed to ``path`` on success."""
    final = Path(path)
    tmp = final.with_name(f".{final.stem}.{os.getpid()}.partial{final.suffix}")
    try:
        yield tmp
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (flushed to disk before the rename)."""
    with atomic_target(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

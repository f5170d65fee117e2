"""One run at a time in an output directory: :class:`OutputLock`, an OS lock on the directory."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

__all__ = ["OutputLock", "SweepRefused", "close_inherited_locks"]


class SweepRefused(ValueError):
    """The output directory cannot take this run (exists, differs, unwritable, in use)."""


class OutputLock:
    """Exclusive ownership of an output directory for one run: an OS lock (``flock``) on the
    directory itself, released when the run ends or its process dies (no lock file is left).

    Entering creates the directory if needed; a second run on the same directory is refused
    (``SweepRefused``) at once, from another process or this one: a run takes it once (the
    command around its run and reports; the library entry points otherwise). A directory this
    lock created is removed again when the run is refused before writing anything into it.
    """

    def __init__(self, path: Path, option: str = "--out") -> None:
        self.path = Path(path)
        self.option = option
        self._fd: int | None = None
        self.created = False

    def __enter__(self) -> OutputLock:
        if self.path.exists() and not self.path.is_dir():
            raise SweepRefused(f"{self.option} {self.path} exists and is not a directory")
        self.created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError as exc:
            raise SweepRefused(f"{self.option} {self.path} is not writable: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise SweepRefused(f"{self.option} {self.path} is in use by another quadattitude run; wait for it or choose another {self.option}") from None
        self._fd = fd
        _HELD_LOCKS.add(fd)
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if self._fd is not None:
            _HELD_LOCKS.discard(self._fd)
            os.close(self._fd)  # releases the lock
            self._fd = None
        if exc is not None and self.created:
            try:
                self.path.rmdir()  # only if still empty
            except OSError:
                pass


#: Lock descriptors this process holds; forked workers close their copies (which does not
#: release the parent's lock).
_HELD_LOCKS: set[int] = set()


def close_inherited_locks() -> None:
    """In a forked child: close the inherited lock descriptors (a forked worker must not
    keep a sweep's --out lock alive). Registered to run after every fork."""
    for fd in list(_HELD_LOCKS):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD_LOCKS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=close_inherited_locks)

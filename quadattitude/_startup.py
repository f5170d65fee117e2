"""Start-up and shut-down costs of a process that runs the package: the cyclic garbage collector.

Importing the package, building numba's target context and importing matplotlib create
about 2e5 long-lived container objects. CPython's cyclic collector is triggered by
allocations, and each full collection walks every tracked object, so while those objects
are being created it runs over an ever larger heap for nothing: none of them is garbage.
At interpreter exit its final collections walk them all once more. ``python
benchmarks/perf_sweep.py`` gives the fixed costs of a command: with :func:`freeze_for_exit`
the interpreter's start and exit take about 0.07 s, against 0.35-0.37 s without it; the
saving of the pauses is smaller and is not measured apart.

* :func:`gc_paused` pauses the collector while a block builds long-lived objects (the
  package's imports, a worker's kernel set-up, matplotlib), and restores it after; a
  collector the caller had disabled stays disabled. Nothing is collected late: reference
  counting frees non-cyclic garbage as always, and the next collection finds any cycles.
* :func:`freeze_for_exit` moves every live object out of the collector's reach
  (``gc.freeze``) just before a *program* exits: the ``quadattitude`` command calls it,
  library calls never do. Atexit handlers, buffered output and reference-counted clean-up
  run as usual; only the final walk over objects that are about to be freed anyway is saved.

Standard library only: the package's ``__init__`` uses it before importing anything else.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["freeze_for_exit", "gc_paused"]


@contextmanager
def gc_paused() -> Iterator[None]:
    """No cyclic garbage collection inside the block (imports and set-up that only build)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def freeze_for_exit() -> None:
    """Before a program's exit: spare the interpreter's final collections (``gc.freeze``)."""
    gc.freeze()

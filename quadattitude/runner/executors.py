"""Executors: where the batches of a study run. Writing, resuming and progress stay with the study.

The protocol is small. The runner hands a :class:`BatchJob` (a picklable callable that runs
one batch of episodes and returns its result, plus ``prepare()`` to run once per worker) to
:meth:`Executor.start` as early as it can (workers then warm up while a sweep prepares its
output directory), and iterates :meth:`Executor.run` over the batches, taking each batch's
result as it arrives, in any order.

* :class:`InProcess`: the batches one after another in this process (``--jobs 1``);
* :class:`ProcessPool`: a ``concurrent.futures`` process pool (``--jobs N``), start method
  ``fork`` (default on Linux) or ``spawn``/``forkserver``; the job (configuration, the
  controllers' specs and the ``--plugin`` modules) is sent to every worker, so controllers
  registered at run time, by a plugin or by an entry point all reach it.

* ``runner.ray.RayExecutor``: Ray tasks on a cluster (``--executor
  ray``, the extra ``quadattitude[ray]``), found by name in ``EXECUTORS``: this module
  does not import it.

A new executor is one class with ``workers``, ``start``, ``run`` and ``close``; ``run`` may
be called several times between ``start`` and ``close`` (a tune runs one call per CMA-ES
generation). A job's result is whatever it returns for a batch (the runner's: a
:class:`~quadattitude.runner.BatchDone`). A new executor kind is one entry of
``EXECUTORS``, ``"module:Class"`` with the constructor of ``runner.ray.RayExecutor``.
"""

from __future__ import annotations

import ctypes
import gc
import multiprocessing as mp
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

__all__ = ["BatchJob", "Executor", "InProcess", "ProcessPool", "make_executor", "executor_class", "available_cores", "START_METHODS",
           "EXECUTORS"]

#: Start methods a :class:`ProcessPool` accepts.
START_METHODS: tuple[str, ...] = ("fork", "spawn", "forkserver")


class BatchJob(Protocol):
    """A picklable unit of work: one batch of episodes in, its CSV rows out."""

    def prepare(self) -> None:
        """Run once in each worker before its first batch (imports, compiled kernels)."""
        ...

    def __call__(self, batch: Sequence[Any], tick: Callable[[int], None] | None) -> Any:
        """Run ``batch``; call ``tick(n)`` as n episode-steps advance; return its result (a sweep: its rows)."""
        ...


class Executor(Protocol):
    """Runs the batches of a :class:`BatchJob` and yields each batch's rows as it finishes."""

    #: How many batches it runs at once (the runner splits the work accordingly).
    workers: int

    def start(self, job: BatchJob) -> None:
        """Get ready to run ``job`` (start and warm up workers); may return before they are."""
        ...

    def run(
        self,
        batches: Sequence[Sequence[Any]],
        *,
        progress: Callable[[int], None] | None = None,
        idle: Callable[[], None] | None = None,
    ) -> Iterator[Any]:
        """Yield the rows of every batch, in completion order.

        ``progress(n)`` is called with the episode-steps advanced since its last call;
        ``idle()``, if given, is called once in this process while workers compute.
        """
        ...

    def close(self) -> None:
        """Stop workers; pending batches are cancelled."""
        ...


class InProcess:
    """Every batch in this process, one after another."""

    workers = 1

    def __init__(self) -> None:
        self._job: BatchJob | None = None

    def start(self, job: BatchJob) -> None:
        self._job = job
        job.prepare()

    def run(
        self,
        batches: Sequence[Sequence[Any]],
        *,
        progress: Callable[[int], None] | None = None,
        idle: Callable[[], None] | None = None,
    ) -> Iterator[Any]:
        assert self._job is not None, "start() first"
        for batch in batches:
            yield self._job(batch, progress)

    def close(self) -> None:
        self._job = None


_worker_job: Any = None
_worker_counter: Any = None


def _die_with_parent(parent_pid: int | None) -> None:
    """Make this worker exit when the process that started it dies, even by SIGKILL
    (Linux ``prctl(PR_SET_PDEATHSIG, SIGTERM)``); elsewhere the pool's own shutdown applies."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if parent_pid is not None and os.getppid() != parent_pid:  # the parent died before the line above ran
        os._exit(1)


def _init_worker(job: BatchJob, counter: Any, parent_pid: int | None = None) -> None:
    global _worker_job, _worker_counter
    _die_with_parent(parent_pid)  # with forkserver the parent is the server, which exits with us
    _worker_job, _worker_counter = job, counter
    job.prepare()


def _tick(steps: int) -> None:
    with _worker_counter.get_lock():
        _worker_counter.value += steps


def _run_in_worker(batch: Sequence[Any]) -> Any:
    return _worker_job(batch, _tick)


def _started() -> None:
    """The no-op :meth:`ProcessPool.start` submits so that the pool starts its workers."""


class ProcessPool:
    """Batches on a pool of ``workers`` processes; at most ``2 * workers`` batches in flight.

    Parameters
    ----------
    workers
        Number of processes (>= 1).
    start_method
        ``"fork"`` (Linux default: workers start in milliseconds and inherit the loaded
        kernels), ``"spawn"`` or ``"forkserver"`` (workers import the package afresh and get
        the job pickled: every controller must be importable by name).
    """

    def __init__(self, workers: int, start_method: str = "fork") -> None:
        if start_method not in START_METHODS:
            raise ValueError(f"--start-method must be one of {', '.join(START_METHODS)}, got {start_method!r}")
        self.workers = int(workers)
        self.start_method = start_method
        self._pool: ProcessPoolExecutor | None = None
        self._counter: Any = None

    def start(self, job: BatchJob) -> None:
        """Start the workers now; each loads the compiled kernels in its initializer, all in
        parallel, while the harness builds its episodes and prepares its output.

        ``concurrent.futures`` starts a pool's processes at its first submit, so this submits
        a no-op. Around that fork the parent's objects are frozen out of the cyclic collector
        (``gc.freeze``, then ``gc.unfreeze`` in the parent: CPython's recipe for fork): the
        workers' collections then never write to the pages they share with the parent, which
        would copy those pages into every worker (``benchmarks/perf_memory.py``).
        """
        ctx = mp.get_context(self.start_method)
        self._counter = ctx.Value("q", 0)
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers, mp_context=ctx, initializer=_init_worker,
            initargs=(job, self._counter, os.getpid() if self.start_method != "forkserver" else None),
        )
        gc.freeze()
        try:
            self._pool.submit(_started)  # with fork, every worker starts here
        finally:
            gc.unfreeze()

    def run(
        self,
        batches: Sequence[Sequence[Any]],
        *,
        progress: Callable[[int], None] | None = None,
        idle: Callable[[], None] | None = None,
    ) -> Iterator[Any]:
        assert self._pool is not None, "start() first"
        queue = list(batches)
        pending: set[Future[Any]] = set()
        reported = self._counter.value

        def fill() -> None:
            while queue and len(pending) < 2 * self.workers:
                pending.add(self._pool.submit(_run_in_worker, queue.pop(0)))  # type: ignore[union-attr]

        fill()
        if idle is not None:
            idle()  # with fork, the workers were started before: they inherit none of it
        while pending:
            ready, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for fut in ready:
                pending.discard(fut)
                yield fut.result()
            fill()
            if progress is not None:
                now = self._counter.value
                if now > reported:
                    progress(now - reported)
                    reported = now

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


#: Executors by name (the CLI's ``--executor``): ``local`` is this module's (:func:`make_executor`),
#: the others are ``"module:Class"``, imported only when asked for.
EXECUTORS: dict[str, str | None] = {"local": None, "ray": "quadattitude.runner.ray:RayExecutor"}


def executor_class(kind: str) -> Any:
    """The class of a non-local executor kind (its module imported now)."""
    import importlib

    module, _, name = str(EXECUTORS[kind]).partition(":")
    return getattr(importlib.import_module(module), name)


def make_executor(
    jobs: int | None, n_batches_max: int, start_method: str = "fork", kind: str = "local", ray_address: str | None = None,
) -> Executor:
    """The executor for ``--executor kind``, never with more workers than ``n_batches_max``.

    ``"local"``: :class:`InProcess` for one job (or one batch), else a :class:`ProcessPool`
    of at most ``jobs`` workers and at most ``available_cores()`` (the episodes are
    CPU-bound; more processes only add start-up and switching, and the rows do not depend on
    the count). Any other kind (``"ray"``: ``runner.ray.RayExecutor``) is
    its class from ``EXECUTORS``, at ``ray_address`` with ``jobs`` workers (default: the
    cluster's CPUs).
    """
    if kind not in EXECUTORS:
        raise ValueError(f"--executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
    if EXECUTORS[kind] is not None:
        return executor_class(kind)(ray_address, workers=jobs, max_workers=int(n_batches_max))  # type: ignore[no-any-return]
    if ray_address is not None:
        raise ValueError("--ray-address is for --executor ray")
    workers = min(int(jobs or available_cores()), int(n_batches_max), available_cores())
    if workers <= 1:
        return InProcess()
    return ProcessPool(workers, start_method)

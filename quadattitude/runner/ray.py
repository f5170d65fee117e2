"""The Ray executor: the batches of a sweep, a bench, a tune or a margin map as Ray tasks.

Install with ``pip install "quadattitude[ray]"``. Each Ray task runs one batch through the
same batched simulator as the local executors (:class:`~quadattitude.runner.BatchJob`);
the driver keeps everything else: the durable fsync'd CSV, ``--resume`` and the progress bar.
At most ``workers`` tasks are in flight (``--jobs N``: N at once; default: the cluster's
CPUs) and results are taken as tasks finish, so the driver's memory does not grow with
the grid. A task whose worker process dies (killed, out
of memory, its node lost) is re-run by Ray (``max_retries``); its rows reach the driver once,
when it succeeds, so no row is lost or doubled. A head lost mid-run (its GCS refusing
connections for :data:`HEAD_LOST_AFTER_S`) ends the run with an ``OSError`` naming the head
and ``--resume`` (the command: one line, exit 2) instead of Ray's 60 s wait and exit 1; Ray's
own C++ core worker may log a line of its own before it. Rows do not depend on the executor: every
episode's random streams come from ``episode_seed(seed, index of its initial condition)``.

Where it connects (``address``, the CLI's ``--ray-address``):

* ``None`` (default): the cluster named by ``RAY_ADDRESS`` or running on this machine
  (``address="auto"``), else a local instance with ``workers`` CPUs (default: this
  machine's cores), started for the run and shut down after it;
* ``"local"``: always a new local instance for the run;
* anything else (``"auto"``, ``"10.0.0.5:6379"``, ``"ray://head:10001"``): ``ray.init(address=...)``.

A process already connected (its own ``ray.init``, or :func:`ray_session`) keeps that
connection whatever the address.

Every node needs quadattitude importable in the environment its workers run in. The modules
of ``--plugin`` and of the controllers' factories (entry points included) that are not in a
``site-packages`` directory (a plugin on ``PYTHONPATH``, a ``pip install --target`` folder)
are shipped to the workers as Ray ``py_modules``; installed ones must be installed on every
node.
"""

from __future__ import annotations

import socket
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .ray_connect import RAY_INSTALL_HINT, _module_paths, check_reachable, connect, ray_session, require_ray

__all__ = ["RayExecutor", "connect", "ray_session", "require_ray", "check_reachable", "RAY_INSTALL_HINT"]

#: How often (s) a worker reports its progress to the driver at most.
_TICK_PERIOD_S = 0.25
#: How long (s) the head's GCS may refuse connections mid-run before the run ends with one
#: line (Ray itself waits ``gcs_rpc_server_reconnect_timeout_s``, 60 s, then kills the
#: driver with exit 1); and how often (s) the driver checks it.
HEAD_LOST_AFTER_S = 5.0
_HEAD_CHECK_PERIOD_S = 1.0


# -- in the worker -------------------------------------------------------------------------

#: Tokens of the jobs whose ``prepare()`` already ran in this worker process.
_prepared: set[str] = set()


class _Tick:
    """A worker's progress callback: adds up episode-steps and sends them to the driver's
    counter actor at most every ``_TICK_PERIOD_S`` (a fire-and-forget actor call)."""

    def __init__(self, counter: Any) -> None:
        self.counter = counter
        self.pending = 0
        self.last = time.monotonic()

    def __call__(self, steps: int) -> None:
        self.pending += int(steps)
        now = time.monotonic()
        if now - self.last >= _TICK_PERIOD_S:
            self.flush()
            self.last = now

    def flush(self) -> None:
        if self.pending and self.counter is not None:
            self.counter.add.remote(self.pending)
        self.pending = 0


def _ray_batch(token: str, job: Any, batch: Sequence[Any], counter: Any) -> Any:
    """The body of one Ray task: ``job.prepare()`` once per worker process, then the batch."""
    if token not in _prepared:
        job.prepare()
        _prepared.add(token)
    tick = _Tick(counter)
    try:
        return job(batch, tick)
    finally:
        tick.flush()


class _Counter:
    """The driver's progress counter (a Ray actor with no CPU of its own)."""

    def __init__(self) -> None:
        self.value = 0

    def add(self, n: int) -> None:
        self.value += n

    def read(self) -> int:
        return self.value


# -- in the driver -------------------------------------------------------------------------


def _plugins_of(job: Any) -> tuple[str, ...]:
    """The modules a job needs on its workers beyond quadattitude: its ``--plugin`` modules
    and the modules of its controllers' factories (an entry point's, a plugin's)."""
    config = getattr(job, "config", None)
    names = list(getattr(config, "plugins", None) or getattr(job, "plugins", ()) or ())
    for spec in getattr(job, "specs", ()) or ():
        module = getattr(getattr(spec, "factory", None), "__module__", None) or ""
        if module and module.split(".")[0] not in ("quadattitude", "__main__") and module not in names:
            names.append(module)
    return tuple(names)


class RayExecutor:
    """Batches as Ray tasks on a cluster (or a local Ray instance); see the module docstring.

    Parameters
    ----------
    address
        Where to connect (see the module docstring); ``None`` finds or starts one.
    workers
        Batches to run at once, which the runner splits the work into; default: the
        cluster's CPUs. A local instance started for the run gets this many CPUs.
    max_retries
        Times Ray re-runs a task whose worker process died (default 3, Ray's own); a batch
        still lost after them raises ``OSError`` (the rows so far are kept; ``--resume``).
    max_workers
        A cap on ``workers`` (the sweep passes its number of batches).
    """

    def __init__(self, address: str | None = None, workers: int | None = None, max_retries: int = 3, max_workers: int | None = None) -> None:
        self.ray = require_ray()
        self.address = address
        self._requested = None if workers is None else int(workers)
        self._cap = max_workers
        self.max_retries = int(max_retries)
        self._started_here = False
        self._job_ref: Any = None
        self._token = ""
        self._counter: Any = None
        self._remote: Any = None
        self._pending: list[Any] = []
        self._gcs: tuple[str, int] | None = None
        self._lost = False
        #: known once started: ``workers`` if given, else the cluster's CPUs (at most ``max_workers``)
        self.workers = self._requested or 1
        self.cluster_cpus = 0

    def start(self, job: Any) -> None:
        """Connect (shipping the job's plugins, see :func:`connect`), put the job in the
        object store once, and start the progress actor."""
        ray = self.ray
        if not ray.is_initialized():
            self._started_here = connect(self.address, self._requested, _module_paths(_plugins_of(job)))
        self.cluster_cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.workers = max(1, min(self._requested or self.cluster_cpus, self._cap or 1 << 30))
        self._token = uuid.uuid4().hex
        self._job_ref = ray.put(job)
        self._counter = ray.remote(num_cpus=0)(_Counter).remote()
        self._remote = ray.remote(_ray_batch).options(num_cpus=1, max_retries=self.max_retries, retry_exceptions=False)
        try:
            host, _, port = str(ray.get_runtime_context().gcs_address).rpartition(":")
            self._gcs = (host.strip("[]"), int(port))
        except (AttributeError, ValueError):  # Ray Client (ray://) has no GCS address of its own to watch
            self._gcs = None

    def _head_answers(self) -> bool:
        """Whether the head's GCS accepts a TCP connection (True when there is none to watch)."""
        if self._gcs is None:
            return True
        try:
            with socket.create_connection(self._gcs, timeout=_HEAD_CHECK_PERIOD_S):
                return True
        except OSError:
            return False

    def _check_head(self, state: dict[str, float | None], now_too: bool = False) -> None:
        """``OSError`` once the head has refused connections for :data:`HEAD_LOST_AFTER_S`;
        checked at most every :data:`_HEAD_CHECK_PERIOD_S` (``state`` keeps the times),
        or now (``now_too``)."""
        now = time.monotonic()
        if not now_too and now - float(state["checked"] or 0.0) < _HEAD_CHECK_PERIOD_S:
            return
        state["checked"] = now
        if self._head_answers():
            state["down_since"] = None
            return
        if state["down_since"] is None:
            state["down_since"] = now
        elif now - float(state["down_since"]) >= HEAD_LOST_AFTER_S:
            self._lost = True
            host, port = self._gcs or ("?", 0)
            raise OSError(f"the Ray head at {host}:{port} stopped answering ({HEAD_LOST_AFTER_S:g} s without its GCS); "
                          "the rows finished so far are kept: run again with --resume once the cluster is back")

    def run(
        self,
        batches: Sequence[Sequence[Any]],
        *,
        progress: Callable[[int], None] | None = None,
        idle: Callable[[], None] | None = None,
    ) -> Iterator[Any]:
        assert self._remote is not None, "start() first"
        ray = self.ray
        queue = list(reversed(batches))
        pending = self._pending = []
        reported = 0
        reading: Any = None

        def fill() -> None:
            while queue and len(pending) < self.workers:
                pending.append(self._remote.remote(self._token, self._job_ref, queue.pop(), self._counter))

        fill()
        if idle is not None:
            idle()
        base = ray.get(self._counter.read.remote())
        head: dict[str, float | None] = {"checked": time.monotonic(), "down_since": None}
        while pending:
            ready, _ = ray.wait(pending, num_returns=1, timeout=0.2)
            if not ready:
                self._check_head(head)
            for ref in ready:
                pending.remove(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError:
                    raise  # the batch itself raised: the error is the job's (a ValueError, say)
                except ray.exceptions.RayError as exc:
                    # infrastructure, after Ray's retries: the rows so far are in the CSV; --resume
                    raise OSError(f"Ray lost a batch after {self.max_retries} retries ({type(exc).__name__}); "
                                  "the rows finished so far are kept: run again with --resume") from exc
                yield result
            fill()
            if progress is not None:
                if reading is None:
                    reading = self._counter.read.remote()
                done, _ = ray.wait([reading], timeout=0)
                if done:
                    try:
                        now = ray.get(reading) - base
                    except ray.exceptions.RayError:  # the counter's node is gone: the head check says whether the run is
                        reading = None
                        self._check_head(head, now_too=True)
                        continue
                    reading = None
                    if now > reported:
                        progress(now - reported)
                        reported = now

    def close(self) -> None:
        """Cancel the tasks still pending, drop the progress actor, and shut down a Ray
        instance started for this run (a cluster it connected to keeps running)."""
        ray = self.ray
        if self._lost:  # nothing to cancel or kill on a cluster that is gone, and Ray would wait for it
            self._pending = []
            self._counter = self._remote = self._job_ref = None
            return
        for ref in self._pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001, S110 - already finished or gone
                pass
        self._pending = []
        if self._counter is not None:
            try:
                ray.kill(self._counter)
            except Exception:  # noqa: BLE001, S110 - the cluster is already gone
                pass
        self._counter = self._remote = self._job_ref = None
        if self._started_here:
            ray.shutdown()
            self._started_here = False

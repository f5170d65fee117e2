"""Connecting to Ray: the one-line checks of an address (something there must speak Ray's
gRPC), :func:`connect` and :func:`ray_session`, and the ``--plugin`` modules shipped as
``py_modules``. The executor itself is :class:`~quadattitude.runner.ray.RayExecutor`."""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import sys
from collections.abc import Iterator, Sequence
from typing import Any

__all__ = ["RAY_INSTALL_HINT", "require_ray", "check_reachable", "connect", "ray_session"]

#: The one line printed when Ray is asked for but not installed.
RAY_INSTALL_HINT = '--executor ray needs Ray: pip install "quadattitude[ray]"'


def require_ray() -> Any:
    """Import and return ``ray``; ``ValueError`` with the install line when it is missing."""
    try:
        import ray
    except ImportError:
        raise ValueError(RAY_INSTALL_HINT) from None
    return ray


def _module_paths(plugins: Sequence[str]) -> list[str]:
    """Paths of the imported ``--plugin`` modules that are not installed packages (on this
    process's path only), which Ray ships to the workers as ``py_modules``: a package's
    directory, or a module's .py file."""
    out = []
    for name in plugins:
        module = sys.modules.get(name.split(".")[0])
        path = getattr(module, "__file__", None)
        if module is None or path is None or "site-packages" in path or "dist-packages" in path:
            continue
        out.append(os.path.dirname(path) if hasattr(module, "__path__") else path)
    return out


#: HTTP/2's client connection preface (RFC 9113, section 3.4).
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"


def check_reachable(address: str, timeout_s: float = 10.0) -> None:
    """``ValueError`` naming ``address`` when nothing there completes a gRPC (HTTP/2)
    handshake within ``timeout_s``: nothing listening, or a server that is not Ray's (Ray
    itself would retry a wrong address for minutes, or hang on a plain HTTP server).
    ``auto`` is Ray's to resolve."""
    if address == "auto":
        return
    hostport = address.split("://", 1)[-1].rsplit("/", 1)[0]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--ray-address {address!r}: give auto, local, HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s) as sock:
            # Ray's GCS and Ray Client speak gRPC, i.e. HTTP/2: send the client preface and an
            # empty SETTINGS frame; an HTTP/2 server answers with a SETTINGS frame (type 4)
            sock.settimeout(timeout_s)
            sock.sendall(_H2_PREFACE + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00")
            head = b""
            while len(head) < 9:
                chunk = sock.recv(9 - len(head))
                if not chunk:
                    break
                head += chunk
    except TimeoutError:
        raise ValueError(f"--ray-address {address}: something accepts connections there but did not answer as Ray (gRPC) "
                         f"within {timeout_s:g} s; give the address of a Ray head") from None
    except OSError as exc:
        raise ValueError(f"--ray-address {address}: nothing answers there ({exc.strerror or exc}); "
                         "start the cluster (ray start --head) or give its address") from None
    if len(head) < 9 or head[3] != 0x04:
        raise ValueError(f"--ray-address {address}: what answers there is not Ray (no gRPC / HTTP/2 handshake); "
                         "give the address of a Ray head")


#: Run in a child process (its C++ client's retries and log lines stay there, and it can be
#: killed): the Ray handshake, the GCS's cluster id and one key-value read.
_GCS_PROBE = """
import sys
from ray._raylet import GcsClient
client = GcsClient(address=sys.argv[1])
client.cluster_id
client.internal_kv_get(b"quadattitude-probe", None, timeout=5)
print("ray")
"""


def _check_is_ray(address: str, timeout_s: float = 15.0) -> None:
    """``ValueError`` naming ``address`` unless a Ray GCS answers there (its cluster id and a
    key-value read) within ``timeout_s``: a gRPC server that is not Ray's passes the HTTP/2
    check, and Ray's own client then retries for minutes. A Ray Client address (``ray://``)
    is Ray Client's to check."""
    import subprocess

    if address == "auto" or "://" in address:
        return
    try:
        done = subprocess.run([sys.executable, "-c", _GCS_PROBE, address], capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise ValueError(f"--ray-address {address}: something answers there but not as a Ray head (no GCS reply within "
                         f"{timeout_s:g} s); give the address of a Ray head") from None
    if done.returncode == 0 and done.stdout.strip().endswith("ray"):
        return
    last = [line for line in done.stderr.strip().splitlines() if line.strip()]
    why = last[-1] if last else f"exit {done.returncode}"
    raise ValueError(f"--ray-address {address}: the Ray head refused this client: {why[:300]}")


def connect(address: str | None = None, cpus: int | None = None, py_modules: Sequence[str] = ()) -> bool:
    """Connect this process to Ray as the module docstring says; return True when it started
    a local instance (the caller shuts it down). Already connected: that connection is used.
    ``py_modules`` (paths) are shipped to every worker of the job (Ray's job-level runtime env)."""
    ray = require_ray()
    if ray.is_initialized():
        return False
    quiet: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
    if py_modules:
        quiet["runtime_env"] = {"py_modules": list(py_modules)}
    if address not in (None, "local"):
        check_reachable(address)
        _check_is_ray(address)
        ray.init(address=address, **quiet)
        return False
    if address is None:
        try:
            ray.init(address="auto", **quiet)
            return False
        except ConnectionError:
            pass
    from .executors import available_cores

    ray.init(num_cpus=cpus or available_cores(), include_dashboard=False, _node_ip_address="127.0.0.1", **quiet)
    return True


@contextlib.contextmanager
def ray_session(address: str | None = None, cpus: int | None = None, plugins: Sequence[str] = ()) -> Iterator[None]:
    """One Ray connection for several runs (a bench's scenario sweeps reuse it), shipping the
    ``plugins`` modules that are not installed; a local instance started here is shut down
    on exit."""
    started = connect(address, cpus, _module_paths(plugins))
    try:
        yield
    finally:
        if started:
            require_ray().shutdown()

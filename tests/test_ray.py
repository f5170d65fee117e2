"""The Ray executor: the same rows as the local executors, faults, plugins.

A real Ray cluster on loopback is started by the module fixture (``ray start --head``,
2 CPUs, no dashboard) and stopped after; every Ray driver is a CLI subprocess connecting to
it with ``--ray-address``, so this test process never imports Ray (and its gRPC threads
never meet the forked process pools of other tests). Skipped, with the reason, when the
``ray`` extra is not installed; the test of the missing extra runs everywhere.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadattitude.harness.store import read_results

from damper_plugin_wheel import DAMPER, build_damper_wheel  # tests/ is on pythonpath (pyproject): the damper and its wheel
from quadattitude.harness.sweep import SweepConfig, run_sweep

HAVE_RAY = shutil.which("ray") is not None and subprocess.run([sys.executable, "-c", "import ray"], capture_output=True).returncode == 0
needs_ray = pytest.mark.skipif(not HAVE_RAY, reason='Ray is not installed (pip install ".[ray]")')

#: Ray's single-node mode (as on macOS and Windows): every Ray process binds and talks on
#: 127.0.0.1; without it Ray swaps 127.0.0.1 for the machine's outward address.
LOOPBACK = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}

#: The small sweep of these tests: a random scenario (motor lag, IMU noise, a varying delay),
#: random starts, a predictor and Lee: 16 episodes of 2 s.
SMALL = ["--controllers", "lee,predictor", "--scenarios", "realistic", "--delays", "0.1,0.2", "--inertia-scales", "1",
         "--initial", "random:4", "--horizon", "2", "--seed", "3"]


def _config(**kw) -> SweepConfig:
    base = dict(controllers=("lee", "predictor"), scenarios=("realistic",), delays=(0.1, 0.2), inertia_scales=((1.0, 1.0, 1.0),),
                initial="random", n_initial=4, horizon=2.0, seed=3)
    base.update(kw)
    return SweepConfig(**base)


def _rows(path: Path) -> list[dict[str, str]]:
    """The rows of a results.csv by episode id, without the wall times (which differ)."""
    rows = sorted(read_results(path), key=lambda r: int(r["episode"]))
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _cli(*args: str, env: dict[str, str] | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ if env is None else env, **LOOPBACK)
    return subprocess.run([sys.executable, "-m", "quadattitude.cli", *args], capture_output=True, text=True, timeout=timeout, env=env)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """The address of a 2-CPU Ray head on 127.0.0.1, started here and stopped after."""
    if not HAVE_RAY:
        pytest.skip('Ray is not installed (pip install ".[ray]")')
    port = _free_port()
    temp = tmp_path_factory.mktemp("ray")
    # Ray >= 2.61 starts every cluster with token authentication: the head and every driver of
    # these tests (the CLI's subprocesses inherit the environment) share one token of ours
    import secrets

    previous = os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", **LOOPBACK)
    started = subprocess.run(
        ["ray", "start", "--head", "--num-cpus=2", "--include-dashboard=false", "--node-ip-address=127.0.0.1", f"--port={port}",
         f"--temp-dir={temp}", "--disable-usage-stats"],
        capture_output=True, text=True, timeout=120, env=env,
    )
    try:
        assert started.returncode == 0, started.stderr[-2000:]
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run(["ray", "stop", "--force"], capture_output=True, timeout=120, env=env)
        if previous is None:
            os.environ.pop("RAY_AUTH_TOKEN", None)
        else:
            os.environ["RAY_AUTH_TOKEN"] = previous


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small sweep run locally in this process, --jobs 1 and --jobs 2 (which agree)."""
    one = tmp_path_factory.mktemp("local1")
    two = tmp_path_factory.mktemp("local2")
    run_sweep(_config(), one / "s", jobs=1)
    run_sweep(_config(), two / "s", jobs=2)
    a, b = _rows(one / "s" / "results.csv"), _rows(two / "s" / "results.csv")
    assert a == b and len(a) == 16
    return a


@pytest.mark.slow
@needs_ray
def test_ray_sweep_gives_the_local_rows(cluster, reference, tmp_path):
    out = tmp_path / "ray"
    res = _cli("sweep", *SMALL, "--executor", "ray", "--ray-address", cluster, "--out", str(out))
    assert res.returncode == 0, res.stderr[-3000:]
    assert "with Ray" in res.stdout
    assert _rows(out / "results.csv") == reference
    # noise was on: the realistic scenario's IMU makes final rates differ from the paper's
    assert len({r["final_rate"] for r in reference}) == len(reference)


def _ray_tasks() -> list[int]:
    """PIDs of the Ray worker processes now running a batch (process title ray::_ray_batch)."""
    out = subprocess.run(["ps", "-ww", "-eo", "pid=,args="], capture_output=True, text=True).stdout
    return [int(line.split(None, 1)[0]) for line in out.splitlines() if "ray::_ray_batch" in line and "ps -eo" not in line]


@pytest.mark.slow
@needs_ray
def test_a_killed_worker_is_retried_and_every_row_is_there_once(cluster, tmp_path):
    # long enough batches (2 x 48 episodes of 4 s) that the kill lands mid-task
    args = ["--controllers", "lee,predictor", "--delays", "0.1,0.2,0.3", "--inertia-scales", "1", "--initial", "random:16", "--horizon", "4"]
    local = tmp_path / "local"
    assert _cli("sweep", *args, "--jobs", "1", "--out", str(local), "--quiet").returncode == 0
    out = tmp_path / "ray"
    proc = subprocess.Popen([sys.executable, "-m", "quadattitude.cli", "sweep", *args, "--executor", "ray", "--ray-address", cluster,
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, **LOOPBACK))
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and proc.poll() is None and time.monotonic() < deadline:
        tasks = _ray_tasks()
        if tasks:
            time.sleep(0.5)  # mid-batch, not at its first step
            tasks = _ray_tasks()
            if tasks:
                os.kill(tasks[0], signal.SIGKILL)
                killed = tasks[0]
        time.sleep(0.05)
    _, err = proc.communicate(timeout=300)
    assert killed is not None, "no Ray task was seen running"
    assert proc.returncode == 0, err[-3000:]
    rows = _rows(out / "results.csv")
    ids = [int(r["episode"]) for r in rows]
    assert ids == list(range(96))  # every episode once: none lost, none doubled
    assert rows == _rows(local / "results.csv")


KILL_WITHOUT_RETRIES = r"""
import os, signal, subprocess, sys, threading, time
from quadattitude.runner.ray import RayExecutor
from quadattitude.harness.sweep import SweepConfig, sweep_into

def kill_one():
    while True:
        out = subprocess.run(["ps", "-ww", "-eo", "pid=,args="], capture_output=True, text=True).stdout
        pids = [int(l.split(None, 1)[0]) for l in out.splitlines() if "ray::_ray_batch" in l and "ps -eo" not in l]
        if pids:
            time.sleep(0.3)
            os.kill(pids[0], signal.SIGKILL)
            return
        time.sleep(0.05)

threading.Thread(target=kill_one, daemon=True).start()
config = SweepConfig(controllers=("lee", "predictor"), delays=(0.1, 0.2, 0.3), inertia_scales=((1.0, 1.0, 1.0),),
                     initial="random", n_initial=16, horizon=4.0)
try:
    sweep_into(config, sys.argv[2], executor=RayExecutor(sys.argv[1], workers=2, max_retries=0))
except OSError as exc:
    print("OSError:", exc)
"""


@pytest.mark.slow
@needs_ray
def test_a_batch_lost_beyond_the_retries_is_one_error_and_resume_finishes(cluster, tmp_path):
    out = tmp_path / "s"
    res = subprocess.run([sys.executable, "-c", KILL_WITHOUT_RETRIES, cluster, str(out)], capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, **LOOPBACK))
    assert "OSError: Ray lost a batch after 0 retries" in res.stdout and "--resume" in res.stdout, res.stdout + res.stderr[-2000:]
    kept = _rows(out / "results.csv")
    assert len(kept) < 96
    args = ["--controllers", "lee,predictor", "--delays", "0.1,0.2,0.3", "--inertia-scales", "1", "--initial", "random:16", "--horizon", "4"]
    done = _cli("sweep", *args, "--executor", "ray", "--ray-address", cluster, "--out", str(out), "--resume", "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    rows = _rows(out / "results.csv")
    assert [int(r["episode"]) for r in rows] == list(range(96))
    local = _cli("sweep", *args, "--jobs", "1", "--out", str(tmp_path / "local"), "--quiet")
    assert local.returncode == 0 and rows == _rows(tmp_path / "local" / "results.csv")


@pytest.mark.slow
@needs_ray
def test_a_killed_driver_leaves_a_sweep_that_resume_finishes_on_ray_or_locally(cluster, tmp_path):
    args = ["--controllers", "lee,predictor", "--delays", "0.1,0.2,0.3", "--inertia-scales", "0.9,1,1.1", "--initial", "random:12",
            "--horizon", "3", "--jobs", "2"]
    local = tmp_path / "local"
    assert _cli("sweep", *args, "--out", str(local), "--quiet").returncode == 0
    full = _rows(local / "results.csv")  # 216 episodes: 4 batches of 54, two at a time
    out = tmp_path / "ray"
    proc = subprocess.Popen([sys.executable, "-m", "quadattitude.cli", "sweep", *args, "--executor", "ray", "--ray-address", cluster,
                             "--out", str(out), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ, **LOOPBACK))
    csv_path = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if csv_path.exists() and 0 < len(list(read_results(csv_path))) < len(full):
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    partial = _rows(csv_path)
    assert 0 < len(partial) < len(full), len(partial)
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    time.sleep(1.0)  # Ray drops the dead driver's tasks
    on_ray = _cli("sweep", *args, "--executor", "ray", "--ray-address", cluster, "--out", str(out), "--resume", "--quiet")
    assert on_ray.returncode == 0, on_ray.stderr[-3000:]
    here = _cli("sweep", *args, "--out", str(copy), "--resume", "--quiet")
    assert here.returncode == 0, here.stderr[-3000:]
    assert _rows(csv_path) == full
    assert _rows(copy / "results.csv") == full


# the damper of tests/test_plugins.py, registering itself when imported by --plugin
PLUGIN = DAMPER + '\nimport quadattitude as qa\n\nqa.register("raydamper", Damper)  # options read from the signature\n'


@pytest.mark.slow
@needs_ray
def test_a_plugin_on_the_drivers_path_only_reaches_the_ray_workers(cluster, tmp_path):
    plug = tmp_path / "plug"
    plug.mkdir()
    (plug / "qa_raydamper.py").write_text(PLUGIN)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plug), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    args = ["--plugin", "qa_raydamper", "--controllers", "lee,raydamper", "--set", "raydamper.gain=0.3", "--delays", "0.1",
            "--inertia-scales", "1", "--initial", "random:3", "--horizon", "1", "--quiet"]
    local = _cli("sweep", *args, "--jobs", "1", "--out", str(tmp_path / "local"), env=env)
    assert local.returncode == 0, local.stderr[-2000:]
    ray = _cli("sweep", *args, "--executor", "ray", "--ray-address", cluster, "--out", str(tmp_path / "ray"), env=env)
    assert ray.returncode == 0, ray.stderr[-3000:]
    rows = _rows(tmp_path / "ray" / "results.csv")
    assert rows == _rows(tmp_path / "local" / "results.csv")
    assert {r["controller"] for r in rows} == {"lee", "raydamper"}


@pytest.mark.slow
@needs_ray
def test_an_entry_point_controller_installed_beside_the_driver_reaches_the_ray_workers(cluster, tmp_path):
    (tmp_path / "wheel").mkdir()
    wheel = build_damper_wheel(tmp_path / "wheel")
    target = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", "--target", str(target), str(wheel)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    args = ["--controllers", "lee,damper", "--set", "damper.gain=0.3", "--delays", "0.1", "--inertia-scales", "1",
            "--initial", "random:3", "--horizon", "1", "--quiet"]
    local = _cli("sweep", *args, "--jobs", "1", "--out", str(tmp_path / "local"), env=env)
    assert local.returncode == 0, local.stderr[-2000:]
    ray = _cli("sweep", *args, "--executor", "ray", "--ray-address", cluster, "--out", str(tmp_path / "ray"), env=env)
    assert ray.returncode == 0, ray.stderr[-3000:]
    rows = _rows(tmp_path / "ray" / "results.csv")
    assert rows == _rows(tmp_path / "local" / "results.csv") and {r["controller"] for r in rows} == {"lee", "damper"}


@pytest.mark.slow
@needs_ray
def test_tune_and_margin_maps_on_ray_match_one_local_process(cluster, tmp_path):
    tune = ["tune", "--controller", "lee", "--delays", "0.1", "--initial", "random:4", "--budget", "6", "--horizon", "2", "--quiet"]
    a = _cli(*tune, "--jobs", "1", "--out", str(tmp_path / "t1"))
    b = _cli(*tune, "--executor", "ray", "--ray-address", cluster, "--out", str(tmp_path / "t2"))
    assert a.returncode == 0 and b.returncode == 0, (a.stderr + b.stderr)[-3000:]
    assert json.loads((tmp_path / "t1" / "tuned.json").read_text()) == json.loads((tmp_path / "t2" / "tuned.json").read_text())
    margin = ["margin", "--robustness", "scale", "--controllers", "lee,predictor", "--delays", "0.1", "--horizon", "3",
              "--initial", "random:4", "--scenario", "realistic", "--quiet"]
    a = _cli(*margin, "--jobs", "1", "--out", str(tmp_path / "m1"))
    b = _cli(*margin, "--executor", "ray", "--ray-address", cluster, "--out", str(tmp_path / "m2"))
    assert a.returncode == 0 and b.returncode == 0, (a.stderr + b.stderr)[-3000:]
    ma, mb = (json.loads((tmp_path / m / "margin.json").read_text()) for m in ("m1", "m2"))
    ma.pop("wall_s"), mb.pop("wall_s")
    assert ma == mb
    assert ma["monte_carlo"]["cells"] and ma["robustness"]["inertia_scale"]["cells"]


@pytest.mark.slow
@needs_ray
def test_bench_on_ray_scores_the_card_of_a_local_run(cluster, tmp_path):
    bench = ["bench", "--quick", "--controllers", "lee,predictor", "--delays", "0.1,0.2", "--initial", "random:3", "--quiet"]
    a = _cli(*bench, "--jobs", "1", "--out", str(tmp_path / "b1"))
    b = _cli(*bench, "--executor", "ray", "--ray-address", cluster, "--out", str(tmp_path / "b2"))
    assert a.returncode == 0 and b.returncode == 0, (a.stderr + b.stderr)[-3000:]
    for scenario in ("paper", "realistic"):
        assert _rows(tmp_path / "b1" / scenario / "results.csv") == _rows(tmp_path / "b2" / scenario / "results.csv")
    ca, cb = (json.loads((tmp_path / d / "scorecard.json").read_text()) for d in ("b1", "b2"))
    assert ca["cells"] == cb["cells"] and ca["summary"] == cb["summary"]


NO_RAY = "import sys; sys.modules['ray'] = None; from quadattitude.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.mark.parametrize("command", [
    ["sweep", "--initial", "random:2"],
    ["bench", "--quick"],
    ["tune", "--controller", "lee", "--delays", "0.1", "--budget", "2"],
    ["margin", "--initial", "random:2"],
])
@pytest.mark.slow
def test_executor_ray_without_the_extra_is_one_line_and_writes_nothing(command, tmp_path):
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-c", NO_RAY, *command, "--executor", "ray", "--out", str(out)],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and 'pip install "quadattitude[ray]"' in lines[0], res.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow
@needs_ray
@pytest.mark.parametrize("command", [["sweep"], ["margin", "--initial", "random:2"], ["bench", "--quick"]])
def test_an_address_where_nothing_answers_is_one_line_at_once_and_writes_nothing(command, tmp_path):
    # Ray itself would retry a wrong address for minutes
    address = f"127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, "-m", "quadattitude.cli", *command, "--executor", "ray", "--ray-address", address,
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 2 and time.monotonic() - t0 < 30
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--ray-address {address}: nothing answers there" in lines[0], res.stderr
    assert list(tmp_path.iterdir()) == []


def test_ray_address_without_executor_ray_is_refused(tmp_path):
    out = tmp_path / "out"
    res = _cli("sweep", "--ray-address", "auto", "--out", str(out))
    assert res.returncode == 2 and "--ray-address auto is for --executor ray" in res.stderr
    assert not out.exists()



@pytest.mark.slow
@needs_ray
def test_an_address_that_is_not_ray_is_refused_at_once(tmp_path):
    """A plain HTTP server accepts the connection but speaks no gRPC: refused in one line,
    within the handshake's timeout, before anything is written (Ray itself would hang)."""
    import http.server
    import threading

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        t0 = time.monotonic()
        res = _cli("sweep", "--executor", "ray", "--ray-address", f"127.0.0.1:{server.server_address[1]}", "--out", str(tmp_path / "s"), timeout=60)
        assert time.monotonic() - t0 < 30
    finally:
        server.shutdown()
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "is not Ray (no gRPC / HTTP/2 handshake)" in res.stderr
    assert not (tmp_path / "s").exists()


@pytest.mark.slow
@needs_ray
def test_a_grpc_server_that_is_not_ray_is_refused_in_bounded_time(tmp_path):
    """A server that completes the HTTP/2 handshake (as any gRPC service does) but is no Ray
    head: the GCS probe gets no reply and the command ends in one line, exit 2, in about
    15 s, writing nothing (Ray's own client retried past 240 s)."""
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)

    def serve(conn: socket.socket) -> None:
        try:
            conn.recv(4096)
            conn.sendall(b"\x00\x00\x00\x04\x00\x00\x00\x00\x00")  # an empty HTTP/2 SETTINGS frame, then silence
            while conn.recv(4096):
                pass
        except OSError:
            pass

    def accept() -> None:
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            threading.Thread(target=serve, args=(conn,), daemon=True).start()

    threading.Thread(target=accept, daemon=True).start()
    try:
        t0 = time.monotonic()
        res = _cli("sweep", "--executor", "ray", "--ray-address", f"127.0.0.1:{srv.getsockname()[1]}", "--out", str(tmp_path / "s"), timeout=120)
        took = time.monotonic() - t0
    finally:
        srv.close()
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "not as a Ray head (no GCS reply" in res.stderr, res.stderr
    assert took < 40, took
    assert not (tmp_path / "s").exists()


def _own_head(temp: Path, env: dict[str, str]) -> str:
    """A 1-CPU Ray head of this test's own on 127.0.0.1 (its processes carry ``temp`` in their
    command lines, so the test can kill this head and no other)."""
    port = _free_port()
    started = subprocess.run(
        ["ray", "start", "--head", "--num-cpus=1", "--include-dashboard=false", "--node-ip-address=127.0.0.1", f"--port={port}",
         f"--temp-dir={temp}", "--disable-usage-stats"], capture_output=True, text=True, timeout=120, env=env)
    assert started.returncode == 0, started.stderr[-2000:]
    return f"127.0.0.1:{port}"


def _kill_head(temp: Path) -> None:
    """SIGKILL the GCS server of the head started with ``--temp-dir temp`` (the head's loss, as
    a crash of its node)."""
    out = subprocess.run(["ps", "-ww", "-eo", "pid=,args="], capture_output=True, text=True).stdout
    pids = [int(line.split(None, 1)[0]) for line in out.splitlines() if "gcs/gcs_server" in line and f"={temp}/" in line]
    assert pids, "the head's gcs_server was not found: " + " / ".join(line[:200] for line in out.splitlines() if "gcs" in line)
    for pid in pids:
        os.kill(pid, signal.SIGKILL)


@needs_ray
@pytest.mark.slow
def test_a_head_lost_mid_sweep_ends_in_bounded_time_with_one_line_and_resume_finishes(cluster, tmp_path):
    """The head (its GCS) dies mid-sweep: the command ends within HEAD_LOST_AFTER_S plus a few
    seconds (Ray alone waits 60 s and exits 1), exit 2, its last stderr line the one error that
    names the head and ``--resume``; the rows written are kept and a local ``--resume``
    finishes the sweep to the rows of a local run."""
    from quadattitude.runner.ray import HEAD_LOST_AFTER_S

    # the cluster fixture set the token every Ray process of these tests shares; this head's
    # temp dir is short (a Unix socket path has at most 107 bytes)
    import tempfile

    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", **LOOPBACK)
    temp = Path(tempfile.mkdtemp(prefix="qa-ray-"))
    address = _own_head(temp, env)
    port = address.rsplit(":", 1)[1]
    # three batches of 64 episodes of 10 s on the head's one CPU: the kill after the first batch's rows lands
    # while the second runs, and no batch ends within the 5 s the driver waits for the head
    args = ["--controllers", "lee,predictor", "--delays", "0.1,0.2,0.3", "--inertia-scales", "1", "--initial", "random:32", "--horizon", "10"]
    out = tmp_path / "s"
    try:
        proc = subprocess.Popen([sys.executable, "-m", "quadattitude.cli", "sweep", *args, "--executor", "ray", "--ray-address", address,
                                 "--jobs", "1", "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        # the first batch takes about a minute alone; on a shared 2-core machine it can take
        # several, and a kill before its rows land tests nothing
        deadline = time.monotonic() + 600
        while proc.poll() is None and time.monotonic() < deadline and len(_rows(out / "results.csv") if (out / "results.csv").is_file() else []) == 0:
            time.sleep(0.1)
        assert proc.poll() is None, "the sweep ended before the head could be killed"
        assert (out / "results.csv").is_file() and _rows(out / "results.csv"), "no batch's rows within 600 s: the machine is too busy"
        _kill_head(temp)
        killed_at = time.monotonic()
        _, err = proc.communicate(timeout=120)
        took = time.monotonic() - killed_at
    finally:
        out_ps = subprocess.run(["ps", "-ww", "-eo", "pid=,args="], capture_output=True, text=True).stdout
        for line in out_ps.splitlines():
            if f"{temp}/" in line or f"--gcs-address=127.0.0.1:{port}" in line:
                with __import__("contextlib").suppress(OSError):
                    os.kill(int(line.split(None, 1)[0]), signal.SIGKILL)
        shutil.rmtree(temp, ignore_errors=True)
    assert proc.returncode == 2, err[-3000:]
    assert took < HEAD_LOST_AFTER_S + 15, took
    last = err.strip().splitlines()[-1]
    assert last.startswith("quadattitude sweep: error: the Ray head at") and "--resume" in last, err[-3000:]
    kept = _rows(out / "results.csv")
    assert 0 < len(kept) < 192
    done = _cli("sweep", *args, "--jobs", "1", "--out", str(out), "--resume", "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    local = _cli("sweep", *args, "--jobs", "1", "--out", str(tmp_path / "local"), "--quiet")
    assert local.returncode == 0 and _rows(out / "results.csv") == _rows(tmp_path / "local" / "results.csv")

"""The command line (through a subprocess, and in process for the refusals): files, schema, exit codes, refusals, resume, jobs."""

import csv
import json
import signal
import subprocess
import sys
import time

import pytest

from quadattitude.harness.store import CSV_COLUMNS

SMALL = ["--delays", "0.05,0.1", "--inertia-scales", "0.9,1.1", "--horizon", "2"]


def cli(*args, cwd=None, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "quadattitude.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=timeout
    )


def rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def numeric(rs):
    return sorted(({k: v for k, v in r.items() if k != "wall_s"} for r in rs), key=lambda r: int(r["episode"]))


@pytest.mark.slow
def test_sweep_writes_csv_config_summary_and_heatmap(tmp_path):
    out = tmp_path / "s"
    r = cli("sweep", *SMALL, "--out", str(out), "--jobs", "1")
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.iterdir()} == {"results.csv", "config.json", "summary.md", "heatmap_settling.png"}
    rs = rows(out / "results.csv")
    assert len(rs) == 2 * 2 * 2
    assert tuple(rs[0]) == CSV_COLUMNS
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["config"]["delays"] == [0.05, 0.1] and cfg["versions"]["mujoco"]
    by = {(r["controller"], r["delay"], r["inertia_scale"]): r for r in rs}
    assert by[("lee", "0.1", "0.9")]["converged"] == "false" and by[("lee", "0.1", "0.9")]["settling_time"] == ""
    assert by[("lee", "0.1", "0.9")]["delay_model"] == ""
    assert by[("predictor", "0.1", "1.1")]["delay_model"] == "0.1"
    summary = (out / "summary.md").read_text()
    assert "**predictor**" in summary and "| 0.1 | - | - |" in summary
    assert "**predictor**" in r.stdout  # the same table on the terminal
    assert (out / "heatmap_settling.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_jobs_do_not_change_numbers(tmp_path):
    args = ["sweep", "--controllers", "lee,predictor,predictor-omega", "--delays", "0.05,0.2",
            "--inertia-scales", "0.8,1/1.2/0.9", "--initial", "random:2", "--horizon", "1.5", "--quiet"]
    a = cli(*args, "--out", str(tmp_path / "a"), "--jobs", "1")
    b = cli(*args, "--out", str(tmp_path / "b"), "--jobs", "2")
    assert a.returncode == b.returncode == 0, a.stderr + b.stderr
    ra, rb = rows(tmp_path / "a/results.csv"), rows(tmp_path / "b/results.csv")
    assert len(ra) == 3 * 2 * 2 * 2
    assert numeric(ra) == numeric(rb)
    per_axis = [r for r in ra if r["inertia_scale_x"] == "1.0" and r["inertia_scale_y"] == "1.2"]
    assert per_axis and all(r["inertia_scale"] == "" for r in per_axis)


@pytest.mark.slow
def test_resume_after_kill_loses_and_duplicates_nothing(tmp_path):
    out = tmp_path / "k"
    args = ["sweep", "--delays", "0.05:0.3:0.05", "--inertia-scales", "0.8,1.0,1.2", "--initial", "random:4",
            "--horizon", "3", "--jobs", "1", "--quiet", "--out", str(out)]
    # 2 x 6 x 3 x 4 = 144 episodes in batches of at most 64: kill after the first batch lands
    proc = subprocess.Popen([sys.executable, "-m", "quadattitude.cli", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    csv_path = out / "results.csv"
    deadline = time.time() + 240
    while time.time() < deadline:
        if csv_path.exists() and len(csv_path.read_text().splitlines()) > 1:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = rows(csv_path)
    assert 0 < len(partial) < 144, "the kill should land mid-sweep"
    # a kill can also cut a row in half: simulate that too
    with open(csv_path, "a") as fh:
        fh.write("999,predictor,0.1,0.1,1.0")
    r = cli(*args, "--resume")
    assert r.returncode == 0, r.stderr
    final = rows(csv_path)
    ids = [int(x["episode"]) for x in final]
    assert sorted(ids) == list(range(144))
    full = tmp_path / "full"
    ref = cli(*[a if a != str(out) else str(full) for a in args])
    assert ref.returncode == 0
    assert numeric(final) == numeric(rows(full / "results.csv"))


@pytest.mark.slow
def test_resume_refuses_a_different_configuration(tmp_path):
    out = tmp_path / "r"
    assert cli("sweep", *SMALL, "--out", str(out), "--quiet").returncode == 0
    before = (out / "results.csv").read_bytes()
    r = cli("sweep", "--delays", "0.05,0.2", "--inertia-scales", "0.9,1.1", "--horizon", "2", "--out", str(out), "--resume")
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "different configuration" in r.stderr and "delays" in r.stderr
    assert (out / "results.csv").read_bytes() == before
    again = cli("sweep", *SMALL, "--out", str(out))
    assert again.returncode == 2 and "already holds a sweep" in again.stderr
    assert (out / "results.csv").read_bytes() == before


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--controllers", "lee,nope"], "unknown controller 'nope'"),
        (["--delays", ""], "--delays is empty"),
        (["--delays", "0.05,nan"], "is not finite"),
        (["--delays", "0.0505"], "nearest valid delays: 0.05 s and 0.051 s"),
        (["--delays", "-0.1"], "must be >= 0 s"),
        (["--inertia-scales", "0.9,0"], "must be > 0"),
        (["--inertia-scales", "1/1/4"], "triangle inequality"),
        (["--inertia-scales", "1/1"], "must be sx/sy/sz"),
        (["--gains", "2"], "--gains takes k_R,k_Omega pairs"),
        (["--gains", "2,x"], "k_Omega 'x' is not a number"),
        (["--gains", "2,-1"], "k_Omega of --gains 2,-1 must be a positive finite number"),
        (["--initial", "random:0"], "needs a positive integer count"),
        (["--horizon", "0"], "horizon must be a positive finite"),
        (["--jobs", "0"], "must be an integer >= 1"),
        (["--bogus"], "unrecognized arguments"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, fragment):
    """In process (``quadattitude.cli.main``, what the program runs); the program itself: below."""
    from quadattitude.cli import main

    out = tmp_path / "never"
    try:
        code = main(["sweep", *SMALL, *args, "--out", str(out)])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert fragment in err
    assert not out.exists()


@pytest.mark.parametrize("args, fragment", [(["--delays", "0.0505"], "nearest valid delays"), (["--bogus"], "unrecognized arguments")])
def test_the_program_refuses_bad_input_in_one_line_with_exit_2(tmp_path, args, fragment):
    out = tmp_path / "never"
    r = cli("sweep", *SMALL, *args, "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert fragment in r.stderr
    assert not out.exists()


@pytest.mark.slow
def test_unwritable_output_is_refused(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    r = cli("sweep", *SMALL, "--out", str(blocker / "sub"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not writable" in r.stderr
    assert blocker.read_text() == "keep me"
    r = cli("sweep", *SMALL, "--out", str(blocker))
    assert r.returncode == 2 and "is not a directory" in r.stderr


@pytest.mark.slow
def test_reproduce_claims(tmp_path):
    r = cli("reproduce", "--out", str(tmp_path / "rep"), "--quiet")
    assert r.returncode == 0, r.stderr
    files = {p.name for p in (tmp_path / "rep").iterdir()}
    assert files == {"fig1_attitude.png", "fig2_angular_velocity.png", "fig3_control_input.png", "claims.md"}
    table = (tmp_path / "rep/claims.md").read_text()
    lines = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in table.splitlines() if line.startswith("| 0.")}
    assert set(lines) == {"0.05", "0.1", "0.2", "0.3"}
    for pred_ok, pred_t in (cells[2:] for cells in lines.values()):
        assert pred_ok == "yes" and float(pred_t) < 5.0
    assert lines["0.1"][0].startswith("no") and lines["0.1"][1] == "-"


@pytest.mark.slow
def test_episode_json_and_figure(tmp_path):
    fig = tmp_path / "ep.png"
    r = cli("episode", "--controller", "predictor", "--delay", "0.2", "--json", "--plot", str(fig))
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert m["converged"] is True and 0 < m["settling_time"] < 5
    assert fig.read_bytes()[:4] == b"\x89PNG"
    r = cli("episode", "--controller", "lee", "--delay", "0.1", "--no-plot")
    assert r.returncode == 0 and "diverged: True" in r.stdout.replace("  ", "")
    r = cli("episode", "--controller", "lee", "--delay", "0.1001", "--no-plot")
    assert r.returncode == 2 and "nearest valid delays" in r.stderr and r.stderr.count("\n") == 1


def test_version_and_a_bare_command_print_what_they_say(capsys):
    import mujoco

    import quadattitude as qa
    from quadattitude.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"quadattitude {qa.__version__} (mujoco {mujoco.__version__})"
    assert main([]) == 0
    out = capsys.readouterr().out
    for command in ("sweep", "bench", "reproduce", "episode", "margin", "scenarios", "tune"):
        assert f"    {command}" in out


@pytest.mark.slow
def test_quiet_hides_the_table_and_the_bar_but_writes_the_files(tmp_path):
    r = cli("sweep", *SMALL, "--out", str(tmp_path / "q"), "--jobs", "1", "--quiet")
    assert r.returncode == 0 and r.stdout == "" and r.stderr == ""
    assert (tmp_path / "q" / "summary.md").read_text().startswith("# Sweep summary")


def test_gc_paused_restores_the_collector_and_a_library_import_never_freezes():
    """quadattitude._startup: the collector is paused only inside the block (and stays off
    if the caller had turned it off); importing the package leaves it on with nothing frozen."""
    import gc

    from quadattitude._startup import gc_paused

    assert gc.isenabled()
    with pytest.raises(KeyError), gc_paused():
        assert not gc.isenabled()
        raise KeyError("restored on the way out")
    assert gc.isenabled()
    gc.disable()
    try:
        with gc_paused():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()
    probe = "import gc, quadattitude.cli; print(gc.isenabled(), gc.get_freeze_count())"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "0"]


def test_only_the_program_freezes_the_collector_before_it_exits():
    """run_command_line (the console script) freezes every live object once the command is
    done; main() called in-process does not. The command's output and exit code are intact."""
    probe = (
        "import gc, sys\n"
        "from quadattitude.cli import main, run_command_line\n"
        "assert main(['scenarios']) == 0 and gc.get_freeze_count() == 0\n"
        "sys.argv = ['quadattitude', 'scenarios', '--nope']\n"
        "try:\n    run_command_line()\nexcept SystemExit as e:\n    code = e.code\n"
        "print('frozen', gc.get_freeze_count() > 0, 'code', code)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-4:] == ["frozen", "True", "code", "2"]
    assert "paper" in out.stdout  # main(['scenarios']) printed the scenario list
    assert out.stderr.count("\n") == 1 and "--nope" in out.stderr  # argparse's one line

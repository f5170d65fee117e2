"""Third-party controllers: an installed distribution's entry point and ``--plugin`` (also from the current directory).

The distribution is built (a wheel) and installed (``pip install --target``) in a temporary
directory by the test itself, then found by ``quadattitude sweep`` through the entry-point group
``quadattitude.controllers``, with ``--jobs 2`` under both start methods.
"""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import quadattitude as qa

REPO = Path(__file__).resolve().parents[1]

from damper_plugin_wheel import DAMPER, build_damper_wheel  # noqa: E402  (tests/ is on pythonpath: pyproject)


def _env(*paths: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(p) for p in paths] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


def _cli(args: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "quadattitude.cli", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _final_rates(out: Path) -> dict[tuple[str, str], float]:
    with open(out / "results.csv") as fh:
        return {(r["controller"], r["delay"]): float(r["final_rate"]) for r in csv.DictReader(fh)}




@pytest.fixture(scope="module")
def installed_damper(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The distribution ``qa-damper``, entry point ``damper = qa_damper:Damper``, pip-installed."""
    wheel = build_damper_wheel(tmp_path_factory.mktemp("qa_damper_wheel"))
    target = tmp_path_factory.mktemp("qa_damper_site")
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", "--target", str(target), str(wheel)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert (target / "qa_damper-0.1.dist-info" / "entry_points.txt").is_file()
    return target


@pytest.mark.slow
@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_entry_point_controller_runs_by_name_in_a_parallel_sweep(installed_damper, tmp_path, start_method):
    env = _env(installed_damper)
    common = ["sweep", "--controllers", "lee,damper", "--delays", "0.05,0.1", "--inertia-scales", "1", "--horizon", "2",
              "--jobs", "2", "--start-method", start_method, "--quiet"]
    slow = _cli(common + ["--set", "damper.gain=0.3", "--out", str(tmp_path / "g03")], tmp_path, env)
    assert slow.returncode == 0, slow.stderr
    fast = _cli(common + ["--set", "damper.gain=0.6", "--out", str(tmp_path / "g06")], tmp_path, env)
    assert fast.returncode == 0, fast.stderr
    a, b = _final_rates(tmp_path / "g03"), _final_rates(tmp_path / "g06")
    assert len(a) == 4 and a.keys() == b.keys()
    # the option reaches the factory: torque-free but damped, |Omega| decays as exp(-gain t / I)
    for delay in ("0.05", "0.1"):
        assert b[("damper", delay)] < 0.5 * a[("damper", delay)]
        assert a[("lee", delay)] == b[("lee", delay)]


@pytest.mark.slow
def test_entry_point_controller_is_listed_and_its_option_checked(installed_damper, tmp_path):
    env = _env(installed_damper)
    bad = _cli(["sweep", "--controllers", "damper", "--set", "damper.gian=0.3", "--out", str(tmp_path / "x")], tmp_path, env)
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "damper" in lines[0] and "'gian'" in lines[0] and "gain (float, default 0.5)" in lines[0]
    assert not (tmp_path / "x").exists()
    listed = subprocess.run(
        [sys.executable, "-c", "import quadattitude as qa; print(qa.available_controllers())"],
        env=env, capture_output=True, text=True, timeout=120,
    )
    assert "'damper'" in listed.stdout, listed.stderr


@pytest.mark.slow
def test_plugin_module_reaches_spawned_workers(tmp_path):
    plugin_dir = tmp_path / "plug"
    plugin_dir.mkdir()
    (plugin_dir / "my_damper.py").write_text(DAMPER + "\nimport quadattitude\nquadattitude.register('damper', Damper)\n")
    env = _env(plugin_dir)
    rates = {}
    for gain in ("0.3", "0.6"):
        out = tmp_path / f"g{gain}"
        done = _cli(["sweep", "--plugin", "my_damper", "--controllers", "lee,damper", "--set", f"damper.gain={gain}",
                     "--delays", "0.05,0.1", "--inertia-scales", "1", "--horizon", "2", "--jobs", "2",
                     "--start-method", "spawn", "--quiet", "--out", str(out)], tmp_path, env)
        assert done.returncode == 0, done.stderr
        rates[gain] = _final_rates(out)
    assert rates["0.6"][("damper", "0.1")] < 0.5 * rates["0.3"][("damper", "0.1")]
    missing = _cli(["sweep", "--plugin", "no_such_module_xyz", "--out", str(tmp_path / "y")], tmp_path, env)
    assert missing.returncode == 2 and "--plugin no_such_module_xyz" in missing.stderr and len(missing.stderr.splitlines()) == 1
    assert not (tmp_path / "y").exists()


def test_declared_options_and_capabilities_of_the_built_ins():
    lee, pred = qa.controller_spec("lee"), qa.controller_spec("predictor")
    assert [o.name for o in lee.options] == ["k_R", "k_Omega", "inertia_model", "k_I", "i_limit_Nm", "i_zone"]
    assert not lee.compensates_delay and not lee.wants_delay and lee.wants_limits
    assert pred.compensates_delay and pred.wants_delay and pred.wants_control_dt
    assert {o.name for o in pred.tunable()} == {"k_R", "k_Omega"}
    assert lee.option("k_R").search == (0.05, 50.0)
    # options flow untouched: a string from the CLI is converted by the declaration
    assert qa.make_controller("lee", k_R="1.25").k_R == 1.25
    assert qa.make_controller("lee", inertia_model="0.1/0.1/0.15").inertia_model.tolist() == [0.1, 0.1, 0.15]
    with pytest.raises(ValueError, match=r"lee\.k_Omega must be in \(0, 1e\+06\], got -2.0"):
        qa.make_controller("lee", k_Omega=-2)


@pytest.mark.slow
def test_the_console_script_finds_a_plugin_module_in_the_current_directory(tmp_path):
    """``quadattitude sweep --plugin damper_plugin`` from the directory holding
    ``damper_plugin.py``, with nothing on PYTHONPATH: found, as ``python -m`` would find it."""
    script = Path(sys.executable).parent / "quadattitude"
    assert script.is_file(), script
    (tmp_path / "damper_plugin.py").write_text(DAMPER + "\nimport quadattitude\nquadattitude.register('damper', Damper)\n")
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    done = subprocess.run([str(script), "sweep", "--plugin", "damper_plugin", "--controllers", "lee,damper", "--set", "damper.gain=0.3",
                           "--delays", "0.1", "--inertia-scales", "1", "--horizon", "2", "--quiet", "--out", "sweep"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = _final_rates(tmp_path / "sweep")
    assert {c for c, _ in rows} == {"lee", "damper"}
    # the damper decays the rate as exp(-gain t / I): finite and well below the start's 1 rad/s scale
    assert 0 < rows[("damper", "0.1")] < 1.0


@pytest.mark.slow
def test_set_gives_a_plugin_controller_all_its_required_options(tmp_path):
    (tmp_path / "twoopt.py").write_text(
        "import numpy as np\nimport quadattitude as qa\n\n"
        "class PD2:\n"
        "    def __init__(self, *, a, b):\n        self.a, self.b = a, b\n"
        "    def reset(self, torque_history=None):\n        pass\n"
        "    def __call__(self, R, omega_body):\n        return -self.b * np.asarray(omega_body)\n\n"
        "qa.register('pd2', PD2)\n"
    )
    done = _cli(["episode", "--plugin", "twoopt", "--controller", "pd2", "--delay", "0.05", "--set", "pd2.a=2", "--set", "pd2.b=1.5",
                 "--no-plot", "--json", "--horizon", "1"], tmp_path, _env(tmp_path))
    assert done.returncode == 0, done.stderr
    missing = _cli(["episode", "--plugin", "twoopt", "--controller", "pd2", "--delay", "0.05", "--set", "pd2.a=2", "--no-plot"], tmp_path, _env(tmp_path))
    assert missing.returncode == 2 and "needs option(s) b" in missing.stderr


@pytest.mark.slow
def test_a_broken_entry_point_or_plugin_is_one_line_and_hides_nothing(tmp_path):
    site = tmp_path / "site"
    dist = site / "two_plugins-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: two-plugins\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[quadattitude.controllers]\naaa_broken = no_such_module_q:X\nzzz_good = goodmod:Good\n")
    (site / "goodmod.py").write_text(DAMPER.replace("class Damper", "class Good"))
    (site / "raising.py").write_text("raise RuntimeError('plugin exploded')\n")
    env = _env(site)
    listed = subprocess.run([sys.executable, "-c", "import quadattitude as qa; print(qa.available_controllers())"],
                            env=env, capture_output=True, text=True, timeout=120)
    assert listed.returncode == 0 and "'zzz_good'" in listed.stdout and "aaa_broken" not in listed.stdout, listed.stderr
    good = _cli(["episode", "--controller", "zzz_good", "--delay", "0.05", "--no-plot", "--horizon", "1"], tmp_path, env)
    assert good.returncode == 0, good.stderr
    broken = _cli(["episode", "--controller", "aaa_broken", "--delay", "0.05", "--no-plot"], tmp_path, env)
    assert broken.returncode == 2 and "failed to load" in broken.stderr and len(broken.stderr.strip().splitlines()) == 1
    raising = _cli(["sweep", "--plugin", "raising", "--out", str(tmp_path / "x")], tmp_path, env)
    assert raising.returncode == 2 and "RuntimeError: plugin exploded" in raising.stderr and len(raising.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()
    seed = _cli(["sweep", "--seed", "-1", "--out", str(tmp_path / "y")], tmp_path, env)
    assert seed.returncode == 2 and "argument --seed: must be an integer >= 0, got -1" in seed.stderr and not (tmp_path / "y").exists()


@pytest.mark.slow
def test_a_path_like_controller_name_gives_a_flat_default_plot_name(tmp_path):
    """``episode --controller sb3:/abs/dir`` (any name with ``/`` or ``:``) writes its default
    figure straight into ``results/``, named from the controller with the path characters
    replaced, and creates no directory named after the path."""
    (tmp_path / "slashname.py").write_text(
        "import numpy as np\nimport quadattitude as qa\n\n"
        "class Damp:\n"
        "    def reset(self, torque_history=None):\n        pass\n"
        "    def __call__(self, R, omega_body):\n        return -0.5 * np.asarray(omega_body)\n\n"
        "qa.register('pol:/abs/dir', Damp, options=[])\n"
    )
    done = _cli(["episode", "--plugin", "slashname", "--controller", "pol:/abs/dir", "--delay", "0.05", "--horizon", "1"],
                tmp_path, _env(tmp_path))
    assert done.returncode == 0, done.stderr
    made = sorted(p.relative_to(tmp_path).as_posix() for p in (tmp_path / "results").rglob("*"))
    assert len(made) == 1 and re.fullmatch(r"results/episode-pol_abs_dir-0\.05-\d{8}-\d{6}\.png", made[0]), made
    assert not (tmp_path / "abs").exists()


def test_validate_only_checks_and_prepare_imports_and_builds(tmp_path, python_subprocess):
    """SweepConfig.validate() imports no plugin and calls no factory; prepare() does both,
    once per controller, and refuses a factory's own refusal in one line before anything runs."""
    (tmp_path / "qa_probe_plugin.py").write_text(
        "import numpy as np\n"
        "import quadattitude as qa\n"
        "BUILT = []\n"
        "@qa.register('probe', options=[qa.Option('gain', 'float', 0.5, doc='rate gain')])\n"
        "def probe(gain=0.5):\n"
        "    BUILT.append(gain)\n"
        "    if gain > 1: raise ValueError(f'probe.gain = {gain} is above 1')\n"
        "    class C:\n"
        "        def reset(self, torque_history=None): pass\n"
        "        def __call__(self, R, omega_body): return -gain * np.asarray(omega_body)\n"
        "    return C()\n"
    )
    proc = python_subprocess(f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from quadattitude.harness import SweepConfig
        lee = SweepConfig(controllers=("lee",), plugins=("qa_probe_plugin",))
        lee.validate()
        assert "qa_probe_plugin" not in sys.modules, "validate imported the plugin"
        assert lee.prepare() is lee
        import qa_probe_plugin
        config = SweepConfig(controllers=("lee", "probe"), plugins=("qa_probe_plugin",), controller_options={{"probe": {{"gain": 0.8}}}})
        config.validate()
        assert qa_probe_plugin.BUILT == [], "validate built a controller"
        config.prepare()
        assert qa_probe_plugin.BUILT == [0.8], qa_probe_plugin.BUILT
        bad = SweepConfig(controllers=("probe",), plugins=("qa_probe_plugin",), controller_options={{"probe": {{"gain": 2.0}}}})
        bad.validate()
        try:
            bad.prepare()
        except ValueError as exc:
            print(exc)
        """)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "probe.gain = 2.0 is above 1"

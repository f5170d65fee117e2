"""The perfect-knowledge ceiling (quadattitude.analysis.ceiling): closed forms and the bands it justifies."""

import dataclasses
import math

import numpy as np
import pytest

from quadattitude.sim.ceiling import arrival_time_s, ceiling, innovation_kernels
from quadattitude.model import PAPER_INERTIA
from quadattitude.plant import SCENARIOS
from quadattitude.plant.scenario import Scenario


def _ou_window_variance(sigma, tau, lag):
    """Variance of the integral over ``lag`` of an OU process's innovation (continuous time)."""
    return 2 * sigma**2 * tau * (lag - 2 * tau * (1 - math.exp(-lag / tau)) + tau / 2 * (1 - math.exp(-2 * lag / tau)))


@pytest.mark.parametrize("lag", [0.07, 0.32])
def test_kernels_give_the_integrated_ou_innovation_variance(lag):
    c, d = innovation_kernels(SCENARIOS["gusty"], lag)
    var = np.sum(c**2, axis=1)  # unit normals
    # the N-term sum is the midpoint rule of the continuous integral up to lag + dt / 2
    expected = _ou_window_variance(0.02, 0.5, lag + 0.0005) / np.asarray(PAPER_INERTIA) ** 2
    np.testing.assert_allclose(var, expected, rtol=2e-3)
    assert np.all(d[:, -1] > 0) and np.allclose(d, 1e-3 * np.cumsum(c, axis=1))


def test_the_recursion_reproduces_the_kernel_spread():
    c, _ = innovation_kernels(SCENARIOS["gusty"], 0.3)
    got = ceiling("gusty", 0.3, paths=200, horizon_s=3.0).rate_sd
    np.testing.assert_allclose(got, np.sqrt(np.sum(c**2, axis=1)), rtol=0.05)


def test_arrival_bound_of_the_saturated_world_by_hand():
    I = np.asarray(PAPER_INERTIA)
    stop = I.sum() / 1.0
    turn = 4 * math.sqrt(math.pi * I[0]) + 2 * math.sqrt(math.pi * I[1])
    assert arrival_time_s(SCENARIOS["saturated"], 0.1) == pytest.approx(0.1 + stop + turn, rel=1e-12)
    assert arrival_time_s(SCENARIOS["paper"], 0.1) == pytest.approx(0.1)
    assert arrival_time_s(SCENARIOS["jitter"], 0.1) == pytest.approx(0.12)  # the longest lag
    assert arrival_time_s(Scenario(name="hopeless", torque_limit_Nm=0.01, disturbance_torque_Nm=(0.05, 0, 0)), 0.1) == math.inf


@pytest.mark.parametrize("name", list(SCENARIOS))
@pytest.mark.parametrize("delay", [0.05, 0.3])
def test_every_named_band_is_passable_by_the_reference(name, delay):
    c = ceiling(name, delay, paths=300)
    assert c.success_rate >= 0.99, c  # the card's 4,000 paths: >= 99.9 % in every scenario at every delay


def test_the_old_rate_band_was_beyond_physics_at_large_delays():
    old = dataclasses.replace(SCENARIOS["realistic"], name="old-band", success_rate_rad_s=0.05)
    assert ceiling(old, 0.3, paths=300).success_rate < 0.2
    assert ceiling(old, 0.05, paths=300).success_rate > 0.99


def test_the_package_name_ceiling_is_the_function_whichever_name_is_loaded_first():
    """``quadattitude.analysis.ceiling`` is the function also after its module was imported
    (a submodule of that name would have replaced it on the package)."""
    import subprocess
    import sys

    code = ("import inspect, quadattitude.analysis as a, quadattitude.harness.bench; a.Ceiling; "
            "assert inspect.isfunction(a.ceiling) and a.ceiling.__name__ == 'ceiling', a.ceiling; print('ok')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr


def test_the_gusty_band_reason_quotes_the_rate_spread_the_kernel_gives():
    """The prose behind ``gusty``'s rate band cites the per-axis rate sd at D = 0.3 s that the
    perfect-knowledge reference cannot remove: it is the kernel's closed form, sqrt(sum c_n^2),
    to the digits quoted (the reference's own paths reproduce it: the test above)."""
    c, _ = innovation_kernels(SCENARIOS["gusty"], 0.3 + max(SCENARIOS["gusty"].delay_max_s, 0.0))
    quoted = " / ".join(f"{s:.3f}" for s in np.sqrt(np.sum(c**2, axis=1)))
    assert quoted == "0.037 / 0.036 / 0.022"
    assert f"sd {quoted} rad/s about x / y / z at D = 0.3 s" in SCENARIOS["gusty"].band_reason

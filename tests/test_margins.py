"""Lee's linearised delay margin: closed form against the characteristic equation."""

import numpy as np
import pytest

import quadattitude as qa
from quadattitude.analysis.margins import crossover_frequency
from quadattitude.analysis import margins as analysis_margins


@pytest.mark.parametrize("k_R, k_Omega", [(2.0, 1.5), (1.0, 1.0), (4.0, 0.5), (0.5, 3.0)])
def test_margin_is_where_a_root_reaches_the_imaginary_axis(k_R, k_Omega):
    I = qa.PAPER_INERTIA
    D = qa.lee_delay_margin(k_R, k_Omega)
    w = crossover_frequency(k_R, k_Omega)
    s = 1j * w
    # I s^2 + (k_Omega s + k_R) e^{-sD} = 0 at s = j w_c, D = D*
    residual = I * s**2 + (k_Omega * s + k_R) * np.exp(-s * D)
    np.testing.assert_allclose(np.abs(residual), 0.0, atol=1e-12)
    # and D* is the smallest such delay: the phase condition has its principal value
    assert np.all((D > 0) & (w * D < np.pi / 2))


def test_default_gains_margin_is_below_the_papers_delay():
    D = qa.lee_delay_margin(qa.DEFAULT_K_R, qa.DEFAULT_K_OMEGA)
    assert D[0] == pytest.approx(0.0817, abs=5e-5)  # x axis, the "about 0.082 s"
    assert D.min() < 0.1 < D.max()


def test_old_module_re_exports_the_analysis_margins():
    assert crossover_frequency is analysis_margins.crossover_frequency
    assert qa.lee_delay_margin is analysis_margins.lee_delay_margin

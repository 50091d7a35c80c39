"""Stability in the small of the sliding solution (sections 4, 5, 8)."""

import numpy as np
import pytest

from stickslip_ros.core import (critical_damping, growth_rate, is_stable, natural_frequencies,
                                Parameters, sliding_eigenvalues)


def test_lowest_natural_frequency_is_092():
    w = natural_frequencies(Parameters.paper())
    assert round(w[0], 2) == 0.92      # section 4
    # frictionless, undamped sliding eigenvalues are +-i w
    lam = sliding_eigenvalues(Parameters.paper(law='I').replace(D=0.0))
    assert sorted(abs(lam.imag))[::2] == pytest.approx(sorted(w), rel=1e-12)


@pytest.mark.parametrize('law, stable', [('I', True), ('II', True), ('III', False), ('IV', True)])
def test_laws_stability_at_D_001(law, stable):
    assert is_stable(Parameters.paper(law=law)) is stable


def test_law_III_turns_stable_near_00277():
    D_crit = critical_damping(0.02)
    # section 8 quotes 0.0277; the eigenvalues give 0.02758 (see README for why it may differ)
    assert abs(D_crit - 0.0277) < 5e-4
    assert growth_rate(Parameters.paper(law='III').replace(D=D_crit - 1e-6)) > 0
    assert growth_rate(Parameters.paper(law='III').replace(D=D_crit + 1e-6)) < 0
    assert is_stable(Parameters.paper(law='III').replace(D=0.03))   # Fig. 13a


def test_boundary_for_larger_slopes():
    # The growth rate is not monotone in D; the boundary must still be the first zero.
    from stickslip_ros.core import stability_boundary
    d_star = np.linspace(0.0, 0.1, 11)
    boundary = stability_boundary(d_star)
    assert np.all(np.diff(boundary) > 0)
    for ds, D in zip(d_star[1:], boundary[1:]):
        p = Parameters.paper(law='III').replace(D_star=ds)
        assert growth_rate(p.replace(D=0.999 * D)) > 0 > growth_rate(p.replace(D=1.001 * D))


def test_fastest_frequency_is_the_largest_eigenvalue_of_the_modes():
    from stickslip_ros.core import fastest_frequency, work_per_tau
    # frictionless and undamped: the higher natural frequency of sliding (section 4) beats
    # sticking's sqrt((1 + sigma) / mu)
    p = Parameters.paper(law='II').replace(D=0.0)
    w = natural_frequencies(p)
    assert fastest_frequency(p) == pytest.approx(w[-1], rel=1e-12)
    assert w[-1] > np.sqrt((1 + p.sigma) / p.mu)
    # one mass with a steep slope: lambda**2 - 2 (D* - D) lambda + 1 = 0
    q = Parameters(model='one_mass', law='custom', D=0.0, D_star=100.0)
    assert fastest_frequency(q) == pytest.approx(100.0 + np.sqrt(100.0 ** 2 - 1.0), rel=1e-12)
    # the scan: two steps per unit tau and radian of the fastest rate, or of the harmonic
    assert work_per_tau(p).scan_steps == pytest.approx(2.0 * w[-1], rel=1e-12)
    fast_ripple = p.replace(alpha=40.0)
    assert work_per_tau(fast_ripple).scan_steps == pytest.approx(80.0, rel=1e-12)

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

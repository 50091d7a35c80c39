"""Event functions: one interface for modal and augmented phases, sound bounds, bounded work."""

import math

import numpy as np
import pytest

from stickslip_ros.core import HybridIntegrator, Parameters, WorkLimitExceeded
from stickslip_ros.core.augmented import AugmentedFunction
from stickslip_ros.core.double_double import phase_angle
from stickslip_ros.core.equations import X_ETA, XI2
from stickslip_ros.core.event_functions import EventFunction, GridEventFunction, ScalarFunction
from stickslip_ros.core.modal_phase import ModeSystem
from stickslip_ros.core.root_search import first_event, MAX_SPLITS, MIN_WIDTH, SearchWork
from stickslip_ros.core.switching import event_specs

CASES = [
    Parameters.paper(law='III', D=0.03, u=0.1, v=0.06 * math.pi),
    Parameters.paper(law='II', D=1.5, u=0.2),                            # real eigenvalues
    Parameters.paper(law='IV', model='one_mass', u=0.3, alpha=1.7),
    Parameters(law='custom', D_star=2.0, mu=0.5, sigma=30.0, u=2.0),     # unstable, fast
]


def _pairs(p):
    """(modal, augmented) event functions of the same phases along a run of p."""
    rig = HybridIntegrator(p, audit_energy=False)
    out = []
    for k in range(1, 25):
        rig.advance(0.37 * k)
        x, mode = rig._x, rig.mode      # the state where the current phase started
        theta0 = phase_angle(p.alpha, rig._tau0)
        eta, eta_dot = rig._drive.coefficients(theta0, x[X_ETA])
        phases = [system.phase(x[system.state_index], eta, eta_dot, x[XI2], theta0)
                  for system in (ModeSystem(p, mode, 'modal'), ModeSystem(p, mode, 'augmented'))]
        for spec in event_specs(mode, p, False):
            out.append(tuple(spec.function(phase) for phase in phases))
    return out


@pytest.mark.parametrize('p', CASES)
def test_modal_and_augmented_functions_share_the_interface_and_agree(p):
    pairs = _pairs(p)
    assert pairs
    for f, g in pairs:
        assert isinstance(f, ScalarFunction) and isinstance(g, AugmentedFunction)
        assert isinstance(f, GridEventFunction) and isinstance(g, EventFunction)
        scale = 1.0 + abs(f(0.0))
        for j in range(5):
            assert f.derivative_at_zero(j) == pytest.approx(g.derivative_at_zero(j),
                                                            rel=1e-7, abs=1e-9 * scale)
        s = np.linspace(0.0, 1.5, 7)
        for u, v in zip(f.values(s), g.values(s)):
            np.testing.assert_allclose(u, v, rtol=1e-8, atol=1e-9 * scale)
        assert f.value_and_derivative(0.7) == pytest.approx(g.value_and_derivative(0.7),
                                                            rel=1e-8, abs=1e-9 * scale)


@pytest.mark.parametrize('p', CASES)
def test_bounds_of_both_kinds_hold(p):
    # |g''| <= derivative_bound(2, a, b) on every interval, by finite differences of g'
    for f, g in _pairs(p)[::3]:
        for fn in (f, g):
            for a, b in ((0.0, 0.3), (0.9, 1.0), (2.0, 2.5)):
                s = np.linspace(a, b, 41)
                _, d = fn.values(s)
                second = np.abs(np.diff(d)) / np.diff(s)
                bound = fn.derivative_bound(2, a, b)
                assert np.all(second <= bound * (1 + 1e-9) + 1e-12), (type(fn).__name__, a, b)
                assert fn.derivative_bounds(2, np.array([a]), np.array([b]))[0] == \
                    pytest.approx(bound)
                g0, _ = fn.values(s)
                assert np.max(np.abs(g0)) <= fn.derivative_bound(0, a, b) * (1 + 1e-9)


class _Flat:
    """g = 1 whose |g''| bound is useless where ``bad`` says: the search must stop anyway."""

    def __init__(self, bad):
        self.bad = bad

    def __call__(self, s):
        return 1.0

    def value_and_derivative(self, s):
        return 1.0, 0.0

    def values(self, s):
        s = np.asarray(s, float)
        return np.ones_like(s), np.zeros_like(s)

    def derivative_at_zero(self, j):
        return 1.0 if j == 0 else 0.0

    def derivative_bound(self, j, a, b):
        return 1e300 if self.bad(a, b) else 0.0

    def derivative_bounds(self, j, a, b):
        return np.array([self.derivative_bound(j, u, v) for u, v in zip(a, b)])


def test_an_interval_the_bound_cannot_clear_is_refined_to_the_minimum_width_only():
    f = _Flat(lambda a, b: a <= 0.3 <= b)
    assert isinstance(f, EventFunction)
    work = SearchWork()
    assert first_event([f], 0.0, 1.0, 0.1, work) is None       # defined outcome: clear
    # bisection towards 0.3 only: about log2(0.1 / MIN_WIDTH) splits
    assert 0 < work.splits <= 2 * math.log2(0.1 / MIN_WIDTH) + 4


def test_the_search_stops_after_its_split_budget():
    f = _Flat(lambda a, b: True)            # nothing ever clears: 2**37 intervals to try
    work = SearchWork()
    with pytest.raises(WorkLimitExceeded, match='split'):
        first_event([f], 0.0, 1.0, 0.1, work)
    assert work.splits == MAX_SPLITS + 1

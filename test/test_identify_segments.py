"""
The refinement segment by segment against the whole run's, on long sessions (20 cycles).

Sets of the paper's ranges (``identify_truth``, seed 11) run for 20 stick-slip cycles, each
with an impulse on m (xi2' += 0.3, section 6) at the fastest sliding of its eleventh slip
that the session's events do not say (the identification gets only the signals, and its
search for disturbances is off here).  After the impulse the measured cycles are out of
phase with any run of the model from tau = 0 by a part of a cycle: the whole run's least
squares bend mu, sigma, D to make up for it, and D ends outside the issue's 10 %.  Cut at its
stick phases, each segment from the measured state, the session has one segment the model
cannot fit; the robust loss (Cauchy, at three noise levels) lets it weigh no more than a
few outliers, and mu, sigma, D come within the issue's bounds (5 %, 5 %, 10 %).
"""

from identify_truth import measured, truth_sets
import numpy as np
import pytest
from stickslip_ros.core import Impulse, simulate
from stickslip_ros.studies.identify import identify, Measurement
from test_identify import FAST


@pytest.fixture(scope='module')
def kicked():
    out = []
    for p, samples in truth_sets(seed=11, count=2, cycles=20, horizon=400.0):
        starts = np.flatnonzero(np.diff((samples.mode == 0).astype(int)) == -1) + 1
        lo, hi = starts[10], starts[11]
        tau_d = float(samples.tau[lo + int(np.argmax(samples.xi2_dot[lo:hi]))]) + 0.037
        run = simulate(p, float(samples.tau[-1]), dt=0.1, audit_energy=False,
                       disturbances=[Impulse(tau=tau_d, d_xi2_dot=0.3)])
        assert np.sum(np.diff((run.samples.mode == 0).astype(int)) == 1) >= 20
        out.append((p, run.samples))
    return out


def _errors(p, result):
    return {name: abs(result.value(name) / getattr(p, name) - 1.0)
            for name in ('mu', 'sigma', 'D')}


@pytest.mark.parametrize('index', [0, 1])
def test_one_unexplained_segment_does_not_derail_the_fit(kicked, index):
    p, samples = kicked[index]
    measurement = Measurement(samples.tau, measured(samples, np.random.default_rng(index)))
    settings = dict(FAST, seed=index, find_disturbances=False)
    whole = _errors(p, identify(measurement, refine='whole', **settings))
    assert whole['D'] > 0.1, whole
    segments = _errors(p, identify(measurement, refine='segments', **settings))
    assert segments['mu'] <= 0.05 and segments['sigma'] <= 0.05 and segments['D'] <= 0.1, \
        segments

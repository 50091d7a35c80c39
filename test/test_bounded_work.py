"""
A core that cannot be hung (issue 10): bounded work for every accepted parameter set.

Every ``advance`` returns, or raises ``WorkLimitExceeded`` / ``StateDiverged`` within its
budget, leaving the integrator consistent at the tau it reached; nothing overflows (warnings
are errors here).  Work is counted (phases, scan steps, splits), never timed.
"""

import math

from hypothesis import assume, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from stickslip_ros.core import (fastest_frequency, growth_rate, HybridIntegrator, Impulse,
                                IntegrationError, LAW_NAMES, Parameters, RANGES, simulate,
                                STATE_LIMIT, StateDiverged, Stop, work_per_tau,
                                WorkLimitExceeded)
from stickslip_ros.core.modal_phase import GROWTH_PER_PHASE, RESTART_STEPS
from stickslip_ros.core.root_search import MAX_SPLITS

pytestmark = pytest.mark.filterwarnings('error')     # an overflow warning fails the test

BUDGET = 100        # phases per advance in the property tests


def _magnitudes(lo, hi):
    """Values over the whole range, its ends, and spread over the decades inside it."""
    top = max(abs(lo), abs(hi))
    decades = st.floats(-4.0, math.log10(top)).map(lambda e: 10.0 ** e)
    signed = decades
    if lo < 0 < hi:
        signed = st.tuples(decades, st.sampled_from([-1.0, 1.0])).map(lambda t: t[0] * t[1])
    elif hi <= 0:
        signed = decades.map(lambda m: -m)
    inside = signed.filter(lambda v: lo <= v <= hi)
    return st.one_of(st.sampled_from([lo, hi]), st.floats(lo, hi), inside)


def _value(name):
    lo, hi, _ = RANGES[name]
    if name in ('mu', 'sigma'):         # ratios: log-uniform over the whole range
        return st.one_of(st.sampled_from([lo, hi, 1.0]),
                         st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e))
    return _magnitudes(lo, hi)


@st.composite
def any_parameters(draw, model=None):
    """Any parameter set that validate() accepts."""
    law = draw(st.sampled_from(LAW_NAMES))
    values = {name: draw(_value(name)) for name in RANGES
              if law == 'custom' or name not in ('rho', 'D_star')}
    return Parameters(model=model or draw(st.sampled_from(['two_mass', 'one_mass'])),
                      direction=draw(st.sampled_from(['forward_only', 'bidirectional'])),
                      law=law, **values).validate()


def _advance_within_budget(rig, tau_end):
    """Advance; check the work done; return the error it raised, if any."""
    before = rig.work
    error = None
    try:
        events = rig.advance(tau_end)
        assert rig.tau == tau_end
        assert all(math.isfinite(e.tau) and e.tau <= tau_end for e in events)
    except (WorkLimitExceeded, StateDiverged) as exc:
        error = exc
        assert exc.tau == rig.tau <= tau_end
    after = rig.work
    phases = after.phases - before.phases
    assert phases <= BUDGET
    # each finished phase starts one search (plus one left over from an earlier error), which
    # splits at most MAX_SPLITS intervals and raises at the next
    assert after.splits - before.splits <= (phases + 1) * (MAX_SPLITS + 1)
    assert after.scan_steps - before.scan_steps <= (phases + 1) * 2 * RESTART_STEPS
    snap = rig.snapshot()           # consistent where it stopped: finite, at its tau
    assert snap.tau == rig.tau
    assert all(math.isfinite(v) for v in snap.as_dict().values())
    return error


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _integrator(p, **options):
    """Return a HybridIntegrator of p, or None if its first phase's search ran out of splits."""
    try:
        return HybridIntegrator(p, max_phases=BUDGET, **options)
    except WorkLimitExceeded as exc:    # the bound cannot decide the first phase
        assert 'split' in str(exc) and exc.tau == 0.0
        return None


@SETTINGS
@given(st.data())
def test_every_advance_returns_or_stops_within_its_budget(data):
    p = data.draw(any_parameters(), 'parameters')
    rig = _integrator(p, audit_energy=data.draw(st.booleans(), 'audit'))
    assume(rig is not None)
    step = data.draw(st.sampled_from([0.01, 0.1, 1.0]), 'step')
    for k in range(1, 5):
        if _advance_within_budget(rig, rig.tau + step) is not None:
            break
    if rig.audit_energy:
        assert math.isfinite(rig.energy.residual)


@SETTINGS
@given(st.data())
def test_new_parameters_on_a_running_rig_cannot_hang_it(data):
    # what the live rig does: parameters set mid-run, then ticks
    p = data.draw(any_parameters(), 'before')
    q = data.draw(any_parameters(model=p.model), 'after')
    rig = _integrator(p, audit_energy=False)
    assume(rig is not None)
    assume(_advance_within_budget(rig, 0.5) is None)     # a rig running when q is set
    try:
        rig.set_parameters(q)
    except IntegrationError as exc:     # the new phase's search ran out of its budget
        assert isinstance(exc, WorkLimitExceeded) and exc.tau == rig.tau
    for k in range(1, 5):
        if _advance_within_budget(rig, rig.tau + 0.1) is not None:
            break


def test_a_minimum_whose_slopes_disagree_with_the_grid_is_still_decided():
    # Found by hypothesis: a drive reversing at |a| = 1e3 on a one-mass system with a light,
    # soft superstructure; the grid saw g' change sign in an interval, g's own g' did not.
    p = Parameters(model='one_mass', mu=1e-6, sigma=1e-6, D=1.0, v=-1e4, a=0.0, setpoint=5.0,
                   law='I')
    q = p.replace(D=0.0, a=-1e3, setpoint=-1e4)
    rig = HybridIntegrator(p, audit_energy=False, max_phases=BUDGET)
    assert _advance_within_budget(rig, 0.5) is None
    rig.set_parameters(q)
    for k in range(1, 5):
        assert _advance_within_budget(rig, 0.5 + 0.1 * k) is None


def test_a_phase_the_bound_cannot_decide_stops_with_a_clear_error():
    # Found by hypothesis: a harmonic drive of amplitude 1e4 a hair off the stiff mode's
    # frequency (sqrt(1 + sigma) = 1000.0005, alpha = 1000): particular and modal parts of the
    # sliding velocity cancel to 1e-3, so the |g''| bound is 1e9 times |g''| and the search
    # cannot clear the phase within its split budget.
    p = Parameters(mu=1.0, sigma=1e6, D=1.56e-4, v=1e4, a=-0.0385, u=1e4, alpha=1000.0,
                   setpoint=-1e4, law='IV', direction='bidirectional')
    with pytest.raises(WorkLimitExceeded, match='split') as err:
        HybridIntegrator(p)
    assert err.value.tau == 0.0


@pytest.mark.parametrize('D_star', [1.0, 10.0, 100.0])
def test_negative_damping_diverges_with_a_clear_error(D_star):
    # issue 10: law 'custom' with D* of 1, 10 or 100 set on a running rig hung it
    p = Parameters.paper(law='II')
    q = p.replace(D_star=D_star)
    rig = HybridIntegrator(p, audit_energy=True, max_phases=BUDGET)
    rig.advance(5.0)
    rig.set_parameters(q)
    error = None
    for k in range(1, 20001):
        error = _advance_within_budget(rig, 5.0 + 0.1 * k)
        if error is not None:
            break
    assert isinstance(error, StateDiverged) and 'diverges' in str(error)
    tau = error.tau
    # sliding grows as exp(growth_rate tau) from order one to 1e50, checked at phase ends
    # (at most GROWTH_PER_PHASE e-folds apart)
    rate = growth_rate(q)
    assert 0.8 * math.log(STATE_LIMIT) <= rate * (tau - 5.0) <= 1.2 * (
        math.log(STATE_LIMIT) + GROWTH_PER_PHASE)
    with pytest.raises(StateDiverged):          # consistent: the same error again, same tau
        rig.advance(tau + 1.0)
    assert rig.tau == tau
    rig.reset()                                 # and usable again from the start
    assert rig.tau == 0.0 and isinstance(rig.advance(1.0), list) and rig.tau == 1.0


# 0.1 tau of quiet sliding costs 0.1 * 2 sqrt((1 + sigma) / mu) / RESTART_STEPS phases: about
# 391 for (1e-6, 1e6), over a budget of 100; about 39 for (1e-5, 1e5), within it.
@pytest.mark.parametrize('mu, sigma, fits', [(1e-6, 1e6, False), (1e-5, 1e5, True)])
def test_stiff_parameters_exceed_a_real_time_budget_as_predicted(mu, sigma, fits):
    p = Parameters.paper(law='II', mu=mu, sigma=sigma)
    rate = work_per_tau(p)
    assert fastest_frequency(p) == pytest.approx(math.sqrt((1 + sigma) / mu), rel=1e-3)
    assert rate.scan_steps == pytest.approx(2 * fastest_frequency(p), rel=1e-9)
    assert rate.phases == pytest.approx(2 * math.sqrt((1 + sigma) / mu) / RESTART_STEPS,
                                        rel=1e-3)
    assert not rate.augmented
    budget = 100
    rig = HybridIntegrator(p, audit_energy=False, max_phases=budget)
    assert (0.1 * rate.phases <= budget) == fits
    if fits:
        rig.advance(0.1)
        assert rig.tau == 0.1 and rig.work.phases <= budget
    else:
        _exceeds_the_budget(rig, rate, budget)


def _exceeds_the_budget(rig, rate, budget):
    with pytest.raises(WorkLimitExceeded, match='phases') as err:
        rig.advance(0.1)
    assert rig.work.phases == budget and 0.0 < err.value.tau == rig.tau < 0.1
    # quiet sliding costs what work_per_tau says
    assert rig.tau * rate.phases == pytest.approx(budget, rel=0.05)
    rig.advance(0.1, max_phases=None)            # the same call without a budget
    assert rig.tau == 0.1


def test_a_run_interrupted_by_its_budget_goes_on_where_it_stopped():
    # catching WorkLimitExceeded and calling again gives the events of one uninterrupted call
    p = Parameters.paper(law='II')
    tau_stop = (0.15 * math.pi - p.v) / p.a
    whole = simulate(p, tau_stop + 400, dt=0, disturbances=[Stop(tau=tau_stop)])
    rig = HybridIntegrator(p, max_phases=2)
    events, interruptions = [], 0
    for mark, then in ((tau_stop, rig.stop_mass), (tau_stop + 400, None)):
        while True:
            try:
                events += rig.advance(mark)
                break
            except WorkLimitExceeded as exc:
                interruptions += 1
                events += exc.events
        if then:
            events += then()
    assert interruptions > 10
    assert [(e.kind, e.tau) for e in events] == [(e.kind, e.tau) for e in whole.events]
    assert rig.energy.relative_residual < 1e-8


def test_inputs_that_would_overflow_the_state_are_refused():
    rig = HybridIntegrator(Parameters.paper(law='II'))
    rig.advance(3.0)
    before = rig.snapshot()
    with pytest.raises(ValueError, match='impulse'):
        Impulse(d_xi2_dot=1e60).apply(rig)
    with pytest.raises(ValueError, match='setpoint'):
        rig.set_setpoint(1e5)
    assert rig.snapshot() == before
    rig.advance(4.0)
    assert np.isfinite(rig.snapshot().xi2_dot)

"""
Switching times of the core against the exact solution recomputed at 40 digits.

``oracles.high_precision`` chains the phase sequence the core reported (kinds and order) in
mpmath: each phase propagated exactly by the matrix exponential of the augmented linear system,
each switching time found by ``mpmath.findroot`` near the core's value, with a check that no
earlier switch was skipped.  The drive stop sits at the exact -v/a and each disturbance at its
exact tau, so the recomputation is the exact solution of the given (double) inputs.
"""

import math

from mpmath import mp, mpf
from oracles import scenarios as sc
from oracles.high_precision import MissedSwitch, recompute
import pytest
from stickslip_ros.core import simulate

PI = math.pi
TOL = 1e-10          # issue 2: switching points to 1e-10 in tau

SCENARIOS = [sc.FIG6['II'], sc.FIG7, sc.PERMANENT_SHORT, sc.FIG6['III'], sc.BIDIRECTIONAL,
             sc.KICKED_FORWARD]


def _core(scenario):
    return simulate(scenario.params, scenario.tau_end, dt=1.0,
                    disturbances=scenario.core_disturbances())


def _check(scenario, run):
    hp = recompute(scenario.params, run.events,
                   disturbance_taus=scenario.exact_disturbance_taus())
    errors = hp.errors(run.events)
    worst = max(range(len(errors)), key=errors.__getitem__)
    e = run.events[worst]
    assert errors[worst] < TOL, f'{e.kind} #{worst} at tau={e.tau}: off by {errors[worst]:.3g}'
    return hp


@pytest.mark.parametrize('scenario', SCENARIOS, ids=lambda s: s.name)
def test_switching_times_match_40_digit_recomputation(scenario):
    run = _core(scenario)
    assert len(run.stick_events) >= 20        # many stick phases
    hp = _check(scenario, run)
    # Each stick the core entered is admissible in the exact state (eq. 9): F > -1, and
    # |F| <= 1 in the bidirectional mode.
    bidirectional = scenario.params.direction == 'bidirectional'
    with mp.workdps(40):
        D = mpf(scenario.params.D)
        for e, z in zip(run.events, hp.states):
            if e.kind == 'stick':
                F = z[1] - z[0] - 2 * D * z[2]
                assert F > -1 and (F <= 1 or not bidirectional), (e.tau, float(F))


def test_section7_law_II_switching_times_match_40_digit_recomputation():
    """The 2400 pi permanent-disturbance run (section 7): 1e-10 over the whole run."""
    scenario = sc.section7('II')
    run = simulate(scenario.params, scenario.tau_end, dt=10.0)
    assert len(run.stick_events) > 90
    _check(scenario, run)


def test_disturbance_at_drive_velocity_is_at_the_exact_tau():
    scenario = sc.FIG6['II']
    run = _core(scenario)
    (stop,) = [e for e in run.events if e.kind == 'disturbance']
    exact = mpf(scenario.exact_disturbance_taus()[0])
    assert abs(mpf(stop.tau) - exact) < 1e-12


def test_recomputation_is_converged():
    """40 digits with grid step 0.25 equals 50 digits with step 0.15 far below 1e-10."""
    scenario = sc.FIG7
    run = _core(scenario)
    a = recompute(scenario.params, run.events, dps=40, step=0.25,
                  disturbance_taus=scenario.exact_disturbance_taus())
    b = recompute(scenario.params, run.events, dps=50, step=0.15,
                  disturbance_taus=scenario.exact_disturbance_taus())
    with mp.workdps(50):
        assert max(abs(x - y) for x, y in zip(a.taus, b.taus)) < mpf(10) ** -30


@pytest.mark.parametrize('step', [0.25, 2.0])
def test_recomputation_rejects_a_skipped_switch(step):
    """
    Drop the shortest stick phase from a valid event list: the exact chain must notice.

    With step 2.0 the skipped dip of xi2' below 0 lies inside one grid step, so only the
    search for a minimum between grid points can see it.
    """
    scenario = sc.FIG6['III']
    events = _core(scenario).events
    sticks = [(b.tau - a.tau, i) for i, (a, b) in enumerate(zip(events, events[1:]))
              if a.kind == 'stick' and b.kind == 'slip_forward' and i > 5]
    _, i = min(sticks)
    broken = events[:i] + events[i + 2:]             # skip one stick and its breakaway
    recompute(scenario.params, events, step=step,
              disturbance_taus=scenario.exact_disturbance_taus())
    with pytest.raises(MissedSwitch):
        recompute(scenario.params, broken, step=step,
                  disturbance_taus=scenario.exact_disturbance_taus())

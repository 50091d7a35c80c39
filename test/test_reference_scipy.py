"""
The core integrator against an independent scipy ``solve_ivp`` + events implementation.

The reference (``oracles.scipy_reference``) shares no code with the core.  The event sequence
(kinds, order, count, modes) must agree exactly.  Switching times can agree only as far as
scipy's own error allows: at rtol = 1e-12, atol = 1e-14 its local error on positions of order
|xi| <= 1e3 is ~1e-9, and against the 40-digit recomputation (test_high_precision.py) its
switching times on these runs are off by at most ~3e-9 (the largest: the law III kick scenario).
We therefore allow TOL_SCIPY = 2e-8, a margin of ~7 over scipy's measured error and still a
hundred times tighter than any mode change the comparison is meant to catch.
"""

import math

import numpy as np
from oracles import scenarios as sc
from oracles.high_precision import recompute
from oracles.scipy_reference import Groups, simulate_reference
import pytest
from stickslip_ros.core import LAWS, Parameters, simulate

PI = math.pi
RTOL, ATOL = 1e-12, 1e-14
TOL_SCIPY = 2e-8
# Samples are compared away from switching points only (a 1e-9 shift of a switch moves a
# sample across it); in between, both are the same smooth solution.
TOL_SAMPLES = 1e-7

SCENARIOS = [sc.FIG6['I'], sc.FIG6['II'], sc.FIG6['III'], sc.FIG6['IV'], sc.FIG7, sc.FIG8,
             sc.FIG11, sc.FIG13, sc.PERMANENT_SHORT, sc.BIDIRECTIONAL, sc.KICKED_FORWARD,
             sc.KICKED_BIDIRECTIONAL]


def _runs(scenario):
    core = simulate(scenario.params, scenario.tau_end, dt=0.05,
                    disturbances=scenario.core_disturbances())
    ref = simulate_reference(scenario.params, scenario.tau_end, dt=0.05,
                             disturbances=scenario.reference_disturbances(),
                             stop_at_drive_velocity=scenario.stop_at_drive_velocity,
                             rtol=RTOL, atol=ATOL)
    return core, ref


@pytest.mark.parametrize('scenario', SCENARIOS, ids=lambda s: s.name)
def test_event_sequence_and_times_agree_with_scipy(scenario):
    core, ref = _runs(scenario)
    got = [(e.kind, e.mode_before, e.mode_after) for e in core.events]
    want = [(e.kind, e.mode_before, e.mode_after) for e in ref.events]
    assert got == want
    assert sum(e.kind == 'stick' for e in core.events) >= 2
    taus_core = np.array([e.tau for e in core.events])
    taus_ref = np.array([e.tau for e in ref.events])
    assert np.max(np.abs(taus_core - taus_ref)) < TOL_SCIPY
    assert core.stick_events and len(core.stick_events) == ref.stick_count

    s, r = core.samples, ref
    np.testing.assert_array_equal(s.tau, r.tau)
    near = np.zeros(s.tau.shape, bool)
    for t in taus_ref:
        near |= np.abs(s.tau - t) < 1e-6
    far = ~near
    np.testing.assert_array_equal(s.mode[far], r.mode[far])
    for name in ('xi1_dot', 'xi2_dot', 'contact_force', 'eta_dot'):
        diff = np.abs(getattr(s, name)[far] - getattr(r, name)[far])
        assert np.max(diff) < TOL_SAMPLES, name
    # Positions grow with the drive; compare the spring stretches the physics depends on.
    for a, b in (('xi2', 'xi1'), ('xi1', 'eta')):
        diff = (getattr(s, a) - getattr(s, b)) - (getattr(r, a) - getattr(r, b))
        assert np.max(np.abs(diff[far])) < TOL_SAMPLES, f'{a} - {b}'


def test_section7_event_sequence_agrees_with_scipy():
    """
    Section 7, law IV, 2400 pi: the sequences agree, the times to 1e-6.

    Positions reach 3e4, so scipy at rtol 1e-10 is only good to ~1e-8 late in the run
    (measured against the 40-digit values: 6e-9 here, 6e-8 for law II, 7e-7 for law III).
    The events within 1e-9 of the end are left out: the drive stops at the last instant.
    """
    scenario = sc.section7('IV')
    core = simulate(scenario.params, scenario.tau_end, dt=10.0)
    ref = simulate_reference(scenario.params, scenario.tau_end, dt=10.0, rtol=1e-10,
                             atol=1e-12)
    inside = scenario.tau_end - 1e-9
    got = [e for e in core.events if e.tau < inside]
    want = [e for e in ref.events if e.tau < inside]
    assert [e.kind for e in got] == [e.kind for e in want]
    assert len(got) > 150
    assert max(abs(a.tau - b.tau) for a, b in zip(got, want)) < 1e-6


def test_scipy_reference_agrees_with_exact_recomputation():
    """The reference itself is right: its switching times converge to the 40-digit values."""
    scenario = sc.FIG6['II']
    ref = simulate_reference(scenario.params, scenario.tau_end, dt=1.0,
                             stop_at_drive_velocity=scenario.stop_at_drive_velocity,
                             rtol=1e-13, atol=1e-15)
    hp = recompute(scenario.params, ref.events,
                   disturbance_taus=scenario.exact_disturbance_taus())
    assert len(ref.events) > 50
    assert max(hp.errors(ref.events)) < 1e-9


@pytest.mark.parametrize('law', sorted(LAWS))
def test_reference_initial_state_is_eq_11(law):
    """The reference's own derivation from eq. (8) reproduces the printed eqs. (11)-(12)."""
    p = Parameters.paper(law=law)
    mu, sigma, D, Ds, rho, v, a = p.mu, p.sigma, p.D, p.D_star, p.rho, p.v, p.a
    xi1_0 = -((1 + mu) * a + rho - 2 * Ds * (v + 2 * Ds * a * (1 + sigma) / sigma)) / sigma
    xi2_0 = -(1 + sigma) / sigma * (
        (1 + sigma + mu) * a / (1 + sigma) + rho
        - 2 * Ds * (v + 2 * a * (Ds * (1 + sigma) / sigma - D * sigma / (1 + sigma))))
    g = Groups(p)
    q0, q1, q2 = g.trivial_solution()
    assert q0 == pytest.approx([xi1_0, xi2_0], abs=1e-12)
    assert q1 == pytest.approx([v + 2 * Ds * a / sigma, v + 2 * Ds * a * (1 + sigma) / sigma],
                               abs=1e-14)
    assert q2 == pytest.approx([a / 2, a / 2], abs=1e-15)
    # eq. (12): xi2P' - eta' = 2 (1 + sigma) D* a / sigma, zero for laws I and II
    assert q1[1] - v == pytest.approx(2 * (1 + sigma) * Ds * a / sigma, abs=1e-15)


def test_reference_is_not_fooled_by_the_zero_acceleration_breakaway():
    """With rho = 1, xi2'' = 0 at breakaway: the slide must not end where it starts."""
    scenario = sc.FIG6['III']
    ref = simulate_reference(scenario.params, scenario.tau_end, dt=1.0,
                             stop_at_drive_velocity=scenario.stop_at_drive_velocity)
    slides = [(a.tau, b.tau) for a, b in zip(ref.events, ref.events[1:])
              if a.kind == 'slip_forward' and b.kind == 'stick']
    assert len(slides) > 30
    assert min(b - a for a, b in slides) > 1e-3

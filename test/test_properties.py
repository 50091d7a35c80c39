"""
Property tests of the core over random parameters and disturbances (hypothesis).

For any admissible parameter set (the two-mass model or the one-mass model of Fig. 12;
system mu, sigma, D; drive v, a, u, alpha; friction law presets I-IV or a custom rho, D*; both
direction modes) and any few stops, velocity kicks, displacement kicks and new drive setpoints at
random times:

* while sticking xi2' = 0 and the passive force is admissible (eq. 9): F >= -1, and
  |F| <= 1 in the bidirectional mode (forward_only reports a stick beyond +1);
* while sliding the contact force follows the law, F = -rho sgn(xi2') + 2 D* xi2' (eq. 10);
* nothing is NaN; the energy audit closes to 1e-8 (on the compiled kernel and on the numpy
  path alike);
* advancing in many small steps gives the events and trajectory of one big step (1e-9), also
  across new parameters set mid-run (what the node does on a parameter change).
"""

import math

from hypothesis import example, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from stickslip_ros.core import (Displacement, HybridIntegrator, Impulse, Parameters, SAMPLE_FIELDS,
                                Setpoint, simulate, Stop)

EXAMPLES = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
F_TOL = 1e-9


@st.composite
def parameters(draw):
    """Random valid parameters with a drive stop between tau = 20 and 120."""
    law = draw(st.sampled_from(['I', 'II', 'III', 'IV', 'custom']))
    extra = {}
    if law == 'custom':
        extra = {'rho': draw(st.floats(0.3, 1.0)), 'D_star': draw(st.floats(-0.05, 0.05))}
    v = draw(st.floats(0.2, 2.0))
    stop_time = draw(st.floats(20.0, 120.0))
    return Parameters(model=draw(st.sampled_from(['two_mass', 'one_mass'])),
                      mu=draw(st.floats(0.5, 20.0)), sigma=draw(st.floats(0.5, 30.0)),
                      D=draw(st.floats(0.001, 0.1)), v=v, a=-v / stop_time,
                      u=draw(st.one_of(st.just(0.0), st.floats(0.0, 0.3))),
                      alpha=draw(st.floats(0.2, 2.0)), law=law,
                      direction=draw(st.sampled_from(['forward_only', 'bidirectional'])),
                      **extra).validate()


@st.composite
def scenarios(draw):
    """Parameters, a horizon and one to three disturbances (or setpoints) inside it."""
    p = draw(parameters())
    tau_end = p.stop_time + draw(st.floats(0.0, 20.0))
    tau = st.floats(1.0, tau_end - 1.0)
    kick = st.floats(-1.0, 1.0)
    shift = st.floats(-2.5, 2.5)       # beyond the static threshold: forces a slip or reversal
    # a new drive setpoint (a restart after the stop, a reversal where m may slide backwards)
    lowest = -1.0 if p.direction == 'bidirectional' else 0.0
    if p.model == 'one_mass':   # Fig. 12: m alone on the drive spring, no xi1 to kick
        kick1, shift1 = st.just(0.0), st.just(0.0)
    else:
        kick1, shift1 = kick, shift
    one = st.one_of(
        st.builds(lambda t: Stop(tau=t), tau),
        st.builds(Impulse, tau, kick1, kick),
        st.builds(Displacement, tau, shift1, shift),
        st.builds(Setpoint, tau, st.floats(lowest, 2.0)))
    disturbances = draw(st.lists(one, min_size=1, max_size=3))
    disturbances.sort(key=lambda d: d.tau)
    return p, tau_end, disturbances


def _stick_phases(run):
    """(start, end, inadmissible reported) of each stick phase of a run."""
    phases = []
    start, flagged = (0.0, False) if run.samples.mode[0] == 0 else (None, False)
    for e in run.events:
        if e.mode_after == 0 and e.mode_before != 0:
            start, flagged = e.tau, False
        elif e.kind == 'inadmissible_stick':
            flagged = True
        elif e.mode_before == 0 and e.mode_after != 0 and start is not None:
            phases.append((start, e.tau, flagged))
            start = None
    if start is not None:
        phases.append((start, math.inf, flagged))
    return phases


# A stiff, light superstructure (stick-phase frequency sqrt((1 + sigma)/mu) = 7.9) set ringing
# by a kick: found by hypothesis, kept so it always runs.
STIFF_KICKED = (Parameters(mu=0.5, sigma=30.0, D=0.0625, v=1.0, a=-0.05, law='I'), 20.0,
                [Impulse(1.0, 1.0, 0.0)])

# Law I without ripple slides with the drive (Fig. 4), so xi2' reaches 0 exactly at the drive
# stop: found by hypothesis (the event search met g(b) <= 0 on the grid, > 0 evaluated alone).
STOPS_WITH_THE_DRIVE = (Parameters(mu=16.3973134355427, sigma=16.3973134355427, D=0.001,
                                   v=0.98, a=-0.0098, u=0.0, alpha=2.0, law='I'), 100.0,
                        [Stop(tau=1.0)])

# Two stops at one tau, the second after advancing to where the first left the rig: the pair
# tau0 + s rounded (to even, at a tie) an ulp past the requested tau. Found by hypothesis.
TWO_STOPS_AT_ONE_TAU = (Parameters(mu=10.0, sigma=1.0, D=0.0625, v=1.0, a=-0.05, law='I'), 20.0,
                        [Stop(tau=1.7005448094170301), Stop(tau=18.145528798202715),
                         Stop(tau=18.145528798202715)])

# A null kick at an odd tau, then the run ends exactly at the drive stop, where m sticks: the
# batch split its samples at the rounded tau0 + s instead of the ramp's exact end.
KICKED_TO_THE_STOP = (Parameters(mu=1.0, sigma=2.0, D=0.0625, v=1.0, a=-0.04970759810119844,
                                 law='I'), 20.11764877401892,
                      [Impulse(1.4973425737763488, 0.0, 0.0)])


@pytest.mark.parametrize('compiled', [None, False], ids=['kernel', 'numpy_path'])
@EXAMPLES
@given(scenarios())
@example(STIFF_KICKED)
@example(TWO_STOPS_AT_ONE_TAU)
def test_stick_slip_invariants_and_energy(compiled, case):
    p, tau_end, disturbances = case
    run = simulate(p, tau_end, dt=0.05, disturbances=disturbances, compiled=compiled)
    s = run.samples
    assert s.tau[0] == 0.0 and s.tau[-1] <= tau_end < s.tau[-1] + 0.05 + 1e-9
    assert np.allclose(np.diff(s.tau), 0.05, rtol=0.0, atol=1e-9)
    for name in SAMPLE_FIELDS:
        assert np.all(np.isfinite(getattr(s, name))), name
    stick = s.mode == 0
    assert np.all(s.xi2_dot[stick] == 0.0)
    assert np.all(s.contact_force[stick] >= -1.0 - F_TOL)                       # eq. (9)
    if p.direction == 'bidirectional':
        assert np.all(s.contact_force[stick] <= 1.0 + F_TOL)
    else:
        # forward_only keeps a stick beyond +1 but must have reported it in that phase.
        for start, end, flagged in _stick_phases(run):
            inside = stick & (s.tau > start) & (s.tau < end)
            if np.any(s.contact_force[inside] > 1.0 + F_TOL):
                assert flagged, (start, end)
    slide = ~stick
    law = -p.rho * s.mode[slide] + 2.0 * p.D_star * s.xi2_dot[slide]           # eq. (10)
    assert np.allclose(s.contact_force[slide], law, rtol=0.0, atol=1e-12)
    assert np.all(s.xi2_dot[s.mode == 1] >= -1e-9)
    assert np.all(s.xi2_dot[s.mode == -1] <= 1e-9)
    for e in run.events:
        assert math.isfinite(e.tau) and 0.0 <= e.tau <= tau_end
        if e.kind == 'stick':
            assert e.snapshot.xi2_dot == 0.0
    assert run.energy.relative_residual <= 1e-8


def _advance_both(small, big, mark, rng, mean_step, snaps, parts):
    """Small: irregular ticks up to mark (snapshots kept); big: one call, sampled at the ticks."""
    ticks = []
    t = small.tau
    while True:
        t += rng.uniform(0.2, 1.8) * mean_step
        if t >= mark:
            break
        ticks.append(t)
    ticks.append(mark)
    events_small = []
    for t in ticks:
        events_small += small.advance(t)
        snaps.append(small.snapshot())
    events_big, samples = big.advance(mark, sample_at=np.array(ticks))
    parts.append(samples)
    return events_small, events_big


@EXAMPLES
@given(scenarios(), st.floats(0.05, 0.5), st.integers(0, 2 ** 32 - 1))
@example(STOPS_WITH_THE_DRIVE, 0.5, 0)
@example(KICKED_TO_THE_STOP, 0.5, 0)
def test_many_small_steps_equal_one_big_step(case, mean_step, seed):
    p, tau_end, disturbances = case
    rng = np.random.default_rng(seed)
    small = HybridIntegrator(p)
    big = HybridIntegrator(p)
    ev_small, ev_big, snaps, times = [], [], [], []
    marks = [d.tau for d in disturbances] + [tau_end]
    for i, mark in enumerate(marks):
        ev, ev2 = _advance_both(small, big, mark, rng, mean_step, snaps, times)
        ev_small += ev
        ev_big += ev2
        if i < len(disturbances):
            ev_small += disturbances[i].apply(small)
            ev_big += disturbances[i].apply(big)
    assert [e.kind for e in ev_small] == [e.kind for e in ev_big]
    for a, b in zip(ev_small, ev_big):
        assert abs(a.tau - b.tau) <= 1e-9
    got = np.array([[getattr(x, n) for n in ('xi1', 'xi2', 'xi1_dot', 'xi2_dot',
                                             'contact_force')] for x in snaps])
    want = np.concatenate([np.array([s.xi1, s.xi2, s.xi1_dot, s.xi2_dot, s.contact_force]).T
                           for s in times])
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-9
    assert small.stick_count == big.stick_count


@EXAMPLES
@given(parameters(), parameters(), st.floats(1.0, 100.0), st.floats(0.05, 0.5),
       st.integers(0, 2 ** 32 - 1))
def test_new_parameters_mid_run_are_tick_independent(p, q, tau_change, mean_step, seed):
    # What the node does when a parameter is set: the state is kept, the model goes on with q.
    q = q.replace(model=p.model)
    rng = np.random.default_rng(seed)
    small, big = HybridIntegrator(p), HybridIntegrator(p)
    ev_small, ev_big, snaps, parts = [], [], [], []
    for mark in (tau_change, tau_change + 60.0):
        ev, ev2 = _advance_both(small, big, mark, rng, mean_step, snaps, parts)
        ev_small += ev
        ev_big += ev2
        if mark == tau_change:
            ev_small += small.set_parameters(q)
            ev_big += big.set_parameters(q)
            changed = len(snaps)
    assert [e.kind for e in ev_small] == [e.kind for e in ev_big]
    assert any(e.kind == 'disturbance' and e.info['type'] == 'parameters' for e in ev_big)
    for a, b in zip(ev_small, ev_big):
        assert abs(a.tau - b.tau) <= 1e-9
    got = np.array([[x.xi1, x.xi2, x.xi2_dot, x.contact_force] for x in snaps])
    want = np.concatenate([np.array([s.xi1, s.xi2, s.xi2_dot, s.contact_force]).T
                           for s in parts])
    assert np.max(np.abs(got - want)) <= 1e-9
    for x in snaps[changed:]:       # q's friction law in force
        if x.mode == 0:
            assert x.xi2_dot == 0.0 and x.contact_force >= -1.0 - F_TOL
        else:
            law = -q.rho * x.mode + 2.0 * q.D_star * x.xi2_dot           # eq. (10)
            assert abs(x.contact_force - law) <= 1e-12


@given(parameters(), st.floats(1.0, 100.0),
       st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=6),
       st.booleans())
@EXAMPLES
def test_kicks_of_one_instant_together_equal_them_one_by_one(p, tau, kicks, compiled):
    # The rig applies the impulses queued in a row at a tick together (kick_all, one settle);
    # no time passes between them, so the motion must be that of the kicks one after another.
    if p.model == 'one_mass':
        kicks = [(0.0, d2) for _, d2 in kicks]
    together, one_by_one = (HybridIntegrator(p, compiled=compiled) for _ in range(2))
    for rig in (together, one_by_one):
        rig.advance(tau)
    events, refused = together.kick_all(kicks)
    assert refused == {}
    assert [e.info for e in events[:len(kicks)]] == [
        {'type': 'impulse', 'd_xi1_dot': d1, 'd_xi2_dot': d2} for d1, d2 in kicks]
    for d1, d2 in kicks:
        one_by_one.kick(d1, d2)
    for rig in (together, one_by_one):
        rig.advance(tau + 15.0)
    a, b = together.snapshot(), one_by_one.snapshot()
    assert a.mode == b.mode
    np.testing.assert_allclose([a.xi1, a.xi2, a.xi1_dot, a.xi2_dot, a.contact_force],
                               [b.xi1, b.xi2, b.xi1_dot, b.xi2_dot, b.contact_force],
                               rtol=1e-9, atol=1e-9)

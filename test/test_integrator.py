"""The exact hybrid integrator: invariants, switching logic, tick independence."""

import itertools
import math

import numpy as np
import pytest

from stickslip_ros.core import (HybridIntegrator, Impulse, Parameters, Perturbation, Setpoint,
                                simulate, STICK, Stop)

PI = math.pi


def fig6(law):
    """Sudden stop of m at eta0' = 0.15 pi (section 6)."""
    return simulate(Parameters.paper(law=law), 300 * PI + 60, dt=0.05,
                    disturbances=[Stop(drive_velocity=0.15 * PI)])


def test_many_small_steps_equal_one_big_step():
    p = Parameters.paper(law='II')
    grid = np.arange(0.0, 300 * PI + 30, 0.05)
    big = HybridIntegrator(p)
    tau_stop = (0.15 * PI - p.v) / p.a
    k = np.searchsorted(grid, tau_stop)
    ev_big, s1 = big.advance(tau_stop, sample_at=grid[:k])
    ev_big += big.stop_mass()
    ev2, s2 = big.advance(grid[-1], sample_at=grid[k:])
    ev_big += ev2
    small = HybridIntegrator(p)
    ev_small = []
    # ticks of 0.1 that do not line up with the output grid, the stop at the same tau
    ticks = list(np.arange(0.1, tau_stop, 0.1)) + [tau_stop]
    for t in ticks:
        ev_small += small.advance(t)
    ev_small += small.stop_mass()
    samples = []
    for t in np.arange(tau_stop + 0.1, grid[-1], 0.1).tolist() + [grid[-1]]:
        ev_small += small.advance(t)
        samples.append(small.snapshot())
    assert [e.kind for e in ev_big] == [e.kind for e in ev_small]
    assert len(ev_big) > 50
    assert max(abs(a.tau - b.tau) for a, b in zip(ev_big, ev_small)) < 1e-9
    ref = HybridIntegrator(p)
    ref.advance(tau_stop)
    ref.stop_mass()
    times = [s.tau for s in samples]
    _, exact = ref.advance(times[-1], sample_at=np.array(times))
    got = np.array([s.xi2_dot for s in samples])
    assert np.max(np.abs(got - exact.xi2_dot)) < 1e-9
    got_f = np.array([s.contact_force for s in samples])
    assert np.max(np.abs(got_f - exact.contact_force)) < 1e-9


@pytest.mark.parametrize('law', ['I', 'II', 'III', 'IV'])
def test_stick_and_slip_invariants(law):
    run = fig6(law)
    s = run.samples
    p = run.params
    stick = s.mode == 0
    assert stick.any() and (~stick).any()
    assert np.all(s.xi2_dot[stick] == 0.0)
    assert np.all(s.contact_force[stick] > -1 - 1e-9)        # eq. (9)
    slide = s.mode == 1
    assert np.all(s.xi2_dot[slide] >= -1e-12)
    law_force = -p.rho + 2 * p.D_star * s.xi2_dot[slide]     # eq. (10)
    assert np.max(np.abs(s.contact_force[slide] - law_force)) < 1e-12
    assert run.energy.relative_residual < 1e-8
    for name in ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force'):
        assert np.all(np.isfinite(getattr(s, name)))


def test_events_alternate_and_carry_exact_state():
    run = fig6('II')
    switching = [e for e in run.events if e.kind in ('stick', 'slip_forward')]
    kinds = [e.kind for e in switching]
    assert all(a != b for a, b in zip(kinds, kinds[1:]))
    for e in switching:
        if e.kind == 'stick':
            assert e.snapshot.xi2_dot == 0.0 and -1 < e.snapshot.contact_force < 1
        else:
            assert e.snapshot.contact_force == pytest.approx(-0.75)   # active force after
    # breakaway happens at the threshold -1 of the passive force
    rig = HybridIntegrator(Parameters.paper(law='II'))
    rig.advance(switching[0].tau - 1e-9)
    assert rig.snapshot().mode == 1


def test_drive_stops_and_holds_its_position():
    p = Parameters.paper(law='II')
    run = simulate(p, p.stop_time + 50, dt=0.5)
    s = run.samples
    after = s.tau > p.stop_time
    eta_stop = p.v * p.stop_time + p.a * p.stop_time ** 2 / 2
    assert np.allclose(s.eta[after], eta_stop, rtol=0, atol=1e-9)   # no jump back to 0
    assert np.all(s.eta_dot[after] == 0.0)
    stops = [e for e in run.events if e.kind == 'drive_stop']
    assert len(stops) == 1 and stops[0].tau == pytest.approx(p.stop_time, abs=1e-9)


@pytest.mark.parametrize('law', ['I', 'II'])
@pytest.mark.parametrize('direction', ['forward_only', 'bidirectional'])
def test_a_slide_that_stops_with_the_drive_reports_the_stop_and_the_stick(law, direction):
    # Without ripple, laws I and II slide with the drive (Fig. 4): xi2' reaches 0 exactly at
    # the stop, and rounding may put the zero a hair before or after the ramp's end.
    for mu, v, stop_time in itertools.product([0.5, 5.0, 16.3973134355427],
                                              [0.2, 0.98, 0.3 * PI, 1.7],
                                              [20.0, 47.3, 100.0, 117.0]):
        p = Parameters(mu=mu, sigma=mu, D=0.001, v=v, a=-v / stop_time, u=0.0, law=law,
                       direction=direction)
        case = (mu, v, stop_time)
        rig = HybridIntegrator(p)
        events = rig.advance(stop_time + 30.0)
        assert sorted(e.kind for e in events) == ['drive_stop', 'stick'], case
        assert all(abs(e.tau - stop_time) < 1e-9 for e in events), case
        assert not rig.drive.running and rig.mode == STICK, case
        assert rig.snapshot().xi2_dot == 0.0


def test_a_sample_at_the_ramps_end_shows_the_state_after_its_events():
    # Found by hypothesis: after a (null) kick at an odd tau the pair tau0 + s of the ramp's
    # end rounded past the exact end, so the batch put a sample at the drive stop (and the
    # stick there) into the slide before it, while ticking showed the stick.
    p = Parameters(mu=1.0, sigma=2.0, D=0.0625, v=1.0, a=-0.04970759810119844, law='I')
    runs = []
    for sampled in (True, False):
        rig = HybridIntegrator(p)
        rig.advance(1.4973425737763488)
        rig.kick(0.0, 0.0)
        if sampled:
            events, samples = rig.advance(p.stop_time, sample_at=[p.stop_time])
            runs.append((events, samples.mode[0], samples.contact_force[0]))
        else:
            events = rig.advance(p.stop_time)
            runs.append((events, rig.snapshot().mode, rig.snapshot().contact_force))
    for events, mode, force in runs:
        assert [(e.kind, e.tau) for e in events] == [('drive_stop', p.stop_time),
                                                     ('stick', p.stop_time)]
        assert mode == STICK and force > -1.0      # the passive force, not the sliding -rho
    assert runs[0][2] == pytest.approx(runs[1][2], abs=1e-12)


def test_advance_lands_exactly_on_the_requested_tau():
    # The node ticks at arbitrary times and applies disturbances between ticks: the rig must
    # report the tau it was asked for, accept it again, and stamp a disturbance with it.  A
    # phase that starts at an odd tau and runs long is where tau0 + s rounds off the target.
    rng = np.random.default_rng(7)
    rig = HybridIntegrator(Parameters.paper(law='II'))
    t = 1.7005448094170301
    rig.advance(t)
    rig.kick(d_xi2_dot=1e-3)
    for i in range(3000):
        before = t
        t += rng.uniform(0.0, 2.0) * 10.0 ** rng.uniform(-3.0, 0.0)
        assert all(before < e.tau <= t for e in rig.advance(t))
        assert rig.tau == t and rig.snapshot().tau == t
        if i % 100 == 0:
            assert rig.advance(t) == []
            kick = rig.kick(d_xi2_dot=1e-6)
            assert kick[0].kind == 'disturbance' and all(e.tau == t for e in kick)
            assert rig.tau == t


def test_setpoint_ramps_at_rate_a():
    p = Parameters.paper(law='II').replace(setpoint=0.3 * PI)   # constant drive velocity
    run = simulate(p, 600.0, dt=1.0, disturbances=[Setpoint(tau=100.0, velocity=0.5)])
    s = run.samples
    ramp = (s.tau > 100) & (s.tau < 100 + (0.3 * PI - 0.5) / 0.001 - 1)
    expected = 0.3 * PI - 0.001 * (s.tau[ramp] - 100)
    assert np.allclose(s.eta_dot[ramp], expected, atol=1e-12)
    assert np.all(s.eta_dot[s.tau < 100] == pytest.approx(0.3 * PI))
    assert any(e.kind == 'setpoint_reached' for e in run.events)
    assert s.eta_dot[-1] == pytest.approx(0.5)


def test_stop_disturbance_sticks_m_at_that_tau():
    run = fig6('II')
    tau_d = (0.15 * PI - run.params.v) / run.params.a
    dist = [e for e in run.events if e.kind == 'disturbance']
    assert dist[0].tau == pytest.approx(tau_d)
    first_stick = run.stick_events[0]
    assert first_stick.tau == dist[0].tau and first_stick.info['cause'] == 'stop'


def test_rho_one_breakaway_does_not_chatter():
    # Law I (rho = 1): zero acceleration at breakaway; each stick ends in one slip phase
    run = fig6('I')
    taus = [e.tau for e in run.events if e.kind in ('stick', 'slip_forward')]
    assert all(b - a > 1e-3 for a, b in zip(taus, taus[1:]))
    law3 = simulate(Parameters.paper(law='III'), 300 * PI + 20, dt=0.5,
                    perturbation=Perturbation(1e-4))
    taus = [e.tau for e in law3.events if e.kind in ('stick', 'slip_forward')]
    assert len(taus) > 10
    assert all(b - a > 1e-3 for a, b in zip(taus, taus[1:]))


def _kicked(kick):
    """
    Slide steadily at drive velocity 0.3, then kick M backwards at tau = 10.

    The coupling pulls xi2' down towards zero some time later (a smooth dip, not a jump).
    """
    p = Parameters.paper(law='II').replace(setpoint=0.3, a=0.0, v=0.3)
    rig = HybridIntegrator(p)
    rig.advance(10.0)
    rig.kick(d_xi1_dot=kick)
    return rig


def _min_velocity(kick):
    rig = _kicked(kick)
    _, s = rig.advance(20.0, sample_at=np.linspace(10.0, 20.0, 10001))
    i = int(np.argmin(s.xi2_dot))
    fine = np.linspace(s.tau[max(i - 1, 0)], s.tau[min(i + 1, len(s) - 1)], 20001)
    rig = _kicked(kick)
    rig.advance(fine[0])
    _, f = rig.advance(fine[-1], sample_at=fine)
    return f.xi2_dot.min()


def test_touch_of_zero_velocity_is_not_missed():
    def detects(kick):
        return any(e.kind in ('stick', 'touch') for e in _kicked(kick).advance(20.0))
    lo, hi = -0.2, -0.4
    assert not detects(lo) and detects(hi)
    for _ in range(55):      # bisection on the kick to the edge of detection
        mid = 0.5 * (lo + hi)
        if detects(mid):
            hi = mid
        else:
            lo = mid
    # just outside detection the exact sliding velocity dips to zero but not below:
    # a missed touch or double crossing would leave a negative minimum here
    v_min = _min_velocity(lo)
    assert -1e-13 <= v_min <= 1e-9


def test_double_crossing_inside_one_grid_interval_is_found():
    found = 0
    for kick in np.linspace(-0.2485, -0.2500, 21):   # around the edge near -0.2494
        rig = _kicked(float(kick))
        events = rig.advance(20.0)
        exact_hits = any(e.kind in ('stick', 'touch') for e in events)
        if not exact_hits:
            assert _min_velocity(float(kick)) > -1e-13
        found += exact_hits
    assert 0 < found < 21


def test_impulse_and_displacement_change_the_state():
    p = Parameters.paper(law='II')
    a = HybridIntegrator(p)
    a.advance(100.0)
    before = a.snapshot()
    a.kick(d_xi1_dot=0.1, d_xi2_dot=-0.05)
    after = a.snapshot()
    assert after.xi1_dot == pytest.approx(before.xi1_dot + 0.1)
    assert after.xi2_dot == pytest.approx(before.xi2_dot - 0.05)
    a.displace(d_xi1=0.2, d_xi2=-0.1)
    moved = a.snapshot()
    assert moved.xi1 == pytest.approx(after.xi1 + 0.2)
    assert moved.xi2 == pytest.approx(after.xi2 - 0.1)
    assert a.energy.relative_residual < 1e-8
    a.advance(200.0)
    assert a.energy.relative_residual < 1e-8


def test_bidirectional_reverses_and_forward_only_reports():
    # A large backward displacement of m while sticking: the spring pushes it backwards.
    base = Parameters.paper(law='II')
    fwd = HybridIntegrator(base)
    fwd.advance(base.stop_time + 50)
    assert fwd.mode == 0
    events = fwd.displace(d_xi2=3.0)        # passive force now about +2 > 1
    assert any(e.kind == 'inadmissible_stick' for e in events)
    assert fwd.mode == 0
    bi = HybridIntegrator(base.replace(direction='bidirectional'))
    bi.advance(base.stop_time + 50)
    events = bi.displace(d_xi2=3.0)
    assert bi.mode == -1 and any(e.kind == 'slip_backward' for e in events)
    events = bi.advance(base.stop_time + 100)
    s = bi.snapshot()
    assert s.mode == 0 and abs(s.contact_force) <= 1.0
    assert bi.energy.relative_residual < 1e-8


def test_one_mass_model_fig12():
    p = Parameters.paper(law='I', model='one_mass', u=0.1, v=0.3 * PI)
    run = simulate(p, p.stop_time + 50, dt=0.05)
    s = run.samples
    assert np.allclose(s.xi1, s.eta) and np.allclose(s.xi1_dot, s.eta_dot)
    assert len(run.stick_events) > 3
    stick = s.mode == 0
    assert np.all(s.contact_force[stick] >= -1 - 1e-9)
    # after the stop the passive force is constant (no mass M to vibrate, section 8)
    late = s.tau > p.stop_time + 1
    assert np.ptp(s.contact_force[late]) < 1e-12
    assert run.energy.relative_residual < 1e-8
    with pytest.raises(ValueError, match='xi1'):
        HybridIntegrator(p).kick(d_xi1_dot=1.0)


def test_bad_input_is_rejected():
    rig = HybridIntegrator(Parameters.paper())
    with pytest.raises(ValueError):
        rig.advance(math.nan)
    rig.advance(10.0)
    with pytest.raises(ValueError, match='backwards'):
        rig.advance(5.0)
    with pytest.raises(ValueError):
        rig.set_setpoint(math.inf)
    with pytest.raises(ValueError, match='rho'):
        rig.set_parameters(Parameters.paper().replace(rho=2.0))


def test_set_parameters_keeps_state():
    rig = HybridIntegrator(Parameters.paper(law='II'))
    rig.advance(100.0)
    before = rig.snapshot()
    rig.set_parameters(Parameters.paper(law='IV'))
    after = rig.snapshot()
    assert (after.xi1, after.xi2, after.xi2_dot) == pytest.approx(
        (before.xi1, before.xi2, before.xi2_dot))
    assert after.contact_force == pytest.approx(-0.75 + 2 * -0.02 * after.xi2_dot)


def test_impulse_disturbance_in_batch():
    run = simulate(Parameters.paper(law='II'), 400.0, dt=1.0,
                   disturbances=[Impulse(tau=100.0, d_xi2_dot=-0.2)])
    kicks = [e for e in run.events if e.kind == 'disturbance']
    assert kicks and kicks[0].info['type'] == 'impulse'
    assert run.energy.relative_residual < 1e-8


def test_augmented_exponential_agrees_with_modal_form():
    # The fallback for defective or resonant phases, forced on a regular case.
    p = Parameters.paper(law='II', u=0.1, v=0.06 * PI)    # the last 60 pi before the stop
    disturbances = [Stop(drive_velocity=0.03 * PI)]
    modal = simulate(p, p.stop_time + 10, dt=0.5, disturbances=disturbances)
    rig = HybridIntegrator(p, phase_method='augmented')
    tau_d = (0.03 * PI - p.v) / p.a
    grid = modal.samples.tau
    k = np.searchsorted(grid, tau_d)
    events, s1 = rig.advance(tau_d, sample_at=grid[:k])
    events += rig.stop_mass()
    more, s2 = rig.advance(grid[-1], sample_at=grid[k:])
    events += more
    assert [e.kind for e in events] == [e.kind for e in modal.events]
    assert max(abs(a.tau - b.tau) for a, b in zip(events, modal.events)) < 1e-8
    assert np.max(np.abs(np.concatenate([s1.xi2_dot, s2.xi2_dot]) - modal.samples.xi2_dot)) < 1e-8


@pytest.mark.parametrize('variant', [
    {'law': 'II', 'D': 1.5},                               # overdamped: real eigenvalues
    {'law': 'IV', 'model': 'one_mass'},                    # 2-state slip, state-free stick
    {'law': 'III', 'direction': 'bidirectional', 'u': 0.3},
])
def test_modal_real_form_agrees_with_augmented_exponential(variant):
    # The per-system map to a phase's real coefficients, against the independent augmented
    # exponential, on the branches of the modal form (complex or real modes, 2 or 4 states).
    p = Parameters.paper(**{'u': 0.1, **variant}, v=0.06 * PI)
    modal = simulate(p, p.stop_time + 30, dt=0.25)
    rig = HybridIntegrator(p, phase_method='augmented')
    events, samples = rig.advance(modal.samples.tau[-1], sample_at=modal.samples.tau)
    assert len(modal.events) > 10
    assert [e.kind for e in events] == [e.kind for e in modal.events]
    assert max(abs(a.tau - b.tau) for a, b in zip(events, modal.events)) < 1e-9
    for name in ('xi1', 'xi2', 'xi2_dot', 'contact_force'):
        assert np.max(np.abs(getattr(samples, name) - getattr(modal.samples, name))) < 1e-9


def test_undamped_resonance_is_integrated():
    # one-mass model, D = D* = 0: eigenvalues +-i, the harmonic at alpha = 1 resonates
    p = Parameters.paper(law='I', model='one_mass', D=0.0, u=0.05, alpha=1.0)
    run = simulate(p, p.stop_time + 20, dt=0.5)
    assert run.stick_events
    assert run.energy.relative_residual < 1e-8
    assert np.all(np.isfinite(run.samples.xi2_dot))


def test_harmonic_phase_angle_is_reduced_exactly():
    import mpmath as mp
    from stickslip_ros.core.double_double import phase_angle
    mp.mp.dps = 40
    rng = np.random.default_rng(1)
    worst = 0.0
    for hi, lo, alpha in zip(rng.uniform(0, 1e4, 300), rng.uniform(-1e-12, 1e-12, 300),
                             rng.uniform(0, 3, 300)):
        exact = (mp.mpf(alpha) * (mp.mpf(hi) + mp.mpf(lo))) % (2 * mp.pi)
        d = abs(exact - mp.mpf(phase_angle(alpha, (hi, lo))) % (2 * mp.pi))
        worst = max(worst, float(min(d, 2 * mp.pi - d)))
    assert worst < 1e-14      # the plain product alpha * tau is off by up to ~1e-12


def test_piecewise_outputs_equal_each_phase_evaluated_alone():
    # Sampling and the energy audit evaluate many phases in one vectorised pass; it must give
    # what each phase gives alone, for stick and slip systems and augmented phases mixed.
    from stickslip_ros.core.modal_phase import piecewise_outputs
    p = Parameters.paper(law='III', D=0.03, u=0.1, v=0.06 * PI)
    phases = []
    for method in ('auto', 'augmented'):
        rig = HybridIntegrator(p, phase_method=method)
        for k in range(1, 40):
            rig.advance(k * 1.7)
            phases.append(rig._phase)
    assert {len(ph.lam) for ph in phases if hasattr(ph, 'lam')} == {1, 2}   # stick and slip
    rng = np.random.default_rng(7)
    counts = rng.integers(0, 12, len(phases))
    counts[::5] = 0
    local = rng.uniform(0.0, 3.0, int(counts.sum()))
    together = piecewise_outputs(phases, local, counts)
    start = np.cumsum(counts) - counts
    alone = np.concatenate([ph.outputs(local[a:a + c]) for ph, a, c in zip(phases, start, counts)
                            if c], axis=1)
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-12)
    # On a uniform output grid (local times s0 + j * step in each phase) exp(lambda s) comes
    # from a table instead: the same values.
    step = 0.05
    local = np.concatenate([rng.uniform(0.0, step) + step * np.arange(c) for c in counts])
    together = piecewise_outputs(phases, local, counts, step=step)
    alone = np.concatenate([ph.outputs(local[a:a + c]) for ph, a, c in zip(phases, start, counts)
                            if c], axis=1)
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-12)


def test_grid_search_finds_the_same_switches_as_the_block_scan():
    # The modal fast path (tabulated basis, whole phase at once) against the generic scan.
    from stickslip_ros.core.root_search import first_event, first_event_on_grid
    from stickslip_ros.core.modal_phase import RESTART_STEPS
    p = Parameters.paper(law='III', D=0.03, u=0.1, v=0.06 * PI)
    rig = HybridIntegrator(p)
    found = 0
    for k in range(1, 120):
        rig.advance(k * 0.9)
        system, phase = rig._build(rig.mode, rig._x)
        funcs = [f for f, _ in rig._event_functions(rig.mode, phase)]
        length = RESTART_STEPS * system.grid_step
        fast = first_event_on_grid(funcs, system.scan_grid(RESTART_STEPS), length)
        slow = first_event(funcs, 0.0, length, system.grid_step)
        assert (fast is None) == (slow is None)
        if fast is not None:
            found += 1
            assert fast[1:] == slow[1:] and fast[0] == pytest.approx(slow[0], abs=1e-12)
    assert found > 50

"""
The features-only path against the numpy path: the same switching points, counts and samples.

``run_features`` keeps the compiled kernel's event rows as arrays; the reference is the numpy
path (``simulate(..., compiled=False)``) and its ``Event`` objects counted by
``studies.outcome.classify``.  Over random scenarios both give the same mode changes at times
within 1e-11, the same counts, the same samples; the stick arrays carry the paper's values
(eq. 6: breakaway at the static threshold; eq. 10: the slip force -rho at xi2' = 0).
"""

from dataclasses import astuple
import math

from hypothesis import assume, given, HealthCheck, settings, strategies as st
import numpy as np
from stickslip_ros.core import (HybridIntegrator, LAWS, Parameters, Perturbation, run_features,
                                simulate, SLIP_FORWARD, STICK, Stop)
from stickslip_ros.core.kernel import layout as L
from stickslip_ros.core.kernel.features import (COUNT_FORCED, COUNT_STICK, jump_on_trivial,
                                                rows_of_events)
from stickslip_ros.studies.outcome import classify, stick_stats
from stickslip_ros.studies.scenarios import load_scenario
from stickslip_ros.studies.sweep import evaluate_point, evaluate_point_events, RigCache
from test_properties import scenarios

EXAMPLES = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
TAU_TOL = 1e-11     # as test_kernel's SCENARIO_TAU_TOL


def _mode_changes(events):
    kinds = ('stick', 'slip_forward', 'slip_backward')
    return [(e.tau, e.mode_before, e.mode_after) for e in events
            if e.mode_before != e.mode_after and e.kind in kinds]


@EXAMPLES
@given(scenarios())
def test_features_and_numpy_path_give_the_same_switching_points(case):
    p, tau_end, disturbances = case
    reference = simulate(p, tau_end, dt=tau_end / 96, disturbances=disturbances, compiled=False)
    grid = reference.samples.tau
    features = run_features(p, tau_end, disturbances=disturbances, sample_at=grid)
    expected = _mode_changes(reference.events)
    taus, modes = features.switches()
    assert modes.tolist() == [after for _, _, after in expected]
    assert np.all(np.abs(taus - np.array([t for t, _, _ in expected])) <= TAU_TOL)
    want = classify(reference.events, p, 0.0, 0.05)
    got = stick_stats(features, p, 0.0, 0.05)
    assert (got.n_stick, got.n_forced, got.n_cycles, got.n_terminal, got.n_inadmissible,
            got.outcome) == (want.n_stick, want.n_forced, want.n_cycles, want.n_terminal,
                             want.n_inadmissible, want.outcome)
    instants = np.array([tau_end] + [e.tau for e in reference.events])
    clear = np.abs(grid[:, None] - instants[None, :]).min(axis=1) > 1e-9
    assert features.samples.tau.size == grid.size
    assert np.allclose(features.samples.xi2[clear], reference.samples.xi2[clear], atol=1e-9)
    assert np.array_equal(features.samples.mode[clear], reference.samples.mode[clear])


def test_stick_arrays_carry_the_thresholds_of_eqs_6_and_10():
    # law II (rho = 0.75) under the permanent disturbance of section 7: stick-slip from the
    # first vibrations on; each breakaway forward crosses F = -1 (eq. 6, static = 1), and the
    # slip after it starts at F = -rho + 2 D* xi2' with xi2' = 0 (eq. 10): -0.75
    p = Parameters.paper(law='II').replace(u=0.1, alpha=0.85)
    sticks = run_features(p, 300.0).sticks()
    ended = ~np.isnan(sticks['end'])
    assert ended.sum() >= 10
    assert np.all(sticks['end'][ended] > sticks['start'][ended])
    assert np.allclose(sticks['breakaway_force'][ended], -1.0, atol=1e-12)
    assert np.allclose(sticks['slip_force'][ended], -0.75, atol=1e-9)
    assert sticks['natural'].all()


def test_a_given_state_goes_on_from_where_the_integrator_is():
    p = Parameters.paper(law='III').replace(u=0.1, alpha=0.85)
    rig = HybridIntegrator(p, audit_energy=False)
    rig.advance(100.0)
    first = rig.tau
    features = run_features(p, 200.0, rig=rig, reset=False)
    whole = simulate(p, 200.0, dt=0, compiled=False)
    expected = [e for e in _mode_changes(whole.events) if e[0] > first]
    taus, modes = features.switches()
    assert modes.tolist() == [after for _, _, after in expected]
    assert np.all(np.abs(taus - np.array([t for t, _, _ in expected])) <= TAU_TOL)


def test_a_stop_is_a_forced_stick_and_counted_as_one():
    # Fig. 6's sudden stop at eta0' = 0.2 pi on law III: xi2' := 0 is the disturbance's stick
    p = Parameters.paper(law='III')
    stop = Stop(drive_velocity=0.2 * math.pi)
    features = run_features(p, p.stop_time, disturbances=[stop])
    rows = features.rows
    forced = rows[(rows[:, L.EV_AFTER] == STICK) & (rows[:, L.EV_BEFORE] != STICK)
                  & (rows[:, L.EV_CAUSE] != L.END_ZERO_VELOCITY)]
    assert forced.shape[0] == 1
    assert math.isclose(forced[0, L.EV_TAU], stop.time(p), rel_tol=0, abs_tol=1e-12)
    counts = features.counts(0.0, p.stop_time, 0.05, p.v, p.a, p.setpoint)
    assert counts[COUNT_FORCED] == 1
    assert counts[COUNT_STICK] >= 1


def test_rows_of_events_keep_times_modes_and_causes():
    p = Parameters.paper(law='III').replace(u=0.1, alpha=0.85)
    run = simulate(p, 60.0, dt=0, compiled=False)
    rows = rows_of_events(run.events)
    first = run.events[0]
    assert (rows[0, L.EV_TAU], rows[0, L.EV_BEFORE], rows[0, L.EV_AFTER]) == (
        first.tau, SLIP_FORWARD, STICK)
    assert rows[0, L.EV_CAUSE] == L.END_ZERO_VELOCITY
    assert rows[0, L.EV_KIND] == L.KIND_MODE


def test_sweep_points_give_what_the_event_objects_give():
    case = load_scenario('fig06_sudden_stop').cases[0]
    cache = RigCache()
    for eta0, d_star in ((0.05, -0.02), (0.2, 0.0), (0.27, 0.01)):
        point = {'eta0': eta0 * math.pi, 'D_star': d_star}
        got, want = (astuple(f(case, 'II', 0.05, point, cache))
                     for f in (evaluate_point, evaluate_point_events))
        # outcome and counts the same; onsets to the switching times' agreement (the
        # features path starts on the trivial solution at the stop: rounding apart)
        assert got[:4] == want[:4] and got[6:] == want[6:]
        for a, b in zip(got[4:6], want[4:6]):
            assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-10
        assert got[0] in ('sliding', 'stick_slip')


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(['I', 'II', 'III', 'IV']), st.floats(0.02, 0.28), st.floats(-0.03, 0.01))
def test_a_run_started_on_the_trivial_solution_switches_as_the_whole_run(law, eta0, d_star):
    # Fig. 6's sudden stop at eta0': up to it the run is eq. (11)'s polynomial (u = 0, no
    # perturbation), so starting there gives the whole run's switching points after it
    p = Parameters.paper(law=law).replace(D_star=d_star, rho=LAWS[law].rho)
    stop = Stop(drive_velocity=eta0 * math.pi)
    assume(0.0 < stop.time(p) < p.stop_time)
    rig = HybridIntegrator(p, audit_energy=False)
    assert jump_on_trivial(rig, stop.time(p))
    assert rig.tau == stop.time(p)
    skipped = run_features(p, p.stop_time, disturbances=[stop], skip_quiet=True)
    reference = simulate(p, p.stop_time, dt=0, disturbances=[stop], compiled=False)
    expected = _mode_changes(reference.events)
    taus, modes = skipped.switches()
    assert modes.tolist() == [after for _, _, after in expected]
    # the polynomial at tau ~ 900 and the phases followed to it differ by rounding of the
    # positions (~400, eps 1e-13 relative), which the stick-slip after it carries to 2e-11
    assert np.all(np.abs(taus - np.array([t for t, _, _ in expected])) <= 1e-10)


def test_no_jump_where_the_run_is_not_the_trivial_solution():
    # a harmonic drive (u > 0) or a perturbation put a homogeneous part into the run
    for p, perturbation in ((Parameters.paper(law='II').replace(u=0.1), None),
                            (Parameters.paper(law='III'), Perturbation(1e-6, 0))):
        rig = HybridIntegrator(p, perturbation=perturbation, audit_energy=False)
        assert not jump_on_trivial(rig, 100.0)
        assert rig.tau == 0.0

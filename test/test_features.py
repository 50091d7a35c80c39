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

from hypothesis import given, HealthCheck, settings
import numpy as np
from stickslip_ros.core import (HybridIntegrator, Parameters, run_features, simulate,
                                SLIP_FORWARD, STICK, Stop)
from stickslip_ros.core.kernel import layout as L
from stickslip_ros.core.kernel.features import COUNT_FORCED, COUNT_STICK, rows_of_events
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
        assert [None if x != x else x for x in got] == [None if x != x else x for x in want]
        assert got[0] in ('sliding', 'stick_slip')

"""
Scenario files and the paper's statements of sections 5-8, on the exact integrator.

Each scenario is run as shipped (config/scenarios) and its outcome compared with what the
paper says about the figure.  The outcome rule (forced and terminal sticks are not
stick-slip) is in stickslip_ros.studies.outcome and is tested on hand-made event sequences first.
"""

import math
import os

import numpy as np
import pytest
from stickslip_ros.core import (critical_damping, Event, growth_rate, is_stable, Parameters,
                                SLIP_FORWARD, Snapshot, STICK, Stop)
from stickslip_ros.studies.outcome import classify
from stickslip_ros.studies.runs import run_scenario
from stickslip_ros.studies.scenarios import (evaluate, list_scenarios, load_scenario,
                                             parse_scenario, ScenarioError)
from stickslip_ros.studies.sweep import evaluate_point
import yaml

PI = math.pi
SCENARIOS = list_scenarios()


def by_law(result, case=''):
    """Map law -> LawRun of one case."""
    return {r.law: r for r in result.runs if r.case.key == case}


@pytest.fixture(scope='module')
def results():
    """Every shipped scenario run once (samples every 0.5: the counts use exact events)."""
    return {os.path.basename(p)[:-5]: run_scenario(load_scenario(p), dt=0.5)
            for p in SCENARIOS}


# ------------------------------------------------------------------------------ the files

def test_every_figure_has_a_scenario():
    figures = set()
    for path in SCENARIOS:
        figures.update(load_scenario(path).figure_numbers)
    assert figures == set(range(3, 14))


@pytest.mark.parametrize('path', SCENARIOS, ids=os.path.basename)
def test_scenario_is_a_params_file_rcl_accepts(path):
    # rcl's own YAML parser (through rclpy.init) must take the file, and node 'rig' must
    # receive exactly the model parameters the study runs with.
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', path], context=context)
    try:
        node = Node('rig', context=context, automatically_declare_parameters_from_overrides=True)
        try:
            got = {name: p.value for name, p in node.get_parameters_by_prefix('').items()
                   if name in Parameters().as_dict()}
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()
    scenario = load_scenario(path)
    assert Parameters.from_dict(got).validate() == Parameters.from_dict(scenario.rig_parameters)
    assert set(got) == set(Parameters().as_dict())


def test_rig_node_starts_from_a_scenario_file():
    import rclpy
    from rclpy.context import Context

    from stickslip_ros.ros import rig_node

    path = load_scenario('fig08_law_iv_positive_slope').path
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', path, '-p', 'start_paused:=true'],
               context=context)
    try:
        node = rig_node.RigNode(context=context)
        try:
            values = {n: node.get_parameter(n).value for n in ('law', 'rho', 'D_star', 'v')}
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()
    assert values == {'law': 'custom', 'rho': 0.75, 'D_star': 0.02, 'v': 0.3 * PI}


def test_expressions():
    assert evaluate('0.15 pi') == pytest.approx(0.15 * PI)
    assert evaluate('stop - 300*pi + 60', stop=1000.0) == pytest.approx(1060.0 - 300 * PI)
    assert evaluate('-(2 + 1) / 3') == -1.0
    assert evaluate(2) == 2.0
    for bad in ('pi pi +', 'stop', '3 apples', '', '1e400', '1/0', '(1 + 2'):
        with pytest.raises(ValueError):
            evaluate(bad)


def _valid():
    with open(load_scenario('fig06_sudden_stop').path, encoding='utf-8') as f:
        return yaml.safe_load(f)


@pytest.mark.parametrize('edit, words', [
    (lambda d: d['rig']['ros__parameters'].update(mu=5), 'rig.mu'),
    (lambda d: d['rig']['ros__parameters'].update(friction=1.0), 'rig.friction'),
    (lambda d: d['rig']['ros__parameters'].update(law='V'), 'law'),
    (lambda d: d['study']['ros__parameters'].update(laws=['I', 'VI']), 'study.laws'),
    (lambda d: d['study']['ros__parameters']['expect'].update(II='chaos'), 'expect.II'),
    (lambda d: d['study']['ros__parameters'].update(window=['stop', '0']), 'window'),
    (lambda d: d['study']['ros__parameters'].update(window=[0.0, 'stop + 1']), 'ROS'),
    (lambda d: d['study']['ros__parameters'].update(colour='red'), 'study.colour'),
    (lambda d: d['study']['ros__parameters']['disturbance'].update(type='kick'), 'type'),
    (lambda d: d['study']['ros__parameters']['disturbance'].update(drive_velocity='2 pi'),
     'outside'),
    (lambda d: d.update(extra={}), 'extra'),
    (lambda d: d.update(study={'figure': '6'}), 'ros__parameters'),
])
def test_invalid_scenarios_are_refused_with_the_key(edit, words):
    data = _valid()
    edit(data)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, 'x.yaml')
    message = str(info.value)
    assert words in message and message.startswith('x.yaml') and '\n' not in message


def test_unknown_scenario_names_the_known_ones():
    with pytest.raises(ScenarioError, match='fig06_sudden_stop'):
        load_scenario('fig99')


@pytest.mark.parametrize('name', ['/nonexistent.yaml', 'no/such/dir/fig06.yaml',
                                  'missing.yml'])
def test_a_missing_scenario_file_is_no_such_file(name):
    with pytest.raises(ScenarioError) as info:
        load_scenario(name)
    assert str(info.value) == f'{name}: no such file'


def test_a_shipped_scenario_is_found_by_its_file_name_too():
    assert load_scenario('fig06_sudden_stop.yaml').name == 'fig06_sudden_stop'


@pytest.mark.parametrize('edit, words', [
    (lambda d: d.update(panels={'xi2_dot': 'a', 'contact_force': 'a'}), 'distinct'),
    (lambda d: d.update(panels={'eta': 'a'}), 'study.panels'),
    (lambda d: d.update(extra_quantities=['xi2_dot']), 'must not repeat'),
    (lambda d: d.update(captions={'xi2_dot': 3}), 'study.captions'),
    (lambda d: d['cases'].update(b={'reference': 'yes'}), 'reference'),
])
def test_invalid_figure_layouts_are_refused(edit, words):
    data = _valid()
    study = data['study']['ros__parameters']
    study['cases'] = {'a': {'title': 'one'}}
    edit(study)
    with pytest.raises(ScenarioError, match=words):
        parse_scenario(data, 'x.yaml')


def test_fig11_panels_are_one_run_and_the_reference_is_marked():
    scenario = load_scenario('fig11_coulomb_large_deceleration')
    assert scenario.panels == {'xi2_dot': 'a', 'contact_force': 'b'}
    assert [c.reference for c in scenario.cases] == [False, True]
    assert [c.key for c in scenario.paper_cases] == ['paper']
    assert scenario.cases[1].label.startswith('reference run (not in the paper)')


# -------------------------------------------------------------------- the outcome rule

def _event(tau, kind, before, after, cause=None):
    snap = Snapshot(tau, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, after)
    return Event(tau, kind, before, after, snap, {} if cause is None else {'cause': cause})


def _stick(tau, cause='zero_velocity'):
    return _event(tau, 'stick', SLIP_FORWARD, STICK, cause)


def _slip(tau):
    return _event(tau, 'slip_forward', STICK, SLIP_FORWARD, 'breakaway_forward')


P = Parameters.paper(law='II')      # drive stops at 300 pi = 942.48


def test_rule_natural_stick_that_breaks_away_is_stick_slip():
    s = classify([_stick(500.0), _slip(501.0)], P, 0.0, 0.05)
    assert (s.outcome, s.n_stick, s.n_cycles, s.tau_first) == ('stick_slip', 1, 1,
                                                               500.0 - P.stop_time)


def test_rule_forced_stick_alone_is_sliding():
    s = classify([_stick(500.0, cause='stop'), _slip(501.0)], P, 0.0, 0.05)
    assert (s.outcome, s.n_stick, s.n_forced, s.n_cycles) == ('sliding', 1, 1, 0)
    assert math.isnan(s.tau_first)


def test_rule_terminal_sticks_and_sticks_at_the_stop_are_not_stick_slip():
    # 5 % of v = 0.047: the drive gets there 47 tau before the stop
    tau_s = P.stop_time
    events = [_stick(tau_s - 20.0), _slip(tau_s - 19.0), _stick(tau_s)]
    s = classify(events, P, 0.0, 0.05)
    assert (s.outcome, s.n_stick, s.n_terminal) == ('sliding', 1, 1)
    assert classify(events, P, 0.0, 0.01).outcome == 'stick_slip'


def test_rule_stick_still_open_at_the_stop_is_no_cycle():
    s = classify([_stick(800.0)], P, 0.0, 0.05)
    assert (s.n_stick, s.n_cycles, s.outcome) == (1, 0, 'sliding')


def test_rule_counts_only_inside_the_window():
    events = [_stick(100.0), _slip(101.0), _stick(800.0), _slip(801.0)]
    assert classify(events, P, 0.0, 0.05).n_stick == 2
    assert classify(events, P, 500.0, 0.05).n_stick == 1


# --------------------------------------------------------------- sections 5-8 of the paper

def test_fig3_drive_velocity_with_and_without_the_harmonic(results):
    runs = by_law(results['fig03_drive'], 'a')['I'], by_law(results['fig03_drive'], 'b')['I']
    for r in runs:
        p, s = r.params, r.run.samples
        before = s.tau < p.stop_time
        expected = p.v + p.a * s.tau[before] + p.u * p.alpha * np.cos(p.alpha * s.tau[before])
        assert np.max(np.abs(s.eta_dot[before] - expected)) < 1e-9
        assert np.all(s.eta_dot[s.tau > p.stop_time] == 0.0)
    assert runs[0].params.u == 0.0 and runs[1].params.u == 0.1


def test_fig4_laws_I_II_IV_slide_up_to_the_stop_and_III_stick_slips(results):
    runs = by_law(results['fig04_05_undisturbed'])
    for law in ('I', 'II', 'IV'):
        s = runs[law].stats
        assert s.n_stick == 0 and s.outcome == 'sliding', law
    s = runs['III'].stats
    assert s.outcome == 'stick_slip'
    assert is_stable(Parameters.paper(law='II')) and not is_stable(Parameters.paper(law='III'))
    # the onset lies inside the plotted window, well before the stop
    assert -300 * PI < s.tau_first < -30 * PI


def test_fig4_stable_laws_stay_sliding_under_the_same_perturbation(results):
    # "stable in the small": the seeded kick that makes law III stick-slip dies out for the
    # other laws (no stick-slip cycle; at most the mass comes to rest with the drive).
    case = load_scenario('fig04_05_undisturbed').cases[0]
    from stickslip_ros.core import simulate
    for law in ('I', 'II', 'IV'):
        run = simulate(case.parameters(law), case.tau_end, dt=0.0,
                       perturbation=case.perturbation, audit_energy=False)
        s = classify(run.events, run.params, 0.0, 0.05)
        assert s.n_cycles == 0 and s.outcome == 'sliding', law


def test_fig5_contact_force_active_while_sliding_then_passive(results):
    for law, r in by_law(results['fig04_05_undisturbed']).items():
        if law == 'III':
            continue
        p, s = r.params, r.run.samples
        before = s.tau < p.stop_time - 1e-6
        assert np.all(s.mode[before] == SLIP_FORWARD)
        np.testing.assert_allclose(s.contact_force[before],
                                   -p.rho + 2 * p.D_star * s.xi2_dot[before], atol=1e-12)
        # m comes to rest with the drive (law IV: a moment later, D* < 0) and stays stuck
        (rest,) = [e for e in r.run.events if e.kind == 'stick']
        assert 0.0 <= rest.tau - p.stop_time < 0.1
        if p.D_star == 0.0:
            # the jump from active to passive: the inertia term of the decelerated sliding
            # drops out, F = -rho - a (eqs. 8 and 10 with xi2' = xi1' = 0)
            assert rest.snapshot.contact_force == pytest.approx(-p.rho - p.a, abs=1e-9)
        rest = rest.tau
        after = s.tau > rest
        assert np.all(s.mode[after] == STICK)
        assert np.all(np.abs(s.contact_force[after]) < 1.0)


def test_fig6_sudden_stop_laws_II_III_stick_slip_I_IV_slide(results):
    runs = by_law(results['fig06_sudden_stop'])
    assert {law: r.stats.outcome for law, r in runs.items()} == {
        'I': 'sliding', 'II': 'stick_slip', 'III': 'stick_slip', 'IV': 'sliding'}
    # permanent stick-slip, not a single bounce: many cycles from the disturbance on
    for law in ('II', 'III'):
        assert runs[law].stats.n_cycles >= 20
        assert runs[law].stats.tau_first < -100 * PI
    # the forced first stick (rho = 0.75) is not counted as stick-slip
    assert runs['IV'].stats.n_forced == 1 and runs['IV'].stats.n_cycles == 0


def test_fig6_larger_eta0_removes_stick_slip_for_law_II():
    case = load_scenario('fig06_sudden_stop').cases[0]
    low = evaluate_point(case, 'II', 0.05, {'eta0': 0.15 * PI})
    high = evaluate_point(case, 'II', 0.05, {'eta0': 0.2 * PI})
    assert (low.outcome, high.outcome) == ('stick_slip', 'sliding')
    assert low.n_cycles >= 20 and high.n_cycles == 0


def test_fig7_lower_eta0_gives_stick_slip_for_law_IV(results):
    r = by_law(results['fig07_law_iv_low_velocity'])['IV']
    assert r.case.disturbance == Stop(drive_velocity=pytest.approx(0.08 * PI))
    assert r.stats.outcome == 'stick_slip' and r.stats.n_cycles >= 10


def test_fig8_positive_slope_law_IV_stick_slips_like_fig7(results):
    r = by_law(results['fig08_law_iv_positive_slope'])['custom']
    assert (r.params.rho, r.params.D_star) == (0.75, 0.02)
    assert r.stats.outcome == 'stick_slip' and r.stats.n_cycles >= 10


def test_fig9_10_permanent_disturbance_every_law_about_the_same_stick_count(results):
    result = results['fig09_10_permanent']
    runs = by_law(result)
    assert all(r.stats.outcome == 'stick_slip' for r in runs.values())
    (check,) = result.group_checks
    # tolerance 25 % of the four-law mean (scenario file): the onset differs between laws
    # (the sliding damping 2(D - D*) sets the forced amplitude), the count per cycle does not
    assert check.tolerance == 0.25 and check.agrees
    counts = [r.stats.n_stick for r in runs.values()]
    assert min(counts) >= 50
    # Coulomb's law is no longer an exception
    assert runs['I'].stats.n_cycles >= 50


def test_fig11_large_deceleration_removes_the_coulomb_exception(results):
    result = results['fig11_coulomb_large_deceleration']
    a, b = by_law(result, 'paper')['I'], by_law(result, 'reference')['I']
    assert a.params.a == -0.01 and b.params.a == -0.001
    assert a.stats.outcome == 'stick_slip' and a.stats.n_cycles >= 3
    assert b.stats.outcome == 'sliding'


def test_fig11_is_the_slow_drive_scaled_so_coulomb_stick_slips_at_low_eta0_too():
    # Not the paper's reading, and reported as such: for R_S = R_D (law I) no force scale is
    # left in the disturbed motion, which is homogeneous in (eta0', a) at fixed eta0'/|a|.
    # Fig. 11 (a = -0.01, eta0' = 0.5 pi) is the paper's drive a = -0.001 with eta0' =
    # 0.05 pi, velocities and F + 1 ten times larger, so section 6's "except Coulomb's law"
    # cannot hold at low eta0'.
    from stickslip_ros.core import simulate
    fig11 = simulate(Parameters.paper(law='I', a=-0.01, v=3 * PI), 300 * PI + 60, dt=0.5,
                     disturbances=[Stop(drive_velocity=0.5 * PI)])
    slow = simulate(Parameters.paper(law='I'), 300 * PI + 60, dt=0.5,
                    disturbances=[Stop(drive_velocity=0.05 * PI)])
    np.testing.assert_allclose(fig11.samples.xi2_dot, 10 * slow.samples.xi2_dot, atol=1e-9)
    np.testing.assert_allclose(fig11.samples.contact_force + 1,
                               10 * (slow.samples.contact_force + 1), atol=1e-9)
    s = classify(slow.events, slow.params, 0.0, 0.05)
    assert s.outcome == 'stick_slip' and s.n_cycles >= 3


def test_fig12_one_mass_stick_slip_and_constant_passive_force_after_the_stop(results):
    one = by_law(results['fig12_one_mass'])['I']
    two = by_law(results['fig09_10_permanent'])['I']
    assert one.params.model == 'one_mass' and one.stats.outcome == 'stick_slip'
    spread = {}
    for name, r in (('one', one), ('two', two)):
        s = r.run.samples
        last = max(e.tau for e in r.run.events)
        after = s.tau > last
        assert np.all(s.mode[after] == STICK) and after.sum() > 10
        spread[name] = float(np.ptp(s.contact_force[after]))
    # "constant passive contact forces after the stop, because the damped vibration of mass
    # M does no longer exist"; with M the passive force keeps oscillating
    assert spread['one'] < 1e-12 < 1e-3 < spread['two']


def test_fig13_law_III_at_D_003_is_stable_and_behaves_like_the_other_laws(results):
    assert critical_damping(0.02) == pytest.approx(0.0277, rel=0.01)
    assert growth_rate(Parameters.paper(law='III', D=0.03)) < 0.0
    result = results['fig13_law_iii_damped']
    a, b, c = (by_law(result, key)['III'] for key in 'abc')
    assert a.case.perturbation is not None      # the kick of Fig. 4 is there, and decays
    assert a.stats.outcome == 'sliding' and a.stats.n_cycles == 0
    assert b.stats.outcome == 'stick_slip' and c.stats.outcome == 'stick_slip'


def test_every_scenario_agrees_with_the_paper(results):
    disagreements = [(name, r.case.key, r.law, r.stats.outcome)
                     for name, res in results.items() for r in res.runs if r.agrees is False]
    assert disagreements == []

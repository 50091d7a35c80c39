"""
The rig controller (stickslip_ros.rig.controller): what each input means, without ROS.

Expected trajectories come from the batch integrator (``simulate``) with the same disturbances
at the tick boundaries, so each test checks the controller against the core, not against
itself.
"""

import json
import math

import numpy as np
import pytest

from stickslip_ros.core import (Displacement, Impulse, Parameters, Perturbation, Setpoint,
                                simulate, Stop, work_per_tau)
from stickslip_ros.rig.controller import (KICK_GROUP, MAX_PHASES_PER_SECOND, realtime_reason,
                                          RigController)
from stickslip_ros.rig.events import (event_from_dict, event_records, events_text, FaultEvent,
                                      ModelEvent, MotionEvent, PauseEvent, RejectedEvent,
                                      ResetEvent, TimingEvent)
from stickslip_ros.rig.inputs import (Disturb, Pause, Reject, Reset, SetParameters,
                                      SetPerturbation, SetTiming, Source)

PAPER = Parameters.paper(law='II')
DTAU = 2.0


def make(params=PAPER, **options):
    return RigController(params, DTAU, tick_rate=50.0, **options)


def state(snapshot):
    return np.array([snapshot.xi1, snapshot.xi2, snapshot.xi1_dot, snapshot.xi2_dot,
                     snapshot.contact_force])


def batch_state(run, i):
    s = run.samples
    return np.array([s.xi1[i], s.xi2[i], s.xi1_dot[i], s.xi2_dot[i], s.contact_force[i]])


def kinds(result):
    return [e.kind for e in result.events]


def test_ticks_follow_the_grid_and_equal_the_batch_run():
    rig = make()
    taus = [rig.tick().tau for _ in range(5)]
    assert taus == [DTAU * k for k in range(1, 6)]
    # A late tick catches up: three grid steps in one tick.
    result = rig.tick(3)
    assert result.index == 8 and result.tau == 8 * DTAU
    run = simulate(PAPER, 8 * DTAU, dt=DTAU)
    np.testing.assert_allclose(state(result.snapshot), batch_state(run, 8), rtol=0, atol=1e-12)


def test_inputs_apply_at_the_tick_boundary_in_arrival_order():
    # stop then kick differs from kick then stop: the order must be the arrival order.
    for first, second in ((Stop(), Impulse(d_xi2_dot=0.3)), (Impulse(d_xi2_dot=0.3), Stop())):
        rig = make()
        rig.tick(2)
        rig.submit(Disturb(first))
        rig.submit(Disturb(second))
        result = rig.tick(3)
        applied = [e.info['type'] for e in result.events if e.kind == 'disturbance']
        assert applied == [first.kind, second.kind]
        assert all(e.tau == 2 * DTAU for e in result.events if e.kind == 'disturbance')
        run = simulate(PAPER, 5 * DTAU, dt=DTAU, disturbances=[
            type(first)(**{**first.__dict__, 'tau': 2 * DTAU}),
            type(second)(**{**second.__dict__, 'tau': 2 * DTAU})])
        np.testing.assert_allclose(state(result.snapshot), batch_state(run, 5), rtol=0,
                                   atol=1e-12)
        assert rig.counts['inputs_applied'] == 2


def test_a_setpoint_equal_to_the_current_one_is_applied_and_counted():
    rig = make()
    rig.tick()
    rig.submit(Disturb(Setpoint(velocity=PAPER.setpoint)))
    result = rig.tick()
    assert [e.info.get('type') for e in result.events] == ['setpoint']
    assert rig.counts['inputs_applied'] == 1


def test_a_source_is_reported_with_the_tau_it_took_effect_at():
    rig = make()
    rig.tick(3)
    source = Source('~/disturbance/impulse', b'\x00', 123)
    rig.submit(Disturb(Impulse(d_xi2_dot=0.1), source))
    result = rig.tick()
    assert result.applied == [(source, 3 * DTAU)]
    disturbance, = [e for e in result.events if e.kind == 'disturbance']
    assert disturbance.input_topic == '~/disturbance/impulse'


@pytest.mark.parametrize('disturbance, words', [
    (Impulse(d_xi2_dot=math.nan), 'not finite'),
    (Impulse(d_xi2_dot=1e5), 'exceeds the input limit'),
    (Displacement(d_xi1=math.inf), 'not finite'),
])
def test_bad_inputs_are_refused_with_the_reason_and_change_nothing(disturbance, words):
    rig = make()
    rig.tick()
    before = state(rig.tick().snapshot)
    rig.submit(Disturb(disturbance))
    result = rig.tick(0)
    rejected, = [e for e in result.events if isinstance(e, RejectedEvent)]
    assert words in rejected.reason and rejected.input == disturbance.kind
    np.testing.assert_array_equal(state(result.snapshot), before)
    assert rig.counts['inputs_rejected'] == 1 and rig.counts['inputs_applied'] == 0


def test_a_kick_on_mass_M_of_the_one_mass_model_is_refused():
    rig = make(PAPER.replace(model='one_mass'))
    rig.submit(Disturb(Impulse(d_xi1_dot=0.1)))
    rejected, = [e for e in rig.tick().events if isinstance(e, RejectedEvent)]
    assert 'one-mass' in rejected.reason
    rig.submit(Reject('impulse', 'malformed message: short'))
    assert [e.reason for e in rig.tick().events] == ['malformed message: short']
    assert rig.counts['inputs_rejected'] == 2


def test_a_reset_restarts_at_zero_with_the_start_setpoint_and_the_new_perturbation():
    rig = make()
    rig.submit(Disturb(Setpoint(velocity=0.5)))
    rig.tick(4)
    assert rig.params.setpoint == 0.5
    rig.submit(SetPerturbation(Perturbation(size=1e-3, seed=7)))
    result = rig.tick()          # the perturbation waits for the reset
    assert not any(e.info.get('type') == 'perturbation' for e in result.events
                   if isinstance(e, MotionEvent))
    rig.submit(Reset())
    result = rig.tick(5)         # a restart holds at tau = 0 for this tick
    reset = result.events[0]
    assert isinstance(reset, ResetEvent) and reset.tau_before == 5 * DTAU
    assert reset.setpoint == PAPER.setpoint and reset.perturbation == {'size': 1e-3, 'seed': 7}
    assert [e.info.get('type') for e in result.events[1:]] == ['perturbation']
    assert result.tau == 0.0 and result.index == 0 and rig.params.setpoint == PAPER.setpoint
    result = rig.tick(2)
    run = simulate(PAPER, 2 * DTAU, dt=DTAU, perturbation=Perturbation(size=1e-3, seed=7))
    np.testing.assert_allclose(state(result.snapshot), batch_state(run, 2), rtol=0, atol=1e-12)


def test_parameter_changes_keep_the_state_a_model_change_restarts():
    rig = make()
    rig.tick(2)
    rig.submit(SetParameters(PAPER.replace(law='IV')))
    result = rig.tick()
    change, = [e for e in result.events if e.kind == 'disturbance']
    assert change.info['changed'] == {'law': 'IV', 'D_star': -0.02}
    rig.submit(SetParameters(changed={'D': 0.05}))      # relative to what is in force
    rig.tick()
    assert rig.params == PAPER.replace(law='IV', D=0.05)
    rig.submit(SetParameters(rig.params.replace(model='one_mass')))
    result = rig.tick(3)
    model = result.events[0]
    assert isinstance(model, ModelEvent) and model.parameters['model'] == 'one_mass'
    assert result.tau == 0.0 and rig.counts['parameter_changes'] == 3


def test_a_new_timing_starts_its_grid_at_the_present_tau_and_pausing_leaves_it_alone():
    rig = make()
    rig.tick(3)
    rig.submit(SetTiming(0.5, 200.0, 1.0))
    result = rig.tick(2)
    timing = result.timing
    assert isinstance(timing, TimingEvent) and timing.tau == 3 * DTAU
    assert result.tau == 3 * DTAU + 2 * 0.5
    rig.submit(Pause(True))
    result = rig.tick(4)
    assert result.paused and result.tau == 3 * DTAU + 1.0
    assert isinstance(result.events[0], PauseEvent)
    stepped = rig.tick(1, while_paused=True)          # ~/step
    assert stepped.tau == rig.grid.tau(3) == 7.5
    rig.submit(Pause(False))
    assert rig.tick(2).tau == rig.grid.tau(5)


def test_the_input_budget_defers_the_rest_in_order():
    rig = make(input_share=0.0)                      # one input (or group of kicks) per tick
    for k in range(3):
        rig.submit(Disturb(Displacement(d_xi2=0.01 * (k + 1))))
    moves = []
    for _ in range(3):
        moves.append([e.info['d_xi2'] for e in rig.tick().events if e.kind == 'disturbance'])
    assert moves == [[0.01], [0.02], [0.03]] and rig.queued == 0


def test_impulses_in_a_row_apply_together_at_most_a_group_a_tick():
    rig = make(input_share=0.0)
    count = KICK_GROUP + 2
    for k in range(count):
        rig.submit(Disturb(Impulse(d_xi2_dot=0.001 * (k + 1))))
    rig.submit(Disturb(Displacement(d_xi2=0.01)))
    per_tick = [[e.info['type'] for e in rig.tick().events if e.kind == 'disturbance']
                for _ in range(4)]
    assert per_tick == [['impulse'] * KICK_GROUP, ['impulse'] * 2, ['displacement'], []]
    assert rig.counts['inputs_applied'] == count + 1


def test_impulses_of_one_instant_equal_the_same_kicks_one_by_one():
    # A stick (tau = 2 DTAU in law II's run is sliding; the stop makes it stick), then kicks
    # that start a slip, reverse it and bring xi2' back to 0: the group's one settle must
    # land where the kicks one after another land.
    kicks = [Impulse(d_xi2_dot=0.4), Impulse(d_xi1_dot=0.1, d_xi2_dot=-0.9),
             Impulse(d_xi2_dot=0.5)]
    rig = make()
    rig.tick(2)
    rig.submit(Disturb(Stop()))
    sources = [Source('~/disturbance/impulse', b'%d' % i, i) for i in range(3)]
    for kick, source in zip(kicks, sources):
        rig.submit(Disturb(kick, source))
    result = rig.tick(3)
    at = 2 * DTAU
    disturbances = [e for e in result.events if e.kind == 'disturbance']
    assert [e.info['type'] for e in disturbances] == ['stop', 'impulse', 'impulse', 'impulse']
    assert [(e.info['d_xi1_dot'], e.info['d_xi2_dot']) for e in disturbances[1:]] == \
        [(0.0, 0.4), (0.1, -0.9), (0.0, 0.5)]
    assert result.applied == [(s, at) for s in sources]
    # every kick of the instant reports the state before the instant's kicks
    assert all(e.state == disturbances[1].state for e in disturbances[1:])
    assert disturbances[1].state['xi2_dot'] == 0.0
    run = simulate(PAPER, 5 * DTAU, dt=DTAU, disturbances=[Stop(tau=at)] + [
        Impulse(tau=at, d_xi1_dot=k.d_xi1_dot, d_xi2_dot=k.d_xi2_dot) for k in kicks])
    np.testing.assert_allclose(state(result.snapshot), batch_state(run, 5), rtol=0,
                               atol=1e-12)
    assert result.snapshot.mode == run.samples.mode[5]


def test_a_refused_kick_in_a_group_is_reported_in_its_place_and_the_rest_apply():
    rig = make()
    rig.tick()
    for kick in (Impulse(d_xi2_dot=0.1), Impulse(d_xi2_dot=math.nan), Impulse(d_xi2_dot=0.2)):
        rig.submit(Disturb(kick))
    result = rig.tick()
    named = [(e.kind, e.info.get('d_xi2_dot')) if e.kind == 'disturbance' else
             ('rejected', None) for e in result.events
             if e.kind == 'disturbance' or isinstance(e, RejectedEvent)]
    assert named == [('disturbance', 0.1), ('rejected', None), ('disturbance', 0.2)]
    assert rig.counts['inputs_applied'] == 2 and rig.counts['inputs_rejected'] == 1


def test_a_failing_integration_pauses_the_rig_with_a_fault():
    rig = make()
    rig.tick()

    def fail(tau_end):
        raise RuntimeError('too much work')
    rig._rig.advance = fail
    result = rig.tick()
    fault, = [e for e in result.events if isinstance(e, FaultEvent)]
    assert 'too much work' in fault.reason and result.paused
    assert rig.fault and rig.counts['integrator_errors'] == 1
    assert result.snapshot is not None and result.tau == DTAU     # still at its last tau
    rig.submit(Reset())
    rig.tick()
    assert not rig.fault


def test_every_event_reads_back_from_its_json():
    rig = make(perturbation=Perturbation(size=1e-3, seed=1))
    events = list(rig.tick().events)
    rig.submit(Disturb(Stop(), Source('~/disturbance/stop', b'', 0)))
    rig.submit(Reject('impulse', 'why not'))
    rig.submit(SetTiming(1.0, 100.0, 1.0))
    rig.submit(Pause(True))
    events += rig.tick().events
    rig.submit(Reset())
    events += rig.tick().events
    rig.submit(SetParameters(PAPER.replace(model='one_mass')))
    events += rig.tick().events
    kinds_seen = {e.kind for e in events}
    assert {'disturbance', 'stick', 'rejected', 'timing', 'paused', 'reset', 'model'} <= \
        kinds_seen
    # the ~/events text of the ticks, read back as re-simulation reads it
    records = event_records(events_text(events, 0.01))
    assert len(records) == len(events)
    for event, record in zip(events, records):
        back = event_from_dict(record)
        assert back == event, event.kind
        assert type(back) is type(event)


def test_event_json_is_strict_json_with_non_finite_values_as_null():
    event = MotionEvent(tau=2.0, kind='stick', mode_before='slip_forward', mode_after='stick',
                        state={'xi1': float('nan'), 'xi2': float('inf'), 'xi2_dot': 0.0},
                        info={'cause': 'zero_velocity', 'count': np.int64(3)})
    record = json.loads(event.to_json(0.01))      # no NaN or Infinity tokens: strict JSON
    assert record['state'] == {'xi1': None, 'xi2': None, 'xi2_dot': 0.0}
    assert record['count'] == 3 and record['t'] == 0.02 and record['kind'] == 'stick'


def test_too_stiff_parameters_are_refused_for_real_time():
    assert realtime_reason(PAPER, 100.0) is None
    stiff = PAPER.replace(mu=1e-6, sigma=1e6)
    reason = realtime_reason(stiff, 100.0)
    assert reason and 'too stiff' in reason and 'real_time_factor' in reason
    # The limit is the integrator's own measure of work per wall second.
    work = work_per_tau(stiff)
    assert work.phases * 100.0 > MAX_PHASES_PER_SECOND
    assert realtime_reason(stiff, 0.5 * MAX_PHASES_PER_SECOND / work.phases) is None
    # A fast harmonic costs search steps, like a stiff system.
    assert realtime_reason(PAPER.replace(u=0.1, alpha=1e3), 1e4) is not None
    # parameters outside the model's ranges are refused before any tick
    with pytest.raises(ValueError, match='rho'):
        make(PAPER.replace(rho=1.5))


def test_a_ticks_events_go_out_as_one_message_one_event_a_line():
    # A burst of inputs costs one ~/events message a tick, which a reader keeps up with.
    from stickslip_ros.core import Scales
    from stickslip_ros.rig.messages import EVENTS_TOPIC, MessageBuilder
    from stickslip_ros.rig.units import Units
    units = Units(Scales(1.0, 1e4, 10.0), 'dimensionless')
    builder = MessageBuilder(units)
    rig = make()
    rig.tick()
    for k in range(3):
        rig.submit(Disturb(Impulse(d_xi2_dot=0.01 * (k + 1))))
    result = rig.tick()
    assert len(result.events) >= 3
    out = builder.tick(result.snapshot, rig.params, result.events)
    events = [msg for topic, msg in out if topic is EVENTS_TOPIC]
    assert len(events) == 1
    records = event_records(events[0].data)
    assert [event_from_dict(r) for r in records] == result.events
    assert [r['d_xi2_dot'] for r in records if r['kind'] == 'disturbance'] == [0.01, 0.02, 0.03]
    # the kicks share one state, written once per event all the same
    assert records == [json.loads(e.to_json(units.seconds(1.0))) for e in result.events]
    assert len({id(e.state) for e in result.events if e.kind == 'disturbance'}) == 1
    # a tick without events has no ~/events message
    quiet = builder.tick(result.snapshot, rig.params, [])
    assert all(topic is not EVENTS_TOPIC for topic, _ in quiet)


def test_a_tick_builds_only_the_topics_asked_for():
    # The node asks for the topics someone reads: nothing is built for nobody.
    from stickslip_ros.core import Scales
    from stickslip_ros.rig import messages
    from stickslip_ros.rig.units import Units
    builder = messages.MessageBuilder(Units(Scales(1.0, 1e4, 10.0), 'si'))
    rig = make()
    rig.submit(Disturb(Impulse(d_xi2_dot=0.1)))
    result = rig.tick()
    every = builder.tick(result.snapshot, rig.params, result.events)
    assert {t for t, _ in every} == set(messages.OUTPUT_TOPICS) - {messages.DIAGNOSTICS_TOPIC}
    some = {messages.JOINT_STATES, messages.CLOCK, messages.EVENTS_TOPIC}
    picked = builder.tick(result.snapshot, rig.params, result.events, only=some)
    assert [t for t, _ in picked] == [t for t, _ in every if t in some]
    assert [m for t, m in picked] == [m for t, m in every if t in some]
    assert builder.tick(result.snapshot, rig.params, result.events, only=set()) == []

# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Re-simulation of recorded sessions (stickslip_ros.sessions.resim).

Live sessions come from the rig node run in-process (test/rig_harness.py) with recording on,
in lockstep and free-running, with disturbances, a setpoint change, a parameter change, a
reset, and changes of tick rate, real-time factor and model; they must re-simulate through the
rig controller to 1e-12 (dimensionless), every recorded topic message by message.  Tampered
copies of a session (a wrong parameter, an input left out) must not, so the comparison is not
vacuous.
"""

import warnings

from geometry_msgs.msg import Vector3
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from session_files import rewrite_session
from std_msgs.msg import Empty, Float64, String
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.core import Impulse, Parameters, Scales, simulate, Stop
from stickslip_ros.rig.events import event_records
from stickslip_ros.sessions import SessionError, SessionReader, SessionWriter
from stickslip_ros.sessions.resim import main as resim_main, resimulate, TOLERANCE

SCALES = Scales(1.0, 1e4, 10.0)       # the node's defaults: omega0 = 100 rad/s, X0 = 1 mm
TO_SI_VELOCITY = SCALES.X0 * SCALES.omega0


def lockstep_session(make_rig, path):
    """Record a lockstep session in SI units with every kind of input; return the rig."""
    rig = make_rig(units='si', record=True, record_path=str(path))
    rig.step(4)
    rig.pub_impulse.publish(Vector3(x=0.02 * TO_SI_VELOCITY, y=0.5 * TO_SI_VELOCITY))
    rig.wait_event('disturbance', type='impulse')
    rig.step(5)
    rig.pub_setpoint.publish(Float64(data=0.4 * TO_SI_VELOCITY))
    rig.wait_event('disturbance', type='setpoint')
    rig.step(5)
    rig.pub_stop.publish(Empty())
    rig.wait_event('disturbance', type='stop')
    rig.step(6)
    rig.pub_displacement.publish(Vector3(x=0.1 * SCALES.X0, y=-0.2 * SCALES.X0))
    rig.wait_event('disturbance', type='displacement')
    rig.step(4)
    assert rig.set_parameters(D=0.05, law='IV')[0].successful
    rig.wait_event('disturbance', type='parameters')
    rig.step(6)
    assert rig.call(rig.srv_reset, Trigger.Request()).success
    rig.step(3)
    return rig


def finish(rig):
    """Destroy the rig (finalizes its recording)."""
    rig.destroy()


def test_a_lockstep_session_resimulates_within_1e12(make_rig, tmp_path):
    path = tmp_path / 'lockstep.mcap'
    finish(lockstep_session(make_rig, path))
    report = resimulate(path)
    assert report.ok, str(report)
    # Every sample was compared at its exact tick tau, every input matched its event.
    assert report.samples > 30 and report.samples_on_grid == report.samples
    assert report.inputs_recorded == report.inputs_matched == 4
    # (The parameter client sets D and law one at a time: one or two changes.)
    assert report.actions.pop('parameters') in (1, 2)
    assert report.actions == {'impulse': 1, 'setpoint': 1, 'stop': 1, 'displacement': 1,
                              'reset': 1}
    # Every published topic is compared, every value of it, at every tick.
    floats = {f'/rig/{n}' for n in ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force',
                                    'drive', 'drive_velocity')}
    assert floats | {'/rig/joint_states', '/rig/contact_wrench', '/rig/phase',
                     '/clock', '/rig/hw/joint_states'} | {
                         f'/rig/measured/{q}' for q in ('x1', 'x2', 'x1_dot', 'x2_dot',
                                                        'contact_force', 'drive_force')
                     } == set(report.topics)
    assert all(c.compared == report.samples and not c.missing and not c.extra
               for c in report.topics.values())
    assert floats | {'/rig/joint_states x2 velocity', '/rig/contact_wrench force.x',
                     '/clock'} <= set(report.deviations)
    assert all(d.count == report.samples for d in report.deviations.values())
    assert report.max_deviation <= TOLERANCE
    assert report.events.ok_kinds and report.events.matched == report.events.recorded > 6
    assert report.events.max_dtau <= TOLERANCE and report.events.max_dstate <= TOLERANCE
    assert 'OK' in str(report) and '/rig/contact_force' in str(report)


def test_a_free_running_session_resimulates_within_1e12(make_rig, tmp_path):
    path = tmp_path / 'free.mcap'
    rig = make_rig(units='si', start_paused=False, tick_rate=200.0, record=True,
                   record_path=str(path))
    # (Each joint_states sample received is a tick recorded: 70 at least in all.)
    rig.wait_samples(20)
    rig.pub_impulse.publish(Vector3(x=0.0, y=0.4 * TO_SI_VELOCITY))
    rig.wait_event('disturbance', type='impulse')
    rig.wait_samples(20)
    rig.pub_setpoint.publish(Float64(data=0.2 * TO_SI_VELOCITY))
    rig.wait_event('disturbance', type='setpoint')
    rig.pub_stop.publish(Empty())
    rig.wait_event('disturbance', type='stop')
    rig.wait_samples(30)
    rig.pause(True)
    finish(rig)
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.samples > 50 and report.samples_on_grid == report.samples
    assert report.inputs_matched == report.inputs_recorded == 3


def not_kind(kind):
    """Keep every raw message but the node-level events of ``kind``."""
    return lambda m: all(e.get('kind') != kind for e in events_of(m))


def test_a_rate_change_is_compared_on_the_new_tick_grid(make_rig, tmp_path):
    # A 'timing' event says where the new grid starts: the samples after a change of
    # tick_rate or real_time_factor are compared at their exact tick tau again.
    path = tmp_path / 'rates.mcap'
    rig = make_rig(units='si', record=True, record_path=str(path))
    tau = rig.step(5)
    assert rig.set_parameters(tick_rate=30.0)[0].successful
    timing = rig.wait_event('timing')
    assert timing['tau'] == tau and timing['dtau'] == SCALES.omega0 / 30.0
    assert rig.step(3) == pytest.approx(tau + 3 * timing['dtau'], rel=1e-15)
    assert rig.set_parameters(real_time_factor=0.5)[0].successful
    rig.wait_event('timing', real_time_factor=0.5)
    rig.step(3)
    rig.pub_impulse.publish(Vector3(x=0.0, y=0.5 * TO_SI_VELOCITY))
    rig.wait_event('disturbance', type='impulse')
    rig.step(3)
    rig.wait_samples(5)      # paused: the same stamp again
    finish(rig)
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.samples > 14 and report.samples_on_grid == report.samples
    assert report.inputs_matched == report.inputs_recorded == 1
    assert sum(e['kind'] == 'timing' for e in report_events(path)) == 2
    # Without the events the new grids are not in the file: the ticks after the first change
    # lie off the grid the re-simulation knows, and it says so.
    no_timing = tmp_path / 'no_timing.mcap'
    copy_session(path, no_timing, keep=not_kind('timing'))
    report = resimulate(no_timing)
    assert not report.ok
    assert 0 < report.samples_on_grid < report.samples


def test_a_model_change_is_compared_from_its_event_on(make_rig, tmp_path):
    # The 'model' event carries the new parameters: the rig is rebuilt at tau = 0 with them.
    path = tmp_path / 'model.mcap'
    rig = make_rig(record=True, record_path=str(path))
    rig.step(4)
    assert rig.set_parameters(model='one_mass')[0].successful
    model = rig.wait_event('model')
    assert model['tau'] == 0.0 and model['parameters']['model'] == 'one_mass'
    rig.spin_until(lambda: rig.joints[-1][0] == 0, what='the restart at tau = 0 published')
    rig.step(3)
    rig.pub_impulse.publish(Vector3(x=0.0, y=0.3 * TO_SI_VELOCITY))
    rig.wait_event('disturbance', type='impulse')
    rig.step(3)
    finish(rig)
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.complete and report.samples_skipped == 0
    assert report.actions == {'model': 1, 'impulse': 1}
    assert report.samples > 10 and report.samples_on_grid == report.samples
    assert report.max_deviation <= TOLERANCE and report.events.max_dstate <= TOLERANCE
    # Without the event the restart at tau = 0 is unexplained: reported, not compared.
    no_model = tmp_path / 'no_model.mcap'
    copy_session(path, no_model, keep=not_kind('model'))
    report = resimulate(no_model)
    assert not report.ok and not report.complete
    assert any('without a reset event' in note for note in report.notes)


def test_a_free_running_session_with_a_model_and_a_rate_change(make_rig, tmp_path):
    path = tmp_path / 'free_changes.mcap'
    rig = make_rig(units='si', start_paused=False, tick_rate=200.0, record=True,
                   record_path=str(path))
    rig.wait_samples(20)
    assert rig.set_parameters(model='one_mass')[0].successful
    rig.wait_event('model')
    rig.wait_samples(20)
    assert rig.set_parameters(tick_rate=150.0, real_time_factor=2.0)[0].successful
    rig.wait_event('timing', tick_rate=150.0)
    rig.wait_samples(20)
    rig.pause(True)
    finish(rig)
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.samples > 50 and report.samples_on_grid == report.samples


def copy_session(source, target, parameters=None, keep=lambda m: True):
    """Rewrite a session with other parameters, or without the raw messages keep() refuses."""
    rewrite_session(source, target, lambda m: m.message if keep(m) else None, parameters)


def events_of(m):
    """Decode a raw /rig/events message (a tick's events); none for another topic."""
    if m.topic != '/rig/events':
        return []
    return event_records(deserialize_message(m.message, String).data)


def report_events(path):
    """Return the decoded events of a session file."""
    with SessionReader(path) as reader:
        return [e for m in reader.messages(raw=True) for e in events_of(m)]


def test_a_tampered_session_does_not_resimulate(make_rig, tmp_path):
    path = tmp_path / 'session.mcap'
    finish(lockstep_session(make_rig, path))
    assert resimulate(path).ok

    # A different damping: the trajectory differs from the recorded one.
    wrong_d = tmp_path / 'wrong_d.mcap'
    copy_session(path, wrong_d, parameters={'D': 0.011})
    report = resimulate(wrong_d)
    assert not report.ok and report.max_deviation > 1e-6
    # The stop left out (its input message and its events): the re-simulation slides on.

    def not_the_stop(m):
        return m.topic != '/rig/disturbance/stop' and all(e.get('type') != 'stop'
                                                          for e in events_of(m))

    no_stop = tmp_path / 'no_stop.mcap'
    copy_session(path, no_stop, keep=not_the_stop)
    report = resimulate(no_stop)
    assert not report.ok and report.max_deviation > 1e-6
    # The input message kept but its event dropped: the input matches nothing.
    no_event = tmp_path / 'no_event.mcap'
    copy_session(path, no_event,
                 keep=lambda m: all(e.get('type') != 'impulse' for e in events_of(m)))
    report = resimulate(no_event)
    assert not report.ok and report.inputs_matched == report.inputs_recorded - 1


def test_a_recording_started_late_is_compared_from_the_first_reset(make_rig, tmp_path):
    path = tmp_path / 'late.mcap'
    rig = make_rig(units='dimensionless', record_path=str(path))
    rig.step(3)
    rig.pub_stop.publish(Empty())
    rig.wait_event('disturbance', type='stop')
    rig.step(2)
    assert rig.call(rig.srv_record, SetBool.Request(data=True)).success
    rig.step(3)     # state unknown to the file: not comparable
    assert rig.call(rig.srv_reset, Trigger.Request()).success
    rig.step(4)
    rig.pub_impulse.publish(Vector3(x=0.0, y=0.3))
    rig.wait_event('disturbance', type='impulse')
    rig.step(3)
    assert rig.call(rig.srv_record, SetBool.Request(data=False)).success
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.samples_skipped >= 3 and report.samples >= 8
    assert any('not at 0' in note for note in report.notes)


def test_a_perturbation_changed_during_the_session_is_resimulated(make_rig, tmp_path):
    # perturbation_size/seed take effect at the next reset; the reset event carries them,
    # so the re-simulation starts its new rig with the same kick.
    path = tmp_path / 'perturbed.mcap'
    rig = make_rig(units='dimensionless', record=True, record_path=str(path))
    rig.step(3)
    assert all(r.successful for r in rig.set_parameters(perturbation_size=1e-2,
                                                        perturbation_seed=5))
    rig.step(2)
    assert rig.call(rig.srv_reset, Trigger.Request()).success
    rig.step(6)
    finish(rig)
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.actions.get('reset') == 1 and report.samples >= 10
    with SessionReader(str(path)) as session:
        resets = [e for m in session.messages(topics={'/rig/events'}, raw=True)
                  for e in events_of(m) if e.get('kind') == 'reset']
    assert resets and resets[0]['perturbation'] == {'size': 1e-2, 'seed': 5}


def test_a_batch_session_is_read_by_the_same_tools(tmp_path):
    from stickslip_ros.sessions.batch_session import write_session
    from stickslip_ros.sessions import info, load_session
    params = Parameters.paper(law='II')
    run = simulate(params, 120.0, dt=0.1, disturbances=[
        Stop(tau=37.3), Impulse(tau=80.125, d_xi1_dot=0.0, d_xi2_dot=0.3)])
    path = tmp_path / 'batch.mcap'
    write_session(path, run, units='si')
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.samples == len(run.samples.tau)
    assert report.actions == {'stop': 1, 'impulse': 1}
    # The batch file carries its sample grid: every sample is compared at its exact tau.
    assert report.samples_on_grid == report.samples
    assert report.events.recorded == len(run.events)
    session = load_session(path)
    np.testing.assert_allclose(session['/rig/xi2'].fields['data'] / SCALES.X0,
                               run.samples.xi2, rtol=0, atol=1e-12)
    assert 'law' in info(path)


def test_resim_of_a_file_without_a_rig_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / 'plain.mcap'
    with SessionWriter(path) as writer:       # a ROS 2 bag, but no parameters record
        writer.write('/chatter', Float64(data=1.0), 1, 1)
    with pytest.raises(SessionError, match='no recorded parameters'):
        resimulate(path)
    assert resim_main([str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err


def test_resim_main_prints_the_table(make_rig, tmp_path, capsys):
    path = tmp_path / 'session.mcap'
    rig = make_rig(record=True, record_path=str(path))
    rig.step(3)
    finish(rig)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert resim_main([str(path)]) == 0
    out = capsys.readouterr().out
    assert 'result: OK' in out and '/rig/xi1 ' in out


def _tamper(m, topic, change):
    """Return message m's CDR bytes, changed by ``change(msg)`` when it is on ``topic``."""
    from rclpy.serialization import serialize_message
    from stickslip_ros.sessions import message_class
    if m.topic != topic:
        return m.message
    msg = deserialize_message(m.message, message_class(m.schema_name))
    change(msg)
    return serialize_message(msg)


def rewrite(source, target, transform):
    """Copy a session, each raw message through ``transform(m)`` (bytes, or None to drop)."""
    rewrite_session(source, target, transform)


def only_once(predicate):
    """Return a predicate that holds for the first message it holds for, then never."""
    seen = []

    def once(m):
        if not seen and predicate(m):
            seen.append(m)
            return True
        return False
    return once


@pytest.fixture(scope='module')
def free_session(tmp_path_factory):
    """
    Record a free-running SI session with diagnostics, once, for the tampering tests.

    It holds ticks before and after an impulse, and three /diagnostics at least (every one
    the rig publishes is recorded; its period is the harness's quick one).
    """
    import rclpy
    from rclpy.context import Context
    from rig_harness import Harness, QUICK_DIAGNOSTICS_S
    path = tmp_path_factory.mktemp('free') / 'free.mcap'
    context = Context()
    rclpy.init(context=context)
    try:
        rig = Harness(context, diagnostics_period=QUICK_DIAGNOSTICS_S, units='si',
                      start_paused=False, tick_rate=200.0, record=True, record_path=str(path))
        try:
            rig.wait_samples(20, what='ticks before the impulse')
            rig.pub_impulse.publish(Vector3(x=0.0, y=0.4 * TO_SI_VELOCITY))
            rig.wait_event('disturbance', type='impulse')
            rig.wait_samples(20, what='ticks after the impulse')
            rig.spin_until(lambda: len(rig.diagnostics) >= 3, what='three /diagnostics')
        finally:
            rig.destroy()
    finally:
        context.try_shutdown()
    assert resimulate(path).ok
    return path


_N_JOINT_POSITION = 1e-3 * SCALES.X0          # +1e-3 X0 on a joint position (SI)
_ONE_NEWTON = 1.0


@pytest.mark.parametrize('what, transform', [
    ('a joint position +1e-3', lambda: only_once(lambda m: m.topic == '/rig/joint_states')),
    ('a joint velocity +1e-3', lambda: only_once(lambda m: m.topic == '/rig/joint_states')),
    ('+1 N on the contact wrench', lambda: only_once(lambda m: m.topic == '/rig/contact_wrench')),
])
def test_a_changed_value_on_any_topic_fails(free_session, tmp_path, what, transform):
    changes = {
        'a joint position +1e-3': ('/rig/joint_states', lambda msg: msg.position.__setitem__(
            1, msg.position[1] + _N_JOINT_POSITION)),
        'a joint velocity +1e-3': ('/rig/joint_states', lambda msg: msg.velocity.__setitem__(
            0, msg.velocity[0] + 1e-3 * TO_SI_VELOCITY)),
        '+1 N on the contact wrench': ('/rig/contact_wrench', lambda msg: setattr(
            msg.wrench.force, 'x', msg.wrench.force.x + _ONE_NEWTON)),
    }
    topic, change = changes[what]
    hit = transform()
    target = tmp_path / 'tampered.mcap'
    rewrite(free_session, target,
            lambda m: _tamper(m, topic, change) if hit(m) else m.message)
    report = resimulate(target)
    assert not report.ok, what
    assert report.max_deviation >= 1e-3 * 0.99


@pytest.mark.parametrize('topic', ['/rig/xi2', '/clock', '/rig/disturbance/impulse',
                                   '/diagnostics', '/rig/phase', '/rig/joint_states'])
def test_a_deleted_message_fails(free_session, tmp_path, topic):
    skip = 3 if topic not in ('/rig/disturbance/impulse', '/diagnostics') else 0
    seen = []

    def drop_one(m):
        if m.topic == topic:
            seen.append(m)
            if len(seen) == skip + 1:
                return None
        return m.message
    target = tmp_path / 'deleted.mcap'
    rewrite(free_session, target, drop_one)
    assert len(seen) > skip
    report = resimulate(target)
    assert not report.ok, topic


def test_a_deleted_diagnostics_message_in_the_middle_fails(free_session, tmp_path):
    seen = []

    def drop_second(m):
        if m.topic == '/diagnostics':
            seen.append(m)
            if len(seen) == 2:
                return None
        return m.message
    target = tmp_path / 'no_diagnostics.mcap'
    rewrite(free_session, target, drop_second)
    assert len(seen) >= 3
    report = resimulate(target)
    assert not report.ok and report.diagnostics_missing == 1

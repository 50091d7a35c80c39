"""
The rig's instruments and sensor faults on the node: parameters, ~/measured/..., ros2_control.

The instruments themselves (noise statistics, seeds, quantization, latency, the low-pass, each
fault) are pinned in test/test_instruments.py; here: that they run inside the rig's tick, are
switched by parameters (each change an ``instrument`` event, each bad value refused with its
reason and nothing changed), publish on ``~/measured/...`` and on the ros2_control state topic,
and that a recorded session re-simulates them exactly.
"""

import math

import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from stickslip_ros.core import Parameters, Scales
from stickslip_ros.rig.controller import RigController
from stickslip_ros.rig.inputs import Reset as ResetInput, SetInstrument
from stickslip_ros.rig.instruments import InstrumentSpec
from stickslip_ros.rig.measurement import Measurement
from stickslip_ros.rig.units import Units

QUANTITIES = ('x1', 'x2', 'x1_dot', 'x2_dot', 'contact_force', 'drive_force')
UNITS = Units(Scales(1.0, 1e4, 10.0), 'dimensionless')


class Readings:
    """The rig's ~/measured/... topics and its ros2_control states, by stamp where stamped."""

    def __init__(self, rig):
        self.rig = rig
        self.measured = {q: [] for q in QUANTITIES}
        self.hw = {}
        c = rig.client
        for q in QUANTITIES:
            c.create_subscription(Float64, f'/rig/measured/{q}',
                                  lambda m, q=q: self.measured[q].append(m.data),
                                  qos_profile_sensor_data)
        c.create_subscription(JointState, '/rig/hw/joint_states', self._on_hw,
                              qos_profile_sensor_data)
        rig.spin_until(lambda: self.hw and all(self.measured.values()),
                       what='the measured topics')

    def _on_hw(self, msg):
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.hw[ns] = dict(zip(msg.name, zip(msg.position, msg.velocity, msg.effort)))

    def step(self):
        """Step once; return (exact /rig/joint_states sample, hw states) of the step's tick."""
        tau = self.rig.step(1)
        ns = UNITS.stamp_ns(tau)
        self.rig.spin_until(lambda: ns in self.hw, what=f'hw states stamped {ns}')
        return self.rig.joint_at(ns), self.hw[ns]


def instrument_events(rig, quantity):
    return [e for e in rig.events if e['kind'] == 'instrument' and e['quantity'] == quantity]


def test_every_instrument_is_off_by_default_and_measures_exactly(make_rig):
    rig = make_rig()
    readings = Readings(rig)
    assert rig.get_parameters(*(f'instrument.{q}.{s}' for q in QUANTITIES
                                for s in ('noise', 'bias', 'drift', 'resolution'))) == {
        f'instrument.{q}.{s}': 0.0 for q in QUANTITIES
        for s in ('noise', 'bias', 'drift', 'resolution')}
    rig.step(3)
    (_, position, velocity, effort), hw = readings.step()
    assert hw['slider'] == (position[1], velocity[1], effort[1])
    # a paused rig publishes the state of its last step until the next: the measured values
    for q, value in (('x1', position[0]), ('x2', position[1]), ('x1_dot', velocity[0]),
                     ('x2_dot', velocity[1]), ('contact_force', effort[1]),
                     ('drive_force', effort[0])):
        rig.spin_until(lambda: value in readings.measured[q][-3:], what=f'measured {q}')


def test_resolution_and_bias_act_on_the_measured_values_only(make_rig):
    rig = make_rig()
    readings = Readings(rig)
    assert all(r.successful for r in rig.set_parameters(
        **{'instrument.x2.resolution': 0.25, 'instrument.contact_force.resolution': 0.1,
           'instrument.drive_force.bias': 3.0}))
    rig.spin_until(lambda: instrument_events(rig, 'drive_force'), what='the instrument events')
    assert instrument_events(rig, 'x2')[-1]['changed'] == {'resolution': 0.25}
    for _ in range(4):
        (_, position, velocity, effort), hw = readings.step()
        x2, x2_dot, force = hw['slider']
        assert x2 == 0.25 * round(position[1] / 0.25)
        assert x2_dot == velocity[1]
        assert force == pytest.approx(0.1 * round(effort[1] / 0.1), abs=1e-15)
        assert hw['drive'][2] == effort[0] + 3.0


def test_sensor_faults_are_switched_at_run_time_and_reported(make_rig):
    rig = make_rig()
    readings = Readings(rig)
    rig.step(2)
    result, = rig.set_parameters(**{'instrument.contact_force.fault': 'offset'})
    assert result.successful
    result, = rig.set_parameters(**{'instrument.contact_force.fault_value': 2.0})
    assert result.successful
    rig.spin_until(lambda: len(instrument_events(rig, 'contact_force')) == 2,
                   what='the fault events')
    event = instrument_events(rig, 'contact_force')[-1]
    assert event['spec']['fault'] == 'offset' and event['spec']['fault_value'] == 2.0
    (_, _, _, effort), hw = readings.step()
    assert hw['slider'][2] == effort[1] + 2.0
    # dropout: no message on ~/measured/contact_force, NaN (skipped by ros2_control) on hw
    assert rig.set_parameters(**{'instrument.contact_force.fault': 'dropout'})[0].successful
    rig.spin_until(lambda: len(instrument_events(rig, 'contact_force')) == 3,
                   what='the dropout event')
    (_, _, _, effort), hw = readings.step()
    assert math.isnan(hw['slider'][2]) and not math.isnan(hw['slider'][0])
    count = len(readings.measured['contact_force'])
    readings.step()
    readings.step()
    assert len(readings.measured['contact_force']) == count
    # stuck: the value it reported last, whatever the drive spring's force does
    assert rig.set_parameters(**{'instrument.drive_force.fault': 'stuck'})[0].successful
    rig.spin_until(lambda: instrument_events(rig, 'drive_force'), what='the stuck event')
    (_, _, _, effort), hw = readings.step()
    stuck = hw['drive'][2]
    for _ in range(3):
        (_, _, _, effort), hw = readings.step()
        assert hw['drive'][2] == stuck
    assert effort[0] != stuck
    # the log says so, too: every change is an event with its settings
    assert [e['changed'] for e in instrument_events(rig, 'contact_force')] == [
        {'fault': 'offset'}, {'fault_value': 2.0}, {'fault': 'dropout'}]


# (rclpy words the refusals of a descriptor's type, range and read-only itself)
@pytest.mark.parametrize('name, value, words', [
    ('instrument.x1.noise', -1.0, 'instrument.x1.noise out of range Min: 0.0'),
    ('instrument.x1.noise', math.nan, 'instrument.x1.noise out of range'),
    ('instrument.x1.noise', 'loud', "Wrong parameter type, expected 'Type.DOUBLE'"),
    ('instrument.x2.latency', -1, 'instrument.x2.latency out of range'),
    ('instrument.x2.latency', 0.5, "Wrong parameter type, expected 'Type.INTEGER'"),
    ('instrument.contact_force.bandwidth', -5.0, 'out of range'),
    ('instrument.contact_force.fault', 'broken',
     "instrument contact_force: fault 'broken' is not one of none, stuck, dropout, offset, "
     'drift'),
    ('instruments_seed', 7, 'read-only parameter: instruments_seed'),
])
def test_a_bad_instrument_value_is_refused_with_its_reason_and_nothing_changes(
        make_rig, name, value, words):
    rig = make_rig()
    names = [name, 'instrument.x1.noise', 'instrument.contact_force.fault']
    before = rig.get_parameters(*names)
    rejected = int(rig.diagnostics_after()['parameters_rejected'])
    result, = rig.set_parameters(**{name: value})
    assert not result.successful and words in result.reason, result.reason
    assert rig.get_parameters(*names) == before
    rig.step(1)
    assert not [e for e in rig.events if e['kind'] == 'instrument']
    rig.spin_until(lambda: int(rig.diagnostics[-1]['parameters_rejected']) == rejected + 1,
                   what='the refusal counted')


def test_the_latency_is_exactly_n_ticks_of_the_rig_and_a_reset_restarts_it():
    # inside the controller's tick: no ROS
    measurement = Measurement(UNITS, 0, {'x2': InstrumentSpec(latency=3)})
    rig = RigController(Parameters.paper(law='II'), 0.5, 50.0, instruments=measurement)
    exact, measured = [], []
    for _ in range(8):
        result = rig.tick()
        exact.append(result.snapshot.xi2)
        measured.append(result.measured['x2'])
    assert measured == [None, None, None] + exact[:5]
    rig.submit(SetInstrument('x2', {'fault': 'offset', 'fault_value': 1.5}))
    result = rig.tick()
    assert result.events[0].kind == 'instrument' and result.measured['x2'] == exact[5] + 1.5
    rig.submit(ResetInput())
    result = rig.tick(0)      # the reset's tick: a new run, instruments without history
    assert result.measured['x2'] is None
    # (the settings stay: the offset too)
    assert [rig.tick().measured['x2'] for _ in range(3)] == [
        None, None, result.snapshot.xi2 + 1.5]


def test_a_session_with_instruments_and_faults_resimulates_exactly(make_rig, tmp_path):
    from stickslip_ros.sessions import SessionReader
    from stickslip_ros.sessions.resim import resimulate
    path = tmp_path / 'instruments.mcap'
    settings = {'instrument.x1.noise': 0.01, 'instrument.x2.bias': 0.5,
                'instrument.x2.drift': 0.2, 'instrument.x1_dot.resolution': 0.05,
                'instrument.contact_force.bandwidth': 20.0,
                'instrument.contact_force.noise': 0.02,
                'instrument.drive_force.sample_rate': 10.0,
                'instrument.drive_force.latency': 2}
    rig = make_rig(record=True, record_path=str(path), instruments_seed=11, **settings)
    rig.step(5)
    for name, value in (('instrument.x2.fault', 'stuck'), ('instrument.x2_dot.fault', 'dropout'),
                        ('instrument.contact_force.fault', 'drift'),
                        ('instrument.contact_force.fault_value', 0.3),
                        ('instrument.x1.noise', 0.05)):
        assert rig.set_parameters(**{name: value})[0].successful
        rig.step(2)
    assert rig.call(rig.srv_reset, Trigger.Request()).success
    rig.step(4)
    assert rig.set_parameters(**{'instrument.x2_dot.fault': 'none'})[0].successful
    rig.step(3)
    rig.destroy()
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.actions['instrument'] == 6
    for q in QUANTITIES:
        deviation = report.deviations[f'/rig/measured/{q}']
        assert deviation.count > 0 and deviation.max_abs == 0.0, q
    for part in ('position', 'velocity', 'effort'):
        assert report.deviations[f'/rig/hw/joint_states slider {part}'].max_abs == 0.0
    # not vacuous: the recorded measurements are not the exact values
    with SessionReader(path) as reader:
        x1 = [m.message.data for m in reader.messages() if m.topic == '/rig/xi1']
        measured = [m.message.data for m in reader.messages() if m.topic == '/rig/measured/x1']
    assert len(x1) == len(measured) and x1 != measured


def test_a_late_recording_takes_the_changes_made_before_its_first_reset(make_rig, tmp_path):
    # Recording starts while the rig runs: the file holds no state before its first reset,
    # but an instrument or limit changed there measures and limits the run from the reset.
    from std_srvs.srv import SetBool
    from stickslip_ros.sessions.resim import resimulate
    path = tmp_path / 'late.mcap'
    rig = make_rig(record_path=str(path), v=0.4, **{'instrument.x2.noise': 0.01})
    rig.step(2)
    assert rig.call(rig.srv_record, SetBool.Request(data=True)).success
    rig.step(1)
    assert rig.set_parameters(**{'instrument.x2.bias': 0.5})[0].successful
    assert rig.set_parameters(drive_velocity_limit=0.45)[0].successful
    rig.spin_until(lambda: [e for e in rig.events if e['kind'] == 'drive_limits'],
                   what='the limits applied')
    rig.step(2)
    assert rig.call(rig.srv_reset, Trigger.Request()).success
    rig.pub_setpoint.publish(Float64(data=0.9))
    rig.wait_event('disturbance', type='setpoint')
    rig.step(4)
    assert rig.call(rig.srv_record, SetBool.Request(data=False)).success
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.samples_skipped >= 3 and report.samples >= 5
    assert report.deviations['/rig/measured/x2'].max_abs == 0.0

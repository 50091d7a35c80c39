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
The rig node on Foxglove (stickslip_ros.ros.foxglove_bridge), launch-free.

The rig runs in-process on the test's Context with Foxglove on a free port (port 0); a real
WebSocket client (test/foxglove_client.py) speaks the protocol as the Foxglove app does, and
the harness's DDS client node sees the same rig: what Foxglove receives is compared with what
DDS delivers at the same tick, and what Foxglove sends goes through the node's own paths.
"""

import socket

from foxglove_client import FoxgloveClient
from geometry_msgs.msg import Vector3
import pytest
from rclpy.serialization import deserialize_message
from rig_harness import QUICK_DIAGNOSTICS_S
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.rig import messages
from stickslip_ros.rig.events import event_records
from stickslip_ros.rig.units import Units
from stickslip_ros.ros.foxglove_stream import is_loopback, start_server
from stickslip_ros.sessions import message_definition, serialize, service_definitions, type_name

UNITS = Units(messages.DEFAULT_SCALES, 'dimensionless')     # the harness rig's
STATE = messages.FLOAT_TOPICS + (messages.JOINT_STATES, messages.CONTACT_WRENCH, messages.PHASE,
                                 messages.CLOCK)
INPUTS = tuple(s.topic for s in messages.INPUT_TOPICS)


@pytest.fixture
def fox_rig(make_rig):
    """Yield a paused harness rig with Foxglove on a free port, and a connected client."""
    rig = make_rig(foxglove=True, foxglove_port=0, diagnostics_period=QUICK_DIAGNOSTICS_S)
    client = FoxgloveClient(rig.rig.foxglove.port)
    served = len(messages.OUTPUT_TOPICS) + len(INPUTS) + 1       # and the event log
    rig.spin_until(lambda: client.server_infos and len(client.channels) == served
                   and len(client.services) == 4, what='the Foxglove advertisements')
    yield rig, client
    client.close()


def at(client, topic, stamp_ns):
    """Return the payload the client received on ``topic`` stamped ``stamp_ns``, or None."""
    return next((p for t, p in client.messages.get(topic.resolve(), ()) if t == stamp_ns), None)


def decoded(client, topic, stamp_ns):
    return deserialize_message(at(client, topic, stamp_ns), topic.type)


def events(client):
    return [e for _, p in client.messages.get('/rig/events', ())
            for e in event_records(deserialize_message(p, messages.EVENTS_TOPIC.type).data)]


def test_every_topic_is_served_in_ros2msg_and_cdr_as_dds_delivers_it(fox_rig):
    rig, client = fox_rig
    info = client.server_infos[0]
    assert {'clientPublish', 'parameters', 'services', 'time'} <= set(info['capabilities'])
    assert info['supportedEncodings'] == ['cdr']
    advertised = {c['topic']: c for c in client.channels.values()}
    for topic in messages.OUTPUT_TOPICS + INPUTS:     # the schemas a session recording holds
        channel = advertised[topic.resolve()]
        assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
        assert channel['schemaName'] == type_name(topic.type)
        assert channel['schema'] == message_definition(topic.type)
    assert client.subscribe() == len(client.channels)
    tau = rig.step(3)
    stamp = UNITS.stamp_ns(tau)
    rig.spin_until(lambda: all(at(client, t, stamp) is not None for t in STATE),
                   what='every state topic of the step on Foxglove')
    # The same tick over DDS: joint states and the wrench by their stamp, the rest by value
    # (a paused rig publishes the state of its last step again every tick).
    joints = decoded(client, messages.JOINT_STATES, stamp)
    assert (stamp, list(joints.position), list(joints.velocity), list(joints.effort)) == \
        tuple(rig.joint_at(stamp))
    assert joints.name == list(messages.JOINT_NAMES)
    wrench = decoded(client, messages.CONTACT_WRENCH, stamp)
    rig.spin_until(lambda: (stamp, wrench.wrench.force.x) in rig.wrench, what='DDS wrench')
    for topic in messages.FLOAT_TOPICS:
        value = decoded(client, topic, stamp).data
        rig.wait_float(topic.name[2:], value, abs=0.0)
    phase = decoded(client, messages.PHASE, stamp).data
    rig.spin_until(lambda: phase in rig.phases[-3:], what='DDS phase')
    clock = decoded(client, messages.CLOCK, stamp).clock
    assert clock.sec * 10**9 + clock.nanosec == stamp
    rig.spin_until(lambda: stamp in rig.clock, what='DDS clock')
    # Foxglove's clock (the Time capability) follows the simulation time.
    rig.spin_until(lambda: stamp in client.times, what='Foxglove time at the step')
    rig.spin_until(lambda: client.messages.get('/diagnostics'), what='diagnostics on Foxglove')


def test_a_client_impulse_takes_the_dds_input_path(fox_rig):
    rig, client = fox_rig
    client.subscribe(['/rig/events', '/rig/disturbance/impulse'])
    tau = rig.step(2)
    impulse = client.advertise('/rig/disturbance/impulse', 'geometry_msgs/msg/Vector3')
    payload = serialize(Vector3(x=0.0, y=0.5, z=0.0))
    client.publish(impulse, payload)
    kick = rig.wait_event('disturbance', type='impulse')     # on DDS ~/events
    assert kick['input_topic'] == '~/disturbance/impulse'
    assert (kick['tau'], kick['d_xi1_dot'], kick['d_xi2_dot']) == (pytest.approx(tau), 0.0, 0.5)
    # Validated and counted as a DDS input: a refused value, a message that is not a Vector3.
    client.publish(impulse, serialize(Vector3(x=0.0, y=0.0, z=1.0)))   # z: no meaning
    client.publish(impulse, b'\x00\x01\x00\x00\x07')
    refused = rig.wait_event('rejected', reason='impulse z = 1.0 has no meaning: x acts on '
                                                'mass M, y on mass m')
    assert refused['input_topic'] == '~/disturbance/impulse'
    malformed = rig.wait_event('rejected', input='impulse')
    rig.spin_until(lambda: any('malformed' in e['reason'] for e in rig.events_of('rejected')),
                   what='the malformed impulse refused')
    assert malformed['kind'] == 'rejected'
    rig.spin_until(lambda: rig.diagnostics_after()['inputs_malformed'] == '1',
                   what='1 malformed input in /diagnostics')
    # Foxglove sees the events, and the applied input on its topic, at the tick that applied it.
    rig.spin_until(lambda: [e['kind'] for e in events(client)].count('rejected') == 2,
                   what='the events on Foxglove')
    assert kick in events(client)
    # The inputs as a session records them: applied or refused, stamped at the tick's start.
    refused_payload = serialize(Vector3(x=0.0, y=0.0, z=1.0))
    assert client.messages['/rig/disturbance/impulse'] == [(UNITS.stamp_ns(tau), payload),
                                                           (UNITS.stamp_ns(tau), refused_payload)]
    # A topic that is not an input is refused with the reason.
    client.advertise('/rig/xi1', 'std_msgs/msg/Float64')
    rig.spin_until(lambda: any('/rig/xi1 is not an input' in s['message']
                               for s in client.statuses), what='the refusal')


def test_a_parameter_set_is_the_nodes_own(fox_rig):
    rig, client = fox_rig
    request = client.set_parameters({'D': 0.02})
    rig.spin_until(lambda: client.answer(request), what='the answer to D')
    assert client.answer(request) == {'D': 0.02}
    assert rig.get_parameters('D') == {'D': 0.02}
    # Refused as `ros2 param set` refuses it (the parameter service): the same reason, nothing
    # changed, counted.
    for name, value, in_force in (('law', 'V', 'II'), ('mu', -1.0, 5.0), ('m', 2.0, 1.0)):
        reason = rig.set_parameters(**{name: value})[0].reason
        assert reason
        request = client.set_parameters({name: value})
        rig.spin_until(lambda: client.answer(request) is not None, what=f'the answer to {name}')
        assert client.answer(request) == {name: in_force}
        assert any(s['message'] == f'foxglove: {name} not set: {reason}' and s['level'] == 1
                   for s in client.statuses)
        assert rig.get_parameters(name) == {name: in_force}
    rig.spin_until(lambda: rig.diagnostics_after()['parameters_rejected'] == '6',
                   what='6 refusals in /diagnostics')
    # Reading: every parameter, doubles typed as such.
    request = client.get_parameters()
    rig.spin_until(lambda: client.answer(request), what='all parameters')
    values = client.answer(request)
    assert {'mu', 'law', 'tick_rate', 'foxglove_port'} <= set(values)
    assert (values['mu'], values['law'], values['foxglove_port']) == (5.0, 'II', 0)
    answer = next(m for m in client.parameter_values if m.get('id') == request)
    assert {p['name']: p.get('type') for p in answer['parameters']}['mu'] == 'float64'


def test_the_services_answer_over_foxglove(fox_rig):
    rig, client = fox_rig
    for name, srv in (('/rig/reset', Trigger), ('/rig/pause', SetBool), ('/rig/step', Trigger),
                      ('/rig/record', SetBool)):
        service = client.services[name]
        type_, request, response = service_definitions(srv)
        assert service['type'] == type_
        assert service['request']['schema'] == request
        assert service['response']['schema'] == response
    client.subscribe(['/rig/joint_states'])

    def call(name, srv, request):
        call_id = client.call(name, serialize(request))
        rig.spin_until(lambda: call_id in client.responses or call_id in client.failures,
                       what=name)
        assert call_id not in client.failures, client.failures[call_id]
        return deserialize_message(client.responses[call_id], srv.Response)

    step = call('/rig/step', Trigger, Trigger.Request())
    assert step.success and step.message == 'tau=2'
    rig.spin_until(lambda: at(client, messages.JOINT_STATES, UNITS.stamp_ns(2.0)),
                   what='the step on Foxglove')
    sessions, mark = len(client.server_infos), len(client.messages['/rig/joint_states'])
    reset = call('/rig/reset', Trigger, Trigger.Request())
    assert reset.success and reset.message.startswith('reset to tau=0')
    rig.wait_event('reset')
    # A new run is a new Foxglove session (its clock starts again at 0), still subscribed.
    rig.spin_until(lambda: len(client.server_infos) > sessions, what='a new session')
    assert call('/rig/step', Trigger, Trigger.Request()).message == 'tau=2'

    def new_run():
        stamps = [t for t, _ in client.messages['/rig/joint_states'][mark:]]
        return 0 in stamps and UNITS.stamp_ns(2.0) in stamps[stamps.index(0):]
    rig.spin_until(new_run, what='the new run on Foxglove')
    resumed = call('/rig/pause', SetBool, SetBool.Request(data=False))
    assert resumed.success
    rig.spin_until(lambda: not rig.events_of('paused', paused=True)
                   and rig.events_of('paused', paused=False), what='resumed on DDS')
    call_id = client.call('/rig/pause', b'\x00')
    rig.spin_until(lambda: call_id in client.failures, what='the malformed call')
    assert 'malformed /rig/pause request' in client.failures[call_id]


def test_a_port_in_use_is_a_warning_and_the_rig_runs_on(make_rig, capfd):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        rig = make_rig(foxglove=True, foxglove_port=port)
        assert rig.rig.foxglove is None
        assert rig.step(1) == pytest.approx(2.0)
    assert f'foxglove: cannot serve on 127.0.0.1:{port} (' in capfd.readouterr().err


def test_binding_beyond_localhost_warns_of_no_authentication():
    lines = []
    server = start_server('0.0.0.0', 0, lambda level, text: lines.append((level, text)))
    try:
        assert [level for level, _ in lines] == ['warning']
        assert 'without authentication' in lines[0][1]
    finally:
        server.stop()
    assert is_loopback('127.0.0.1') and is_loopback('::1') and is_loopback('localhost')
    assert not is_loopback('0.0.0.0') and not is_loopback('192.168.1.2')

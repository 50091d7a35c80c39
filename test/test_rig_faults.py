"""
The rig node under bad input, floods and contradictions: nothing is lost, every refusal says why.

Launch-free, as test_rig_node.py: the node in-process on the test's Context, a client node
publishing and calling over DDS (test/rig_harness.py).  Counts are read back from the node's
own /diagnostics, so each test checks what a ROS user sees.
"""

import math

from geometry_msgs.msg import Vector3
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rig_harness import QUICK_DIAGNOSTICS_S
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.core import Parameters

PAPER = Parameters.paper(law='II')


def counts(rig, *names):
    diagnostics = rig.diagnostics_after()
    return {n: int(diagnostics[n]) for n in names}


@pytest.mark.parametrize('request_, words', [
    ({'law': 'I', 'rho': 0.5}, 'conflicts with law I'),
    ({'law': 'III', 'D_star': -0.05}, 'conflicts with law III'),
])
def test_an_atomic_set_that_contradicts_its_law_is_refused(make_rig, request_, words):
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S)
    before = rig.get_parameters('law', 'rho', 'D_star')
    result = rig.set_parameters_atomically(**request_)
    assert not result.successful and words in result.reason
    assert rig.get_parameters('law', 'rho', 'D_star') == before
    assert counts(rig, 'parameters_rejected')['parameters_rejected'] == 1


def test_every_refused_set_is_counted_also_by_rclpys_own_checks(make_rig):
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S)
    refused = [rig.set_parameters(rho=1.5)[0],           # descriptor range
               rig.set_parameters(mu='five')[0],          # type
               rig.set_parameters(k=2e4)[0],              # read-only
               rig.set_parameters(law='V')[0],            # the node's own validation
               rig.set_parameters_atomically(mu=1e-6, sigma=1e6)]   # too stiff for real time
    assert not any(r.successful for r in refused), [r.reason for r in refused]
    assert 'too stiff' in refused[-1].reason
    assert counts(rig, 'parameters_rejected')['parameters_rejected'] == 5


@pytest.mark.parametrize('msg, words', [
    (Vector3(x=0.0, y=1e308, z=0.0), 'out of range'),
    (Vector3(x=0.0, y=2e4, z=0.0), 'exceeds the input limit'),
    (Vector3(x=0.0, y=0.1, z=0.5), 'z = 0.5 has no meaning'),
    (Vector3(x=math.nan, y=0.0, z=0.0), 'not finite'),
])
def test_a_refused_input_says_why_on_the_events_topic(make_rig, msg, words):
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S, units='si')
    rig.step()
    rig.pub_impulse.publish(msg)
    rejected = rig.wait_event('rejected')
    assert words in rejected['reason'] and rejected['input'] == 'impulse'
    assert not rig.events_of('disturbance', type='impulse')
    assert counts(rig, 'inputs_rejected')['inputs_rejected'] == 1


def test_malformed_cdr_is_refused_and_counted(make_rig):
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S)
    raw = rig.client.create_publisher(Float64, '/rig/drive_setpoint', 10)
    good = serialize_message(Float64(data=0.1))
    rig.spin_until(lambda: raw.get_subscription_count() > 0, what='discovery')
    # An unknown encapsulation, a short message, a cut header.  (Fast DDS itself refuses to
    # send trailing bytes for these fixed-size types; the decoder's own tests cover them.)
    bad = (b'\x00\x09\x00\x00' + good[4:], good[:6], good[:3])
    for data in bad:
        raw.publish(data)
    rig.spin_until(lambda: len(rig.events_of('rejected')) == len(bad), what='the refusals')
    assert all('malformed' in e['reason'] for e in rig.events_of('rejected'))
    assert counts(rig, 'inputs_malformed')['inputs_malformed'] == len(bad)
    assert rig.get_parameters('setpoint') == {'setpoint': 0.0}


def test_a_burst_of_inputs_is_applied_whole_and_in_order(make_rig):
    # Paused at 20 Hz: the held ticks apply the inputs, and this process's client, which takes
    # every topic of the rig, is not saturated by the state streams.  (bench/bench_rig.py
    # measures the drain rate of a free-running rig in its own process.)
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S, tick_rate=20.0)
    depth = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                       reliability=ReliabilityPolicy.RELIABLE)
    burst = rig.client.create_publisher(Vector3, '/rig/disturbance/impulse', depth)
    rig.spin_until(lambda: burst.get_subscription_count() > 0, what='discovery')
    n = 1000
    for k in range(n):
        burst.publish(Vector3(x=0.0, y=1e-6 * (k + 1), z=0.0))
    rig.spin_until(lambda: len(rig.events_of('disturbance', type='impulse')) == n,
                   what=f'{n} impulses applied', timeout=60.0)
    kicks = [e['d_xi2_dot'] for e in rig.events_of('disturbance', type='impulse')]
    assert kicks == pytest.approx([1e-6 * (k + 1) for k in range(n)], rel=1e-12)
    got = counts(rig, 'inputs_applied', 'inputs_rejected', 'inputs_lost')
    assert got == {'inputs_applied': n, 'inputs_rejected': 0, 'inputs_lost': 0}


def test_inputs_are_applied_while_the_executor_is_busy_elsewhere(make_rig):
    # The input topics have a process of their own: with the rig's executor not spinning at
    # all (as while it answers a slow service call), a burst is still taken and applied.
    # (A writer's history as deep as the burst: DDS sends to another process after the
    # writes, and a shallower one drops the oldest unsent.)
    rig = make_rig(tick_rate=20.0)
    n = 200
    burst = rig.client.create_publisher(Vector3, '/rig/disturbance/impulse', QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=n, reliability=ReliabilityPolicy.RELIABLE))
    rig.spin_until(lambda: burst.get_subscription_count() > 0, what='discovery')
    rig.executor.remove_node(rig.rig)
    for k in range(n):
        burst.publish(Vector3(x=0.0, y=1e-6 * (k + 1), z=0.0))
    rig.spin_until(lambda: len(rig.events_of('disturbance', type='impulse')) == n,
                   what=f'{n} impulses applied without the executor', timeout=30.0)
    kicks = [e['d_xi2_dot'] for e in rig.events_of('disturbance', type='impulse')]
    assert kicks == pytest.approx([1e-6 * (k + 1) for k in range(n)], rel=1e-12)
    rig.executor.add_node(rig.rig)


def test_every_service_call_of_a_burst_is_answered(make_rig):
    rig = make_rig()
    futures = []
    for k in range(200):
        client, request = [(rig.srv_step, Trigger.Request()),
                           (rig.srv_pause, SetBool.Request(data=True)),
                           (rig.srv_reset, Trigger.Request())][k % 3]
        futures.append(client.call_async(request))
    rig.spin_until(lambda: all(f.done() for f in futures), what='200 answers', timeout=30.0)
    answers = [f.result() for f in futures]
    assert all(a.success for a in answers), [a.message for a in answers if not a.success]


def test_the_achieved_real_time_factor_stays_a_number_across_resets(make_rig):
    # A reset puts tau back to 0: the achieved factor of the window that holds it is still
    # the tau advanced over the wall time, a finite number >= 0, never a negative one.  (How
    # close it comes to the target is a figure of bench/bench_rig.py.)
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S, start_paused=False, tick_rate=100.0)
    rig.diagnostics_after()
    first = len(rig.diagnostics)
    for run in (1, 2):
        assert rig.call(rig.srv_reset, Trigger.Request()).success
        rig.spin_until(lambda: len(rig.events_of('reset')) == run, what=f'reset {run}')
        # Built after the reset's tick, and the new run has advanced: the windows up to this
        # one hold the reset and ticks on either side of it.
        rig.spin_until(lambda: float(rig.diagnostics_after()['tau']) > 0.0,
                       what=f'tau advancing after reset {run}')
    windows = rig.diagnostics[first:]
    assert len(windows) >= 2
    for diagnostics in windows:
        achieved = float(diagnostics['real_time_factor_achieved'])
        assert math.isfinite(achieved) and achieved >= 0.0, diagnostics


def test_a_second_rig_cannot_record_to_a_path_in_use(make_rig, tmp_path):
    path = tmp_path / 'shared.mcap'
    first = make_rig(record=True, record_path=str(path))
    first.step(2)
    from rclpy.parameter import Parameter
    from stickslip_ros.ros.rig_node import RigNode
    second = RigNode(context=first.context, parameter_overrides=[
        Parameter('start_paused', value=True), Parameter('record_path', value=str(path))],
        namespace='/other')
    try:
        result = second.set_parameters([Parameter('record', value=True)])[0]
        assert not result.successful and str(path) in result.reason
        assert second.get_parameter('record').value is False
    finally:
        second.destroy_node()
    # the first rig's session is intact
    first.step(2)
    assert first.call(first.srv_record, SetBool.Request(data=False)).success
    from stickslip_ros.sessions.resim import resimulate
    assert resimulate(path).ok


def test_two_rigs_with_one_name_are_told_of(make_rig, capfd):
    from rclpy.parameter import Parameter
    from stickslip_ros.ros.rig_node import RigNode
    rig = make_rig()
    twin = RigNode(context=rig.context, parameter_overrides=[
        Parameter('start_paused', value=True)])
    rig.executor.add_node(twin)
    try:
        rig.spin_until(lambda: 'nodes named /rig on this graph' in capfd.readouterr().err,
                       what='the warning', timeout=10.0)
    finally:
        rig.executor.remove_node(twin)
        twin.destroy_node()


@pytest.mark.parametrize('d_star', [10.0, 100.0])
def test_a_diverging_law_pauses_the_rig_and_it_stays_responsive(make_rig, d_star):
    # Negative damping 2 (D - D*) far below zero: the sliding grows without bound.  The rig
    # reports a fault and pauses; services, parameters and diagnostics go on.
    rig = make_rig(start_paused=False, tick_rate=100.0)
    result = rig.set_parameters_atomically(law='custom', D_star=d_star)
    assert result.successful, result.reason
    rig.spin_until(lambda: rig.events_of('fault'), what='the fault', timeout=30.0)
    fault = rig.events_of('fault')[-1]
    assert 'diverges' in fault['reason'] and 'paused' in fault['reason']
    diagnostics = rig.diagnostics_after()
    assert diagnostics['paused'] == 'True' and int(diagnostics['integrator_errors']) == 1
    assert rig.get_parameters('D_star') == {'D_star': d_star}
    assert rig.pause(False) is not None       # answered (the diverged state faults again)
    # A reset with a stable law runs again: the law set on the faulted rig is the next run's,
    # and the reset is applied in its own call however long the inputs before it take.
    assert rig.set_parameters(law='II')[0].successful
    response = rig.call(rig.srv_reset, Trigger.Request())
    assert response.success, response.message
    status = rig.device('status')
    assert status['params']['law'] == 'II' and not status['fault']
    faults = len(rig.events_of('fault'))
    rig.pause(False)
    before = len(rig.joints)
    # 100 Hz at omega0 = 100 rad/s: tau 1 a tick, so 20 ticks pass the tau of the fault (12)
    rig.spin_until(lambda: len(rig.joints) > before + 20, what='ticks after the reset')
    assert all(math.isfinite(x) for j in rig.joints[before:] for part in j[1:] for x in part)
    assert len(rig.events_of('fault')) == faults


def test_parameters_the_rig_cannot_integrate_in_real_time_are_refused(make_rig):
    rig = make_rig(start_paused=False, tick_rate=100.0)
    result = rig.set_parameters_atomically(mu=1e-5, sigma=1e5)
    assert not result.successful and 'too stiff for real time' in result.reason
    assert rig.get_parameters('mu', 'sigma') == {'mu': 5.0, 'sigma': 10.0}


def test_a_record_path_that_cannot_be_written_is_refused_when_set(make_rig, tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S)
    before = rig.get_parameters('record_path')
    result, = rig.set_parameters(record_path=str(blocker / 'session.mcap'))
    assert not result.successful and str(blocker) in result.reason
    assert rig.get_parameters('record_path') == before
    assert counts(rig, 'parameters_rejected')['parameters_rejected'] == 1


def test_a_full_disk_while_recording_turns_record_false_and_says_why(make_rig, tmp_path):
    # root only (a tmpfs): a real ENOSPC; test_a_file_size_limit_... is the no-root case
    from session_files import small_tmpfs
    with small_tmpfs(tmp_path / 'disk', size='64k') as disk:
        rig = make_rig(start_paused=False, tick_rate=200.0,
                       record_path=str(disk / 'session.mcap'))
        assert rig.call(rig.srv_record, SetBool.Request(data=True)).success
        assert rig.get_parameters('record') == {'record': True}
        rig.spin_until(lambda: rig.diagnostics and rig.diagnostics[-1].get('recorder_last_error'),
                       what='the disk to fill', timeout=60.0)
        diagnostics = rig.diagnostics[-1]
        assert diagnostics['recorder_state'] == 'off'
        assert 'No space left on device' in diagnostics['recorder_last_error']
        assert rig.get_parameters('record') == {'record': False}
        # the rig goes on while the disk is full: ticks keep coming, and it answers (its tick
        # rate meanwhile is bench/bench_faults.py's figure)
        ticks = len(rig.joints)
        rig.spin_until(lambda: len(rig.joints) >= ticks + 50, what='ticks on a full disk')
        assert rig.get_parameters('record') == {'record': False}
        rig.destroy()       # the recorder's file closed before the tmpfs goes


def test_a_file_size_limit_while_recording_turns_record_false_and_says_why(rclpy_context,
                                                                           tmp_path):
    # no root: the rig in a child process whose files may not pass 64 KiB (RLIMIT_FSIZE)
    import subprocess
    import sys
    import time

    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from session_files import file_size_limit

    path = tmp_path / 'session.mcap'
    child = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.rig_main', '--ros-args', '-p',
         'start_paused:=false', '-p', 'tick_rate:=200.0', '-p', 'units:=dimensionless', '-p',
         'record:=true', '-p', f'record_path:={path}', '-p', 'foxglove_port:=0'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        preexec_fn=file_size_limit(64 * 1024))
    node = rclpy.create_node('rig_faults_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    joints, diagnostics = [], []

    def on_diagnostics(msg):
        diagnostics.extend({kv.key: kv.value for kv in status.values}
                           for status in msg.status if status.name.startswith('rig'))

    def spin_until(predicate, what):
        end = time.monotonic() + 120
        while not predicate():
            assert child.poll() is None, f'the rig exited with {child.returncode}'
            if time.monotonic() > end:
                raise AssertionError(f'timed out waiting for {what}')
            executor.spin_once(timeout_sec=0.01)
    try:
        node.create_subscription(JointState, '/rig/joint_states', joints.append,
                                 qos_profile_sensor_data)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        spin_until(lambda: diagnostics and diagnostics[-1].get('recorder_last_error'),
                   'the file to reach its limit')
        assert diagnostics[-1]['recorder_state'] == 'off'
        assert 'File too large' in diagnostics[-1]['recorder_last_error']
        # the rig goes on: ticks keep coming, and it answers
        ticks = len(joints)
        spin_until(lambda: len(joints) >= ticks + 50, 'ticks after the write error')
        params = AsyncParameterClient(node, 'rig')
        assert params.wait_for_services(timeout_sec=60)
        future = params.get_parameters(['record'])
        spin_until(future.done, 'get_parameters')
        assert parameter_value_to_python(future.result().values[0]) is False
        assert path.stat().st_size <= 64 * 1024
    finally:
        executor.shutdown()
        node.destroy_node()
        child.terminate()
        child.wait(timeout=60)


def test_a_service_answers_busy_when_a_tick_holds_the_rig(make_rig):
    from rig_test_firmware import NAME
    rig = make_rig(firmware=NAME)
    assert rig.device('hold')                    # the device's rig held, as by a long tick
    try:
        answer = rig.call(rig.srv_step, Trigger.Request())
        law = rig.get_parameters('law')          # parameters answer meanwhile
    finally:
        rig.device('release')
    assert not answer.success and 'rig busy' in answer.message
    assert law == {'law': 'II'}
    assert rig.call(rig.srv_step, Trigger.Request()).success


def test_every_parameter_set_of_a_burst_is_answered(make_rig):
    from rclpy.parameter import Parameter
    rig = make_rig()
    assert rig.params.wait_for_services(timeout_sec=10.0)
    values = [0.01 + 1e-4 * k for k in range(400)]
    futures = [rig.params.set_parameters([Parameter('u', value=v)]) for v in values]
    rig.spin_until(lambda: all(f.done() for f in futures), what='400 answers', timeout=60.0)
    reasons = [r.reason for f in futures for r in f.result().results if not r.successful]
    assert len([f for f in futures if f.result().results]) == 400 and reasons == []
    assert rig.get_parameters('u') == {'u': values[-1]}


def test_every_applied_setpoint_is_recorded_also_one_equal_to_the_current(make_rig, tmp_path):
    from stickslip_ros.sessions import SessionReader
    path = tmp_path / 'session.mcap'
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S, tick_rate=20.0, record_path=str(path))
    assert rig.call(rig.srv_record, SetBool.Request(data=True)).success
    # each value twice: the second is a setpoint equal to the current one
    values = [0.5 + 0.01 * (k // 2) for k in range(50)]
    for v in values:
        rig.pub_setpoint.publish(Float64(data=v))
    rig.spin_until(lambda: int(rig.diagnostics_after()['inputs_applied']) >= 50,
                   what='50 setpoints applied', timeout=30.0)
    assert counts(rig, 'inputs_applied', 'inputs_rejected') == {'inputs_applied': 50,
                                                                'inputs_rejected': 0}
    assert rig.call(rig.srv_record, SetBool.Request(data=False)).success
    with SessionReader(str(path)) as session:
        recorded = [m.message.data for m in session.messages('/rig/drive_setpoint')]
    assert recorded == values


def test_inputs_lost_in_transport_are_counted_and_warned_of_once_a_period(rclpy_context):
    # The input process's handler: DDS's message-lost event is asked for on each input topic,
    # each count goes to the device, and one warning a period says so.
    from types import SimpleNamespace
    import rclpy
    from rclpy.event_handler import QoSSubscriptionEventType
    from stickslip_ros.core import Scales
    from stickslip_ros.rig import messages
    from stickslip_ros.rig.hardware import Joints
    from stickslip_ros.rig.units import Units
    from stickslip_ros.ros.rig_inputs import InputHandler, subscribe
    counted, warnings = [], []
    handler = InputHandler(Units(Scales(1.0, 1e4, 10.0), 'dimensionless'), lambda item: None,
                           lambda name, n: counted.append((name, n)), lambda v: None,
                           warnings.append)
    node = rclpy.create_node('lost_inputs', context=rclpy_context)
    try:
        names = {s.topic.name: '/lost' + s.topic.name[1:] for s in messages.INPUT_TOPICS}
        subscriptions = subscribe(node, handler, names, Joints())
        lost = QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST
        for spec in messages.INPUT_TOPICS:
            handlers = subscriptions[spec.topic.name].event_handlers
            assert [h.event_type for h in handlers] == [lost], spec.kind
    finally:
        node.destroy_node()
    impulse, = [s for s in messages.INPUT_TOPICS if s.kind == 'impulse']
    for change in (3, 4):                  # what rclpy hands the callback: the count's change
        handler.lost(impulse, SimpleNamespace(total_count_change=change))
    assert counted == [('inputs_lost', 3), ('inputs_lost', 4)]
    assert warnings == ['3 impulse inputs lost in transport (3 in all): the sender outpaces '
                        'the rig']


def test_every_parameter_refuses_a_wrong_type_and_values_out_of_its_range(make_rig):
    from stickslip_ros.ros.rig_parameters import PARAMETERS
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S)
    before = rig.get_parameters(*PARAMETERS)
    wrong_type = {float: 'five', int: 'five', bool: 'yes', str: 1.5}
    tried = []
    for name, (default, _, extras) in PARAMETERS.items():
        bad = [wrong_type[type(default)]]
        for kind in ('floating_point_range', 'integer_range'):
            for r in extras.get(kind, []):
                bad += [r.from_value - 1, r.to_value + 1 + abs(r.to_value)]
        if 'floating_point_range' in extras:
            bad.append(math.nan)
        for value in bad:
            result, = rig.set_parameters(**{name: value})
            assert not result.successful and result.reason, (name, value)
            tried.append(name)
    assert set(tried) == set(PARAMETERS) and len(tried) > 2 * len(PARAMETERS)
    assert rig.get_parameters(*PARAMETERS) == before
    assert counts(rig, 'parameters_rejected')['parameters_rejected'] == len(tried)

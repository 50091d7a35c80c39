"""
Defects of the rig node an outside attack found (issue 20): each pinned by a test.

Launch-free, as test_rig_faults.py (test/rig_harness.py): the node in-process on the test's
Context, a client node over DDS; the signal cases run the rig as a process of its own
(test/signalled_rig.py).
"""

import math
import os
import signal
import subprocess

import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

# A client that keeps every reply of a burst (rclpy's default service QoS keeps 10).
DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                  reliability=ReliabilityPolicy.RELIABLE)


def counts(rig, *names):
    diagnostics = rig.diagnostics_after()
    return {n: int(diagnostics[n]) for n in names}


# ------------------------------------------------------------------ item 1: ranges

# Every ranged parameter just outside its range [lo, hi] (mu, sigma, ... as core.RANGES and
# the table of rig_parameters state them): within rclpy's relative tolerance of 1e-6 for a
# bound, and -1e-12 / +1e-12 beside a bound of 0, which rclpy's check refuses itself.
JUST_OUTSIDE = [
    ('mu', 1e6 * (1 + 1e-7)), ('mu', 1e-6 * (1 - 1e-7)),
    ('sigma', 1e6 * (1 + 1e-7)), ('sigma', 1e-6 * (1 - 1e-7)),
    ('D', 100.0 * (1 + 1e-7)), ('D', -1e-12),
    ('v', 1e4 * (1 + 1e-7)), ('v', -1e4 * (1 + 1e-7)),
    ('a', 1e-12), ('a', -1e3 * (1 + 1e-7)),
    ('u', 1e4 * (1 + 1e-7)), ('u', -1e-12),
    ('alpha', 1e3 * (1 + 1e-7)), ('alpha', -1e-12),
    ('setpoint', 1e4 * (1 + 1e-7)), ('setpoint', -1e4 * (1 + 1e-7)),
    ('rho', 1.0000001), ('rho', -1e-12),
    ('D_star', 100.0 * (1 + 1e-7)), ('D_star', -100.0 * (1 + 1e-7)),
    ('perturbation_size', 1.0000001), ('perturbation_size', -1e-12),
    ('tick_rate', 1.0 * (1 - 1e-7)), ('tick_rate', 5000.0 * (1 + 1e-7)),
    ('real_time_factor', 1e-3 * (1 - 1e-7)), ('real_time_factor', 1e3 * (1 + 1e-7)),
    ('input_limit', 1e-6 * (1 - 1e-7)), ('input_limit', 1e12 * (1 + 1e-7)),
    ('perturbation_seed', -1), ('perturbation_seed', 2**31),
]
RANGED = sorted({name for name, _ in JUST_OUTSIDE} | {'law'})


def test_a_value_just_outside_its_range_is_refused_with_its_reason(make_rig):
    rig = make_rig()
    before = rig.get_parameters(*RANGED)
    accepted = []
    for name, value in JUST_OUTSIDE:
        result = rig.set_parameters(**{name: value})[0]
        if result.successful or not result.reason:
            accepted.append((name, value, result.successful, result.reason))
    assert accepted == []
    assert rig.get_parameters(*RANGED) == before
    assert rig.device('status')['params'] == rig.rig._params.as_dict()
    got = counts(rig, 'parameters_rejected', 'parameter_changes')
    assert got == {'parameters_rejected': len(JUST_OUTSIDE), 'parameter_changes': 0}


def test_a_value_on_its_bound_is_taken(make_rig):
    rig = make_rig()
    results = rig.set_parameters(rho=1.0, D=0.0, a=0.0, tick_rate=1.0)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert rig.get_parameters('rho', 'law', 'D', 'a') == {
        'rho': 1.0, 'law': 'custom', 'D': 0.0, 'a': 0.0}


# ------------------------------------------------------------------ item 2: bursts

N_CALLS = 500


def _all_answered(rig, futures, what):
    rig.spin_until(lambda: all(f.done() for f in futures), timeout=120.0,
                   what=f'{len(futures)} answers to {what} '
                        f'({sum(f.done() for f in futures)} came)')
    return [f.result() for f in futures]


def test_a_burst_of_calls_of_each_kind_is_answered_whole(make_rig):
    # A client that keeps its replies: the rig answers every call of a burst.
    rig = make_rig()
    params = AsyncParameterClient(rig.client, 'rig', qos_profile=DEEP)
    assert params.wait_for_services(timeout_sec=15.0)
    models = ['one_mass' if k % 2 == 0 else 'two_mass' for k in range(N_CALLS)]
    answers = _all_answered(rig, [params.set_parameters([Parameter('model', value=m)])
                                  for m in models], 'set_parameters')
    assert [a.results[0].successful for a in answers] == [True] * N_CALLS
    assert rig.get_parameters('model') == {'model': models[-1]}
    kinds = [(rig.srv_pause, SetBool.Request(data=True)),
             (rig.srv_reset, Trigger.Request()),
             (rig.srv_step, Trigger.Request()),
             (rig.srv_record, SetBool.Request(data=False))]
    for client, request in kinds:
        assert client.wait_for_service(timeout_sec=15.0)
        answers = _all_answered(rig, [client.call_async(request) for _ in range(N_CALLS)],
                                client.srv_name)
        assert [a.success for a in answers] == [True] * N_CALLS, client.srv_name
    # 500 steps of tau 2 each (50 Hz, omega0 = 100 rad/s: dtau = 100 / 50) after the resets
    assert rig.step() == pytest.approx(2.0 * (N_CALLS + 1), rel=1e-12)


# ------------------------------------------------------------------ item 3: stall watch

def _numbers(diagnostics, *keys):
    out = {}
    for key in keys:
        try:
            out[key] = float(diagnostics[key])
        except ValueError:
            out[key] = diagnostics[key]
    return out


def test_slow_ticks_are_not_a_stall_and_their_rate_is_a_number(make_rig):
    rig = make_rig(start_paused=False, tick_rate=50.0)
    result = rig.set_parameters_atomically(tick_rate=1.0, real_time_factor=1000.0)
    assert result.successful, result.reason
    assert rig.call(rig.srv_reset, Trigger.Request()).success
    seen = []
    # three 1 s windows after the first 1 Hz tick of the reset run
    first = int(rig.diagnostics_after()['ticks_total'])
    rig.spin_until(lambda: int(rig.diagnostics[-1]['ticks_total']) > first,
                   what='a 1 Hz tick', timeout=30.0)
    for _ in range(3):
        seen.append(_numbers(rig.diagnostics_after(), 'tick_stalled_s', 'tick_rate_achieved'))
    assert [d['tick_stalled_s'] for d in seen] == [0.0] * 3, seen
    assert all(isinstance(d['tick_rate_achieved'], float)
               and math.isfinite(d['tick_rate_achieved']) and d['tick_rate_achieved'] > 0
               for d in seen), seen


def test_the_first_diagnostics_carry_no_nan(make_rig):
    rig = make_rig(start_paused=False)
    rig.spin_until(lambda: any(d['sequence'] == '0' for d in rig.diagnostics),
                   what='the first diagnostics')
    first = next(d for d in rig.diagnostics if d['sequence'] == '0')
    assert [k for k, v in first.items() if 'nan' in v.lower()] == []


# ------------------------------------------------------------------ item 5: record reason

def test_a_refused_recording_says_why_in_its_answer(make_rig):
    rig = make_rig(record_path='/proc/x.mcap')
    response = rig.call(rig.srv_record, SetBool.Request(data=True))
    assert not response.success
    assert 'No such file or directory' in response.message and '/proc/x.mcap' in response.message
    assert rig.get_parameters('record') == {'record': False}


# ------------------------------------------------------------------ item 9: payloads

def test_an_empty_or_short_payload_is_counted_as_malformed(make_rig):
    # Fast DDS delivers no payload shorter than its type between processes (the input
    # process never sees one): these come as another transport's do (Foxglove), through the
    # input topic's callback in the node.
    rig = make_rig()
    inputs = rig.rig.inputs.subscriptions
    impulse, stop = inputs['~/disturbance/impulse'], inputs['~/disturbance/stop']
    # A Vector3 is 4 + 3 * 8 = 28 bytes of CDR, an Empty 4 + 1.
    impulse.callback(b'')
    impulse.callback(b'\x00\x01\x00\x00' + bytes(23))     # 27 bytes
    stop.callback(b'')
    rig.spin_until(lambda: len(rig.events_of('rejected')) == 3, what='three refusals')
    assert all('malformed' in e['reason'] or 'short' in e['reason']
               for e in rig.events_of('rejected'))
    assert not rig.events_of('disturbance')
    assert counts(rig, 'inputs_malformed', 'inputs_applied') == {
        'inputs_malformed': 3, 'inputs_applied': 0}


# ------------------------------------------------------------------ item 9: one name twice

def test_both_rigs_of_one_name_warn(make_rig, rclpy_context):
    from stickslip_ros.ros.rig_node import RigNode
    rig = make_rig()
    warnings = []
    rosout = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
    rig.client.create_subscription(
        Log, '/rosout', lambda m: warnings.append(m.msg) if 'nodes named /rig' in m.msg else None,
        rosout)
    # the first rig has made its start-up check before the second exists
    rig.spin_until(lambda: any(d['sequence'] == '2' for d in rig.diagnostics),
                   what='the first rig past its start-up check')
    twin = RigNode(context=rclpy_context, parameter_overrides=[
        Parameter('start_paused', value=True), Parameter('tick_rate', value=50.0)])
    rig.executor.add_node(twin)
    try:
        rig.spin_until(lambda: len(warnings) >= 2, what='a warning of each rig', timeout=30.0)
    finally:
        rig.executor.remove_node(twin)
        twin.destroy_node()
    assert all('2 nodes named /rig' in w for w in warnings), warnings


# ------------------------------------------------------------------ issue 19: reset a fault

def test_a_reset_recovers_a_faulted_rig_whose_inputs_wait(make_rig):
    # A machine so busy that the tick thread never gets to the queue (it is stopped here) and
    # each input takes longer than a tick's share for inputs: only services apply inputs, and
    # the law set after the fault waits in the queue with the reset.
    from rig_test_firmware import NAME
    rig = make_rig(firmware=NAME)
    assert rig.device('stop_ticks')
    rig.device('set', 'input_share', 1e-12)
    assert rig.set_parameters_atomically(law='custom', D_star=10.0).successful
    for _ in range(20):
        rig.call(rig.srv_step, Trigger.Request())
        if rig.events_of('fault'):
            break
    rig.wait_event('fault')
    assert rig.set_parameters(law='II')[0].successful
    response = rig.call(rig.srv_reset, Trigger.Request())
    assert response.success, response.message
    assert rig.get_parameters('law', 'D_star') == {'law': 'II', 'D_star': 0.0}
    assert rig.device('status')['params']['law'] == 'II'
    faults = len(rig.events_of('fault'))
    # past the tau of the fault (about 6.4; tau 2 a step) with the stable law
    assert rig.step(10) == pytest.approx(20.0, rel=1e-12)
    assert len(rig.events_of('fault')) == faults and not rig.device('status')['fault']


# ------------------------------------------------------------------ item 7: two signals

@pytest.mark.parametrize('second, gap_s', [
    (signal.SIGINT, 0.02), (signal.SIGINT, 0.0), (signal.SIGTERM, 0.02),
    (signal.SIGINT, 0.1)])     # (the second after the file: the interpreter's teardown)
def test_a_second_signal_still_finalizes_the_recording(tmp_path, monkeypatch, second, gap_s):
    import time
    import signalled_rig
    started = []

    class Recorded(subprocess.Popen):

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            started.append(self)
    monkeypatch.setattr(signalled_rig.subprocess, 'Popen', Recorded)

    def first_sigint():
        os.kill(started[-1].pid, signal.SIGINT)
        # the spacing of the two signals is the case itself (two Ctrl-C 20 ms apart)
        time.sleep(gap_s)
    out, _, topics = signalled_rig.signal_a_recording_rig(
        signalled_rig.RIG, tmp_path / 'session.mcap', second, first_sigint)
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out
    assert topics['/rig/joint_states'] > 0

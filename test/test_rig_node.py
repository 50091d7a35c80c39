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
The rig node over real DDS, launch-free: a Context per test, the rig and a client node.

The rig runs in lockstep (start_paused, ~/step) so that every check is deterministic;
the expected values come from the batch integrator (stickslip_ros.core.simulate)
over the same tau, never from the node's own output.  Default scales: m = 1 kg,
k = 1e4 N/m (omega0 = 100 rad/s), R_S = 10 N; tick_rate 50 Hz, so one step is
tau = 2 (real_time_factor 1).
"""

import math
import os
import signal
import subprocess
import sys

from geometry_msgs.msg import Vector3
import numpy as np
import pytest
from rig_harness import all_finite, QUICK_DIAGNOSTICS_S
from signalled_rig import RIG, signal_a_recording_rig, stick, stuck_rig
from std_msgs.msg import Empty, Float64
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.core import (Displacement, HybridIntegrator, Impulse, Parameters, Scales,
                                simulate, Stop)
from stickslip_ros.rig.events import event_records

OMEGA0 = 100.0
PAPER = Parameters.paper(law='II')


def ns(tau):
    """Stamp of a tau at omega0 = 100 rad/s (t = tau / omega0)."""
    return round(tau * 1e9 / OMEGA0)


def state_of(joint):
    """(xi1, xi2, xi1_dot, xi2_dot, contact_force) of a joint_states sample."""
    _, pos, vel, eff = joint
    return np.array([pos[0], pos[1], vel[0], vel[1], eff[1]])


def samples_state(samples, i):
    """Return the same five quantities of a batch sample."""
    return np.array([samples.xi1[i], samples.xi2[i], samples.xi1_dot[i], samples.xi2_dot[i],
                     samples.contact_force[i]])


def assert_published_as_batch(rig, tau, samples, i):
    """Assert that the state the rig published at ``tau`` is batch sample i, to 1e-9."""
    np.testing.assert_allclose(state_of(rig.joint_at(ns(tau))), samples_state(samples, i),
                               rtol=0, atol=1e-9)


def test_pause_and_step_follow_the_batch_integrator(make_rig):
    rig = make_rig()
    n, dtau = 20, 2.0
    taus = [rig.step() for _ in range(n)]
    assert taus == pytest.approx(dtau * np.arange(1, n + 1), rel=1e-12)
    run = simulate(PAPER, n * dtau, dt=dtau)
    for k, tau in enumerate(taus, start=1):
        assert_published_as_batch(rig, tau, run.samples, k)
    # Paused, the state keeps being published with tau frozen.
    before = len(rig.joints)
    rig.spin_until(lambda: len(rig.joints) >= before + 3, what='paused publishing')
    assert {j[0] for j in rig.joints[before:]} == {ns(taus[-1])}
    # Step is refused while running.
    rig.pause(False)
    response = rig.call(rig.srv_step, Trigger.Request())
    assert not response.success and 'paused' in response.message


def test_resuming_does_not_jump(make_rig):
    # Paused, the rig goes on ticking (each tick publishes its state again).  Resumed, each of
    # its ticks advances one step of tau 2, and one more for each deadline its loop counts as
    # overrun: the paused ticks (25 here, tau 50) are not made up for.
    rig = make_rig()
    tau = rig.step(3)
    paused = rig.wait_samples(25, what='ticks while paused')
    assert {j[0] for j in paused} == {ns(tau)}
    before = rig.device('stats')           # the device's tick loop, since its start
    assert rig.pause(False) == pytest.approx(tau)
    rig.spin_until(lambda: rig.joints[-1][0] > ns(tau), what='ticks after resuming')
    tau_end = rig.pause(True)
    after = rig.device('stats')
    steps = round((tau_end - tau) / 2.0)
    assert steps >= 1 and tau_end == pytest.approx(tau + 2.0 * steps)
    assert steps <= (after.ticks - before.ticks) + (after.overruns - before.overruns)
    assert rig.step() == pytest.approx(tau_end + 2.0)


def test_setpoint_ramps_the_drive_at_rate_a(make_rig):
    # SI units: the setpoint is a drive velocity in m/s; a = -0.01 for a short ramp.
    rig = make_rig(units='si', a=-0.01)
    scales = Scales(1.0, 1e4, 10.0)
    to_si = scales.X0 * scales.omega0                     # m/s per unit of xi'
    tau = rig.step(2)
    # The paper's drive decelerates towards 0 from v = 0.3 pi; a setpoint of 1.2 turns it
    # around: it accelerates at |a| from where it is and then holds 1.2.
    rig.pub_setpoint.publish(Float64(data=1.2 * to_si))
    event = rig.wait_event('disturbance', type='setpoint')
    assert event['tau'] == pytest.approx(tau, abs=1e-12)  # at the tick boundary it arrived at
    assert event['velocity'] == pytest.approx(1.2)
    assert rig.get_parameters('setpoint')['setpoint'] == pytest.approx(1.2)
    w0 = PAPER.v - 0.01 * tau
    for k in range(1, 21):
        rig.step()
        rig.wait_float('drive_velocity', min(1.2, w0 + 0.01 * 2.0 * k) * to_si, abs=1e-9 * to_si)
    assert rig.floats['drive_velocity'][-1] == pytest.approx(1.2 * to_si)
    rig.wait_event('setpoint_reached')


def test_stop_sticks_the_mass_at_the_next_tick(make_rig):
    rig = make_rig()
    tau = rig.step(5)
    rig.pub_stop.publish(Empty())
    stop = rig.wait_event('disturbance', type='stop')
    stick = rig.wait_event('stick')
    assert stop['tau'] == stick['tau'] == pytest.approx(tau, abs=1e-12)
    assert stick['mode_before'] == 'slip_forward' and stick['mode_after'] == 'stick'
    assert stick['state']['xi2_dot'] == 0.0
    # The tick that applied it published m at rest, in the stick phase, at the same stamp.
    rig.spin_until(lambda: rig.phases[-1] == 'stick', what='phase stick')
    rig.spin_until(lambda: rig.joints[-1][0] == ns(tau) and rig.joints[-1][2][1] == 0.0,
                   what='xi2_dot = 0 published')
    taus = [rig.step() for _ in range(10)]
    run = simulate(PAPER, taus[-1], dt=2.0, disturbances=[Stop(tau=tau)])
    for k, t in enumerate(taus, start=6):
        assert_published_as_batch(rig, t, run.samples, k)


def test_impulse_and_displacement_apply_at_the_tick_boundary(make_rig):
    rig = make_rig()
    tau1 = rig.step(3)
    rig.pub_impulse.publish(Vector3(x=0.1, y=0.2, z=0.0))
    kick = rig.wait_event('disturbance', type='impulse')
    assert kick['tau'] == pytest.approx(tau1, abs=1e-12)
    assert (kick['d_xi1_dot'], kick['d_xi2_dot']) == (0.1, 0.2)
    tau2 = rig.step(2)
    moved = rig.joint_at(ns(tau2))
    rig.pub_displacement.publish(Vector3(x=-0.05, y=0.03, z=0.0))
    shift = rig.wait_event('disturbance', type='displacement')
    assert shift['tau'] == pytest.approx(tau2, abs=1e-12)
    # The state jumped by the displacement at tau2 (same stamp, published after it).
    rig.spin_until(lambda: rig.joints[-1][1] != moved[1], what='displaced state')
    after = rig.joints[-1]
    assert after[0] == ns(tau2)
    assert after[1][0] - moved[1][0] == pytest.approx(-0.05, abs=1e-12)
    assert after[1][1] - moved[1][1] == pytest.approx(0.03, abs=1e-12)
    taus = [rig.step() for _ in range(8)]
    run = simulate(PAPER, taus[-1], dt=2.0, disturbances=[
        Impulse(tau=tau1, d_xi1_dot=0.1, d_xi2_dot=0.2),
        Displacement(tau=tau2, d_xi1=-0.05, d_xi2=0.03)])
    for k, t in enumerate(taus, start=6):
        assert_published_as_batch(rig, t, run.samples, k)


def test_bad_inputs_are_rejected_counted_and_change_nothing(make_rig):
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S)
    tau = rig.step(2)
    before = state_of(rig.joint_at(ns(tau)))
    rig.pub_setpoint.publish(Float64(data=math.nan))
    rig.pub_impulse.publish(Vector3(x=0.0, y=math.inf, z=0.0))
    rig.pub_displacement.publish(Vector3(x=1e9, y=0.0, z=0.0))   # beyond input_limit
    rig.pub_impulse.publish(Vector3(x=0.0, y=0.0, z=math.nan))
    rig.spin_until(lambda: int(rig.diagnostics_after()['inputs_rejected']) == 4,
                   what='4 rejected inputs in /diagnostics')
    assert not rig.events_of('disturbance')
    assert rig.get_parameters('setpoint')['setpoint'] == 0.0
    # The ticks after the refusals publish the state of before them.
    for joint in rig.wait_samples(3, what='ticks after the refusals'):
        np.testing.assert_array_equal(state_of(joint), before)
    assert all_finite(rig)


def test_reset_returns_to_the_trivial_solution(make_rig):
    rig = make_rig()
    rig.step(4)
    rig.pub_stop.publish(Empty())
    rig.wait_event('stick')
    rig.step(3)
    response = rig.call(rig.srv_reset, Trigger.Request())
    assert response.success
    reset = rig.wait_event('reset')
    assert reset['tau'] == 0.0 and reset['mode_after'] == 'slip_forward'
    initial = HybridIntegrator(PAPER).snapshot()
    expected = [initial.xi1, initial.xi2, initial.xi1_dot, initial.xi2_dot,
                initial.contact_force]
    np.testing.assert_allclose(state_of(rig.joint_at(0)), expected, rtol=0, atol=1e-12)
    # After the reset the steps count from tau = 0 again and follow the undisturbed run.
    tau = rig.step(2)
    assert tau == pytest.approx(4.0)
    run = simulate(PAPER, 4.0, dt=2.0)
    assert_published_as_batch(rig, 4.0, run.samples, 2)


@pytest.mark.parametrize('name, value, why', [
    ('rho', 1.5, 'range'),                 # rho > 1
    ('D', math.nan, 'range'),
    ('a', 0.1, 'range'),                   # a must be <= 0
    ('sigma', math.inf, 'range'),
    ('law', 'V', 'law'),
    ('model', 'three_mass', 'model'),
    ('direction', 'sideways', 'direction'),
    ('mu', 'five', 'type'),
    ('units', 'dimensionless', 'read-only'),
    ('k', 2e4, 'read-only'),
    ('tick_rate', 0.0, 'range'),
])
def test_bad_parameters_are_rejected_with_a_reason(make_rig, name, value, why):
    rig = make_rig()
    names = ('mu', 'sigma', 'D', 'a', 'law', 'rho', 'D_star', 'model', 'direction', 'units',
             'k', 'tick_rate')
    before = rig.get_parameters(*names)
    result, = rig.set_parameters(**{name: value})
    assert not result.successful
    assert result.reason and (name in result.reason or why in result.reason.lower())
    assert rig.get_parameters(*names) == before
    # Nothing changed in the physics either: the run still follows the paper's parameters.
    tau = rig.step(3)
    run = simulate(PAPER, tau, dt=2.0)
    assert_published_as_batch(rig, tau, run.samples, 3)
    assert not rig.events_of('disturbance', type='parameters')


def test_accepted_parameter_changes_take_effect_at_the_next_tick(make_rig):
    rig = make_rig()
    tau = rig.step(3)
    result, = rig.set_parameters(law='IV')
    assert result.successful, result.reason
    # The law's preset is mirrored into rho and D_star; an integer is taken for a double.
    assert rig.get_parameters('rho', 'D_star') == {'rho': 0.75, 'D_star': -0.02}
    result, = rig.set_parameters(u=1)
    assert result.successful, result.reason
    change = rig.wait_event('disturbance', type='parameters')
    assert change['tau'] == pytest.approx(tau, abs=1e-12)
    taus = [rig.step() for _ in range(5)]
    rig.wait_event('disturbance', type='parameters', changed={'u': 1.0})
    # Compare with a batch run that switches to law IV and u = 1 at the same tau.
    batch = HybridIntegrator(PAPER)
    batch.advance(tau)
    batch.set_parameters(PAPER.replace(law='IV', u=1.0))
    for t in taus:
        batch.advance(t)
        s = batch.snapshot()
        np.testing.assert_allclose(state_of(rig.joint_at(ns(t))),
                                   [s.xi1, s.xi2, s.xi1_dot, s.xi2_dot, s.contact_force],
                                   rtol=0, atol=1e-9)


def test_a_model_change_resets_the_state_and_says_so(make_rig):
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S)
    rig.step(4)
    result, = rig.set_parameters(model='one_mass')
    assert result.successful, result.reason
    # The one-mass model (Fig. 12) has another state: the rig restarts at tau = 0 with it.
    rig.spin_until(lambda: rig.joints[-1][0] == 0, what='state reset to tau = 0')
    # Stamps restart at 0: forget the samples of the old model (in order on their topic, so
    # all of them arrived before this one), or joint_at() could find an old one.
    rig.joints.clear()
    # ... and says so on ~/events, with the new parameters and the state it restarts from.
    one_mass = PAPER.replace(model='one_mass')
    event = rig.wait_event('model')
    assert event['tau'] == 0.0 and event['parameters'] == one_mass.as_dict()
    initial = HybridIntegrator(one_mass).snapshot()
    assert [event['state'][n] for n in ('xi1', 'xi2', 'xi1_dot', 'xi2_dot')] == pytest.approx(
        [initial.xi1, initial.xi2, initial.xi1_dot, initial.xi2_dot], rel=0, abs=1e-12)
    taus = [rig.step() for _ in range(3)]
    assert taus == pytest.approx([2.0, 4.0, 6.0])
    run = simulate(PAPER.replace(model='one_mass'), 6.0, dt=2.0)
    assert_published_as_batch(rig, 6.0, run.samples, 3)
    # Kicking mass M is refused in the one-mass model, and counted.
    rig.pub_impulse.publish(Vector3(x=0.1, y=0.0, z=0.0))
    rig.spin_until(lambda: int(rig.diagnostics_after()['inputs_rejected']) == 1,
                   what='rejected impulse on M')


def test_published_trajectory_does_not_depend_on_tick_rate(make_rig):
    # tick_rate 40 and 100 Hz: one step is tau 2.5 and 1.0; common taus every 5.
    runs = {}
    for tick_rate in (40.0, 100.0):
        rig = make_rig(tick_rate=tick_rate)
        dtau = OMEGA0 / tick_rate
        rig.step(round(10.0 / dtau))
        rig.pub_stop.publish(Empty())          # stick-slip from tau = 10 on
        rig.wait_event('stick')
        rig.step(round(50.0 / dtau))
        rig.joint_at(ns(60.0))
        runs[tick_rate] = rig
        rig.destroy()                          # one rig on the graph at a time
    slow, fast = runs[40.0], runs[100.0]
    for tau in np.arange(5.0, 60.0 + 1e-9, 5.0):
        np.testing.assert_allclose(state_of(slow.joint_at(ns(tau))),
                                   state_of(fast.joint_at(ns(tau))), rtol=0, atol=1e-9)
    switches = [[(e['kind'], e['tau']) for e in r.events if e['kind'] != 'disturbance']
                for r in (slow, fast)]
    assert [k for k, _ in switches[0]] == [k for k, _ in switches[1]]
    assert len(switches[0]) >= 2
    np.testing.assert_allclose([t for _, t in switches[0]], [t for _, t in switches[1]],
                               rtol=0, atol=1e-9)


def test_stamps_and_clock_are_simulation_time(make_rig, rclpy_context):
    import rclpy
    from rclpy.parameter import Parameter
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S, units='si')
    # A node on simulation time, as other nodes of the graph would run.
    follower = rclpy.create_node('sim_time_follower', context=rclpy_context,
                                 parameter_overrides=[Parameter('use_sim_time', value=True)])
    rig.executor.add_node(follower)
    try:
        taus = [rig.step() for _ in range(5)]
        for tau in taus:
            stamp = ns(tau)                        # t = tau / omega0
            rig.joint_at(stamp)
            rig.spin_until(lambda: stamp in rig.clock, what=f'/clock {stamp}')
            rig.spin_until(lambda: any(w[0] == stamp for w in rig.wrench), what='wrench')
        assert rig.clock == sorted(rig.clock)
        assert set(rig.clock) == {j[0] for j in rig.joints} == {w[0] for w in rig.wrench}
        rig.spin_until(lambda: follower.get_clock().now().nanoseconds == ns(taus[-1]),
                       what='use_sim_time node following /clock')
        diag = rig.diagnostics_after()
        assert float(diag['sim_time_s']) == pytest.approx(taus[-1] / OMEGA0, rel=1e-6)
    finally:
        rig.executor.remove_node(follower)
        follower.destroy_node()
    # No /clock when publish_clock is off: none for the steps after it, nor for the ticks
    # that publish the last step's state again (each would have its /clock).
    result, = rig.set_parameters(publish_clock=False)
    assert result.successful
    tau_off = rig.step()
    tau_end = rig.step(2)
    rig.joint_at(ns(tau_end))
    rig.wait_samples(10, what='ticks with publish_clock off')
    assert not [c for c in rig.clock if c > ns(tau_off)]


def test_free_running_rig_publishes_diagnostics_and_increasing_stamps(make_rig):
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S, start_paused=False, tick_rate=200.0,
                   units='si')
    diag = rig.diagnostics_after()
    for key in ('tick_rate_achieved', 'overruns', 'real_time_factor_achieved', 'stick_count',
                'recorder_state', 'inputs_rejected', 'tick_period_p99_ms'):
        assert key in diag
    assert diag['tick_rate_target'] == '200' and diag['recorder_state'] == 'off'
    rig.spin_until(lambda: len(rig.joints) > 100, what='100 samples')
    stamps = [j[0] for j in rig.joints]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    # Every stamp is on the tick grid of tau 0.5 (200 Hz at omega0 = 100 rad/s).
    taus = np.array(stamps) * OMEGA0 / 1e9
    np.testing.assert_allclose(taus / 0.5, np.round(taus / 0.5), atol=1e-6)
    assert all_finite(rig)
    response = rig.call(rig.srv_pause, SetBool.Request(data=True))
    assert response.success


# Signalled rigs tick at 500 Hz: their recording's first chunk, which the signal waits for,
# fills five times sooner than at 100 Hz.
SIGNALLED_TICK_RATE = 500.0


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_finalizes_the_recording(tmp_path, signal_number):
    # (bench/bench_faults.py prints the seconds from the signal to the finalized file.)
    out, _, counts = signal_a_recording_rig(RIG, tmp_path / 'signalled.mcap', signal_number,
                                            tick_rate=SIGNALLED_TICK_RATE)
    assert 'Failed to publish log message to rosout' not in out
    assert counts['/rig/joint_states'] > 0
    assert counts['/rig/joint_states'] == counts['/clock'] == counts['/rig/xi2_dot']


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_finalizes_the_recording_while_a_tick_is_stuck(tmp_path, signal_number):
    # A tick that never ends holds the rig: the recording is finalized without it.  The
    # signal comes once the stuck rig says a tick is inside its endless sleep.
    flag = tmp_path / 'stick_now'
    out, _, counts = signal_a_recording_rig(stuck_rig(flag), tmp_path / 'stuck.mcap',
                                            signal_number, lambda: stick(flag),
                                            SIGNALLED_TICK_RATE)
    assert 'the tick thread did not stop' in out
    assert counts['/rig/joint_states'] > 0


# A SIGINT that lands while the node is still being built (here: right after the tick
# thread started) must still stop that thread and destroy the node before shutdown.
SIGNAL_DURING_CONSTRUCTION = """
import os, signal, sys, threading
from stickslip_ros.ros import rig_main
built = rig_main.RigNode.__init__
def build_then_signal(self, **kwargs):
    built(self, **kwargs)
    os.kill(os.getpid(), signal.SIGINT)
    self.get_logger().info('constructed')
rig_main.RigNode.__init__ = build_then_signal
rig_main.main(sys.argv)
alive = [t.name for t in threading.enumerate() if t.name == 'rig_ticks' and t.is_alive()]
print('tick thread alive after main:', alive)
sys.exit(1 if alive else 0)
"""


def test_a_signal_during_construction_still_shuts_down_in_order():
    proc = subprocess.run(
        [sys.executable, '-c', SIGNAL_DURING_CONSTRUCTION, '--ros-args', '-p', 'tick_rate:=100.0'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout
    assert 'constructed' in proc.stdout and 'Traceback' not in proc.stdout


def test_a_second_signal_insists():
    import threading
    from stickslip_ros.ros.shutdown import shutdown_handler
    stop = threading.Event()
    handler = shutdown_handler(stop)
    handler(signal.SIGINT, None)
    assert stop.is_set()
    with pytest.raises(KeyboardInterrupt):
        handler(signal.SIGINT, None)


def test_a_signal_wakes_a_main_thread_blocked_outside_python():
    # The rig's main thread waits in the executor (C, no Python handler runs there): the
    # signal itself must end that wait, not a timeout.
    import threading
    from stickslip_ros.ros.shutdown import wake_on_signals
    woken, handled = threading.Event(), threading.Event()
    previous = signal.signal(signal.SIGUSR1, lambda number, frame: handled.set())
    try:
        with wake_on_signals(woken.set):
            assert not woken.is_set()
            os.kill(os.getpid(), signal.SIGUSR1)
            assert woken.wait(30.0), 'timed out waiting for the wake'
        woken.clear()
        # Out of the block no thread is left to wake anyone, and the signal's own handler ran.
        assert 'signal_wake' not in [t.name for t in threading.enumerate()]
        handled.clear()
        os.kill(os.getpid(), signal.SIGUSR1)
        assert handled.wait(30.0), 'timed out waiting for the handler'
        assert not woken.is_set()
    finally:
        signal.signal(signal.SIGUSR1, previous)


def test_record_service_writes_a_session(make_rig, tmp_path):
    from stickslip_ros.sessions import SessionReader
    path = tmp_path / 'session.mcap'
    rig = make_rig(record_path=str(path))
    response = rig.call(rig.srv_record, SetBool.Request(data=True))
    assert response.success, response.message
    assert rig.get_parameters('record')['record'] is True
    rig.step(2)
    rig.pub_stop.publish(Empty())
    rig.wait_event('stick')
    tau = rig.step(3)
    rig.joint_at(ns(tau))
    response = rig.call(rig.srv_record, SetBool.Request(data=False))
    assert response.success, response.message
    with SessionReader(str(path)) as session:
        counts = {c.topic: c.count for c in session.channels}
        assert counts.get('/rig/joint_states', 0) >= 5
        assert counts.get('/rig/disturbance/stop') == 1
        assert session.parameters['law'] == 'II'
        stops = list(session.messages('/rig/disturbance/stop'))
        events = [e for m in session.messages('/rig/events')
                  for e in event_records(m.message.data)]
    # The input is recorded at the simulation time it took effect at (publish time).
    stick = next(e for e in events if e['kind'] == 'stick')
    assert stops[0].publish_time == ns(stick['tau'])


def test_an_unwritable_record_path_is_refused_and_the_rig_keeps_running(make_rig, tmp_path):
    blocker = tmp_path / 'not_a_directory'
    blocker.write_text('')
    rig = make_rig(diagnostics_period=QUICK_DIAGNOSTICS_S,
                   record_path=str(blocker / 'session.mcap'))
    response = rig.call(rig.srv_record, SetBool.Request(data=True))
    assert not response.success
    assert 'session.mcap' in response.message and 'not_a_directory' in response.message
    # `record` says what the recorder does: it is not recording.
    assert rig.get_parameters('record') == {'record': False}
    assert rig.diagnostics_after()['recorder_state'] == 'off'
    assert rig.step(2) == pytest.approx(4.0)


def test_qos_can_be_overridden_by_parameters(make_rig):
    from rclpy.qos import ReliabilityPolicy
    from stickslip_ros.rig import messages
    rig = make_rig(**{'qos_overrides./rig/xi2_dot.publisher.reliability': 'reliable',
                      'qos_overrides./rig/joint_states.publisher.depth': 3})
    # Reliability as the graph sees it; the depth (not on the graph) as the publisher has it.
    xi2_dot, = rig.client.get_publishers_info_by_topic('/rig/xi2_dot')
    xi1_dot, = rig.client.get_publishers_info_by_topic('/rig/xi1_dot')
    events, = rig.client.get_publishers_info_by_topic('/rig/events')
    assert xi2_dot.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    # The defaults: state streams best effort, events reliable.
    assert xi1_dot.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert events.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert rig.rig._pubs[messages.JOINT_STATES].qos_profile.depth == 3
    assert rig.rig._pubs[messages.EVENTS_TOPIC].qos_profile.depth == 10000


def test_the_record_flag_of_the_run_command():
    from stickslip_ros.ros.rig_main import parse_arguments
    assert parse_arguments(['rig', '--ros-args', '-p', 'tick_rate:=100.0']) == []
    flag = parse_arguments(['rig', '--ros-args', '-p', 'u:=0.1', '--', '--record'])
    assert [(p.name, p.value) for p in flag] == [('record', True)]
    path = parse_arguments(['rig', '--record', 'sessions/run.mcap'])
    assert [(p.name, p.value) for p in path] == [('record', True),
                                                 ('record_path', 'sessions/run.mcap')]


def test_tick_rate_and_real_time_factor_change_the_tick_not_the_trajectory(make_rig):
    rig = make_rig()
    tau = rig.step(2)                                   # 2 x tau 2 at 50 Hz
    assert rig.set_parameters(tick_rate=100.0)[0].successful
    assert rig.step() == pytest.approx(tau + 1.0)       # omega0 / tick_rate
    assert rig.set_parameters(real_time_factor=0.5)[0].successful
    assert rig.step() == pytest.approx(tau + 1.5)       # omega0 * 0.5 / tick_rate
    run = simulate(PAPER, 5.5, dt=5.5)
    assert_published_as_batch(rig, tau + 1.5, run.samples, 1)


@pytest.mark.parametrize('arguments, words', [
    (['-p', 'real_time_factor:=-1.0'], 'parameter real_time_factor'),
    (['-p', 'law:=V'], 'law must be one of'),
    (['-p', 'mu:=five'], 'parameter mu'),
    (['--params-file', '/nonexistent/rig.yaml'], 'params file'),
    (['-p', 'mu:=1e-6', '-p', 'sigma:=1e6'], 'too stiff for real time'),
])
def test_a_bad_start_is_one_line_and_exit_code_2(arguments, words):
    result = subprocess.run([sys.executable, '-m', 'stickslip_ros.ros.rig_main', '--ros-args',
                             *arguments], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and lines[0].startswith('rig: '), lines
    assert 'Traceback' not in result.stderr


def test_a_state_topic_reaches_a_subscriber_that_comes_late_leaves_and_comes_back(make_rig):
    # The node hands a state topic to DDS only while a subscription reads it.
    from rig_harness import STATE_QOS
    from stickslip_ros.rig.messages import FLOAT_TOPICS
    topic, = [t for t in FLOAT_TOPICS if t.field == 'contact_force']
    rig = make_rig(start_paused=False)
    harness_sub, = [s for s in rig.client.subscriptions if s.topic_name == '/rig/contact_force']
    rig.client.destroy_subscription(harness_sub)
    for _ in range(2):
        rig.spin_until(lambda: topic in rig.rig._unread, what='no reader of contact_force')
        got = []
        sub = rig.client.create_subscription(Float64, '/rig/contact_force', got.append,
                                             STATE_QOS)
        rig.spin_until(lambda: len(got) >= 5, what='contact_force ticks')
        assert topic not in rig.rig._unread
        rig.client.destroy_subscription(sub)


def new_events_reader(rig):
    """Replace the harness's reader of ~/events, once DDS has unmatched it: (got, sub)."""
    from rig_harness import EVENTS_QOS
    from std_msgs.msg import String
    from stickslip_ros.rig.messages import EVENTS_TOPIC
    harness_sub, = [s for s in rig.client.subscriptions if s.topic_name == '/rig/events']
    rig.client.destroy_subscription(harness_sub)
    events_pub = rig.rig._pubs[EVENTS_TOPIC]
    rig.spin_until(lambda: events_pub.get_subscription_count() == 0,
                   what='no reader of ~/events')
    got = []
    sub = rig.client.create_subscription(
        String, '/rig/events', lambda m: got.extend(event_records(m.data)), EVENTS_QOS)
    return got, sub


def test_a_late_reader_of_events_gets_the_next(make_rig):
    from stickslip_ros.rig.messages import EVENTS_TOPIC
    rig = make_rig(start_paused=False)
    got, sub = new_events_reader(rig)
    events_pub = rig.rig._pubs[EVENTS_TOPIC]
    rig.spin_until(events_pub.get_subscription_count, what='a reader of ~/events')
    rig.pub_impulse.publish(Vector3(x=0.0, y=0.25, z=0.0))
    rig.spin_until(lambda: any(e.get('type') == 'impulse' for e in got), what='the impulse')
    kick, = [e for e in got if e.get('type') == 'impulse']
    assert kick['d_xi2_dot'] == 0.25          # (the harness's rig: dimensionless units)
    rig.client.destroy_subscription(sub)


def test_an_input_sent_as_soon_as_dds_matched_a_new_events_reader_gets_its_event(make_rig):
    # The rig's executor, which would run the node's matched-event callbacks, does not spin
    # until the input has been applied: ~/events is built whether or not the node has seen
    # the match.  So the rig's node is taken out of the executor (its inputs and its device
    # have threads of their own): only the client's callbacks run until the event arrives.
    from stickslip_ros.rig.messages import EVENTS_TOPIC
    rig = make_rig(start_paused=False)
    got, sub = new_events_reader(rig)
    rig.executor.remove_node(rig.rig)
    events_pub = rig.rig._pubs[EVENTS_TOPIC]
    rig.spin_until(events_pub.get_subscription_count, what='DDS to match the new reader')
    rig.pub_impulse.publish(Vector3(x=0.0, y=0.25, z=0.0))
    rig.spin_until(lambda: any(e.get('type') == 'impulse' for e in got), what='the impulse')
    rig.executor.add_node(rig.rig)
    rig.client.destroy_subscription(sub)

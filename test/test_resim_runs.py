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
Re-simulation of sessions with resets: the inputs of every run are checked.

A recording started while the rig runs holds no state to start a re-simulation from before
its first reset; the inputs applied there are still checked, each against the event of its
application in the file (topic, stamp, values), and every run after a reset is re-simulated
through the rig controller.  The sessions are recorded from a live rig (test/rig_harness.py)
in lockstep; the expected counts are the inputs this test sent.
"""

from geometry_msgs.msg import Vector3
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from session_files import rewrite_session
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.sessions.resim import main as resim_main, resimulate

IMPULSE = '/rig/disturbance/impulse'


def impulses(rig, values, lockstep):
    """Send one impulse per value of d_xi2_dot, each applied at a tick of its own."""
    for value in values:
        count = len(rig.events_of('disturbance', type='impulse'))
        rig.pub_impulse.publish(Vector3(x=0.0, y=value))
        rig.spin_until(lambda: len(rig.events_of('disturbance', type='impulse')) > count,
                       what=f'the impulse {value} applied')
        if lockstep:
            rig.step(2)


def reset(rig, lockstep):
    """Reset the rig through ~/reset and wait for (or step past) its event."""
    count = len(rig.events_of('reset'))
    assert rig.call(rig.srv_reset, Trigger.Request()).success
    rig.spin_until(lambda: len(rig.events_of('reset')) > count, what='the reset event')
    if lockstep:
        rig.step(3)


def late_recording(make_rig, path, resets, lockstep=True):
    """Record a session started at tau > 0: 5 impulses, then per reset a reset and 5 more."""
    rig = make_rig(units='dimensionless', record_path=str(path), start_paused=lockstep)
    if lockstep:
        assert rig.step(40) > 0
    else:
        rig.spin_until(lambda: rig.joints[-1][0] > 500_000_000, what='tau past 50')
    assert rig.call(rig.srv_record, SetBool.Request(data=True)).success
    if lockstep:
        rig.step(2)
    impulses(rig, [0.05 * k for k in range(1, 6)], lockstep)
    for r in range(resets):
        reset(rig, lockstep)
        impulses(rig, [-0.04 * k - r * 0.01 for k in range(1, 6)], lockstep)
    if not lockstep:
        rig.pause(True)
    assert rig.call(rig.srv_record, SetBool.Request(data=False)).success
    rig.destroy()


def change_impulse(source, target, which):
    """Copy a session with the ``which``-th impulse message's d_xi2_dot made 1e-3 larger."""
    seen = []

    def change(m):
        if m.topic != IMPULSE:
            return m.message
        seen.append(m)
        if len(seen) != which + 1:
            return m.message
        msg = deserialize_message(m.message, Vector3)
        msg.y += 1e-3
        return serialize_message(msg)
    rewrite_session(source, target, change)
    assert len(seen) > which


@pytest.mark.parametrize('lockstep', [True, False], ids=['lockstep', 'free-running'])
def test_a_reset_during_a_recording_resimulates_with_every_input_matched(
        make_rig, tmp_path, capsys, lockstep):
    path = tmp_path / 'reset.mcap'
    late_recording(make_rig, path, resets=1, lockstep=lockstep)
    report = resimulate(path)
    assert report.ok, str(report)
    # 5 impulses before the reset (checked against their events), 5 after (re-simulated).
    assert report.inputs_recorded == report.inputs_matched == 10
    assert report.inputs_before_first_reset == 5
    # (the free-running rig was paused before the recording stopped: a pause event)
    assert report.actions == {'reset': 1, 'impulse': 5, **({} if lockstep else {'paused': 1})}
    # every impulse was applied at a tick of its own: five ticks on each side of the reset
    assert report.samples_skipped >= 5 and report.samples >= 5
    assert resim_main([str(path)]) == 0
    out = capsys.readouterr().out
    assert 'input messages: 10 recorded, 10 matched' in out and 'result: OK' in out


def test_several_resets_check_the_inputs_of_every_run(make_rig, tmp_path):
    path = tmp_path / 'resets.mcap'
    late_recording(make_rig, path, resets=3)
    report = resimulate(path)
    assert report.ok, str(report)
    assert report.inputs_recorded == report.inputs_matched == 20
    assert report.inputs_before_first_reset == 5
    assert report.actions == {'reset': 3, 'impulse': 15}


def test_an_altered_input_before_or_after_the_reset_fails(make_rig, tmp_path):
    path = tmp_path / 'reset.mcap'
    late_recording(make_rig, path, resets=1)
    for which in (2, 7):        # the third impulse (before the reset), the eighth (after)
        altered = tmp_path / f'altered{which}.mcap'
        change_impulse(path, altered, which)
        report = resimulate(altered)
        assert not report.ok, which
        assert report.inputs_recorded == 10 and report.inputs_matched == 9, str(report)
        assert any('matches no applied or refused input' in n for n in report.notes), which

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
rigctl against a real rig, launch-free.

The rig node runs in-process on a Context of the test's own, spun by an executor thread,
beside an observer node that records the rig's events and joint_states stamps.  rigctl runs
in the main thread through ``main([...])`` (with its own Context), or as a subprocess with the
test's ROS_DOMAIN_ID for the verbs that Ctrl-C ends (``events``, ``watch`` on a pseudo-terminal).
Scales: m = 1 kg, k = 1e4 N/m, R_S = 10 N, so omega0 = 100 rad/s and X0 = 1 mm: with units=si
0.1 m/s is xi' = 1 and 1 mm is xi = 1.  tick_rate 50 Hz: one tick is tau = 2.
"""

import json
import os
import pty
import queue
import re
import select
import signal
import subprocess
import sys
import threading
import time

from conftest import REPO_ROOT, TEST_DOMAIN_ID
from geometry_msgs.msg import Vector3
import pytest
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rich.console import Console
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from stickslip_ros.rig.events import event_records
from stickslip_ros.rig.units import SYSTEMS
from stickslip_ros.ros.rig_node import RigNode
from stickslip_ros.ros.rigctl import main
from stickslip_ros.ros.rigctl_client import (EXIT_NO_RIG, EXIT_REFUSED, EXIT_USAGE, parse_value,
                                             RigctlError)
from stickslip_ros.ros.rigctl_view import format_event, render, rows, WatchState

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
STATE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)   # as the rig's
TIMEOUT = 15.0
RIGCTL = [sys.executable, '-m', 'stickslip_ros.ros.rigctl']
ANSI = re.compile(r'\x1b\[[0-9;?]*[A-Za-z]')


class LiveRig:
    """The rig node and an observer on one Context, spun by an executor thread."""

    def __init__(self, **overrides):
        overrides.setdefault('tick_rate', 50.0)
        overrides.setdefault('start_paused', True)
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = RigNode(context=self.context, parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides.items()])
        self.observer = rclpy.create_node('rigctl_test_observer', context=self.context)
        self.events = []
        self.stamps = []
        self.observer.create_subscription(String, '/rig/events',
                                          lambda m: self.events.extend(event_records(m.data)),
                                          QOS)
        self.observer.create_subscription(JointState, '/rig/joint_states', self._on_joints,
                                          STATE_QOS)
        self.impulse = self.observer.create_publisher(Vector3, '/rig/disturbance/impulse', QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.observer)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.wait_for(lambda: self.stamps and self.impulse.get_subscription_count(), 'discovery')

    def _on_joints(self, msg):
        self.stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

    def wait_for(self, predicate, what, timeout=TIMEOUT):
        """Wait until ``predicate()`` holds (the executor thread spins meanwhile)."""
        end = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < end, f'timed out waiting for {what}'
            time.sleep(0.01)

    def events_of(self, kind, **info):
        """Events of a kind whose fields match ``info``."""
        return [e for e in list(self.events) if e['kind'] == kind
                and all(e.get(k) == v for k, v in info.items())]

    def wait_event(self, kind, **info):
        """Wait for an event of a kind (matching ``info``) and return the last one."""
        self.wait_for(lambda: self.events_of(kind, **info), f'{kind} event {info}')
        return self.events_of(kind, **info)[-1]

    def events_readers(self):
        """Return how many readers the rig's ~/events writer has matched (DDS's own count)."""
        from stickslip_ros.rig.messages import EVENTS_TOPIC
        return self.node._pubs[EVENTS_TOPIC].get_subscription_count()

    def parameter(self, name):
        """Return the rig's parameter value, read in-process."""
        return self.node.get_parameter(name).value

    def close(self):
        """Stop spinning, destroy both nodes, shut the context down."""
        self.executor.shutdown()
        self.thread.join(timeout=10.0)
        self.observer.destroy_node()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def make_live_rig():
    """Build LiveRigs; close them afterwards."""
    made = []

    def make(**overrides):
        made.append(LiveRig(**overrides))
        return made[-1]
    yield make
    for rig in made:
        rig.close()


@pytest.fixture
def live_rig(make_live_rig):
    """Return a paused rig in SI units at 50 Hz."""
    return make_live_rig(units='si')


def rigctl(capsys, *argv):
    """Run rigctl in-process; return its exit code, stdout and stderr."""
    code = main(['rigctl', *map(str, argv)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(err, *parts):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('rigctl: error: '), err
    for part in parts:
        assert part in lines[0], (part, err)
    assert 'Traceback' not in err


# ------------------------------------------------------------------ inputs

def test_impulse_is_applied_with_the_kick_in_dimensionless_units(live_rig, capsys):
    code, out, err = rigctl(capsys, 'impulse', 0.01, -0.02)     # m/s on M and on m
    assert code == 0, err
    event = live_rig.wait_event('disturbance', type='impulse')
    # xi' = x_dot / (X0 omega0) = x_dot / 0.1 m/s
    assert event['d_xi1_dot'] == pytest.approx(0.1, rel=1e-12)
    assert event['d_xi2_dot'] == pytest.approx(-0.2, rel=1e-12)
    assert 'applied' in out and '[m/s]' in out and 'd_xi2_dot=-0.2' in out


def test_displace_moves_the_masses_in_the_rigs_units(make_live_rig, capsys):
    rig = make_live_rig(units='dimensionless')
    code, out, err = rigctl(capsys, 'displace', 0.5, -0.25)
    assert code == 0, err
    event = rig.wait_event('disturbance', type='displacement')
    assert (event['d_xi1'], event['d_xi2']) == (0.5, -0.25)
    assert '[1]' in out     # dimensionless, as the rig's units parameter says


def test_stop_makes_the_sliding_mass_stick(live_rig, capsys):
    code, out, err = rigctl(capsys, 'stop')
    assert code == 0, err
    stop = live_rig.wait_event('disturbance', type='stop')
    # Law II (rho = 0.75): xi2' := 0 starts a stick phase at that tau (section 6).
    assert live_rig.wait_event('stick', cause='stop')['tau'] == stop['tau']
    assert 'type=stop' in out


def test_setpoint_sets_the_drive_target(live_rig, capsys):
    code, out, err = rigctl(capsys, 'setpoint', 0.05)    # m/s
    assert code == 0, err
    assert live_rig.parameter('setpoint') == pytest.approx(0.5, rel=1e-12)   # dimensionless
    assert live_rig.wait_event('disturbance', type='setpoint')['velocity'] == \
        pytest.approx(0.5, rel=1e-12)
    assert '[m/s]' in out and 'velocity=0.5' in out


def test_a_refused_input_is_one_line_with_the_rigs_reason(live_rig, capsys):
    code, out, err = rigctl(capsys, 'impulse', 0, 1e9)   # 1e10 dimensionless: over the limit
    assert code == EXIT_REFUSED
    reason = live_rig.wait_event('rejected', input='impulse')['reason']
    assert_one_line_error(err, 'rejected the impulse', reason)
    assert 'd_xi2_dot' in reason and 'limit' in reason
    assert not live_rig.events_of('disturbance', type='impulse')


# ------------------------------------------------------------- parameters

def test_set_law_changes_the_law_and_its_preset(live_rig, capsys):
    code, out, err = rigctl(capsys, 'set', 'law', 'IV')
    assert code == 0, err
    assert live_rig.parameter('law') == 'IV'
    assert live_rig.parameter('D_star') == -0.02      # law IV's preset (section 2)
    assert 'law = IV' in out and 'D_star = -0.02' in out


def test_a_refused_value_exits_non_zero_with_the_rigs_reason_and_nothing_changes(
        live_rig, capsys):
    reason = live_rig.node.set_parameters([Parameter('rho', value=2.0)])[0].reason
    assert reason
    code, out, err = rigctl(capsys, 'set', 'rho', 2)
    assert code == EXIT_REFUSED
    assert_one_line_error(err, 'rho', reason)
    assert (live_rig.parameter('rho'), live_rig.parameter('law')) == (0.75, 'II')
    code, out, err = rigctl(capsys, 'set', 'units', 'dimensionless')    # read-only
    assert code == EXIT_REFUSED and live_rig.parameter('units') == 'si'
    assert_one_line_error(err, 'units')


@pytest.mark.parametrize('name, text, value', [
    ('tick_rate', '25', 25.0),               # double: an integer text is a double
    ('perturbation_seed', '7', 7),           # integer
    ('publish_clock', 'off', False),         # bool
    ('record_path', 'a b.mcap', 'a b.mcap'),   # string, as given
])
def test_set_parses_the_value_to_the_declared_type(live_rig, capsys, name, text, value):
    code, out, err = rigctl(capsys, 'set', name, text)
    assert code == 0, err
    assert live_rig.parameter(name) == value
    assert type(live_rig.parameter(name)) is type(value)


def test_set_refuses_a_value_not_of_the_type_and_an_unknown_name(live_rig, capsys):
    code, out, err = rigctl(capsys, 'set', 'perturbation_seed', '7.5')
    assert code == EXIT_USAGE and live_rig.parameter('perturbation_seed') == 0
    assert_one_line_error(err, 'perturbation_seed', 'integer')
    code, out, err = rigctl(capsys, 'set', 'nonsense', '1')
    assert code == EXIT_REFUSED
    assert_one_line_error(err, 'no parameter nonsense')


def test_get_and_params(live_rig, capsys):
    code, out, err = rigctl(capsys, 'get', 'law')
    assert (code, out) == (0, 'II\n')
    code, out, err = rigctl(capsys, 'get', 'v')
    assert float(out) == live_rig.parameter('v')      # full precision
    code, out, err = rigctl(capsys, 'params')
    assert code == 0
    lines = {line.split()[0]: line for line in out.splitlines()}
    assert "= 'II'" in lines['law'] and '# friction law' in lines['law']
    assert '= 0.75' in lines['rho'] and not any(n.startswith('qos_overrides.') for n in lines)
    code, out, err = rigctl(capsys, 'params', '--all')
    assert any(line.startswith('qos_overrides.') for line in out.splitlines())
    code, out, err = rigctl(capsys, 'get', 'nonsense')
    assert code == EXIT_REFUSED
    assert_one_line_error(err, 'no parameter nonsense')


@pytest.mark.parametrize('type_, text, value', [
    (ParameterType.PARAMETER_DOUBLE, '1e-3', 1e-3),
    (ParameterType.PARAMETER_DOUBLE, 'nan', 'nan'),      # the rig refuses it, with its reason
    (ParameterType.PARAMETER_INTEGER, '-3', -3),
    (ParameterType.PARAMETER_BOOL, 'True', True),
    (ParameterType.PARAMETER_BOOL, 'no', False),
    (ParameterType.PARAMETER_STRING, '3', '3'),
])
def test_parse_value(type_, text, value):
    parsed = parse_value('p', text, type_)
    if value == 'nan':
        assert parsed != parsed
    else:
        assert parsed == value and type(parsed) is type(value)


@pytest.mark.parametrize('type_, text', [
    (ParameterType.PARAMETER_DOUBLE, 'fast'), (ParameterType.PARAMETER_INTEGER, '1.0'),
    (ParameterType.PARAMETER_BOOL, 'maybe'), (ParameterType.PARAMETER_DOUBLE_ARRAY, '1,2')])
def test_parse_value_refuses(type_, text):
    with pytest.raises(RigctlError) as error:
        parse_value('p', text, type_)
    assert error.value.code == EXIT_USAGE and 'p ' in str(error.value)


# --------------------------------------------------------------- services

def test_step_advances_a_paused_rig_by_ticks(live_rig, capsys):
    code, out, err = rigctl(capsys, 'step', 3)
    assert code == 0, err
    assert float(out.split('tau=')[1]) == 6.0
    live_rig.wait_for(lambda: 60_000_000 in live_rig.stamps, 'the state at tau = 6')  # t = 0.06 s
    assert max(live_rig.stamps) == 60_000_000


def test_pause_and_resume(live_rig, capsys):
    code, out, err = rigctl(capsys, 'resume')
    assert code == 0, err
    code, out, err = rigctl(capsys, 'step')
    assert code == EXIT_REFUSED
    assert_one_line_error(err, '/rig/step failed', 'not paused')
    code, out, err = rigctl(capsys, 'pause')
    assert code == 0 and out.startswith('paused: tau=')
    assert rigctl(capsys, 'step')[0] == 0


def test_reset_goes_back_to_tau_0(live_rig, capsys):
    assert rigctl(capsys, 'step', 2)[0] == 0
    code, out, err = rigctl(capsys, 'reset')
    assert code == 0, err
    assert live_rig.wait_event('reset')['tau_before'] == 4.0
    out = rigctl(capsys, 'step')[1]
    assert out.startswith('stepped 1 tick: ') and float(out.split('tau=')[1]) == 2.0


def test_record_on_path_writes_a_finalized_session(live_rig, capsys, tmp_path, monkeypatch):
    from stickslip_ros.sessions import SessionReader
    monkeypatch.chdir(tmp_path)
    path = tmp_path / 'run.mcap'
    code, out, err = rigctl(capsys, 'record', 'on', 'run.mcap')   # relative to rigctl's cwd
    assert code == 0, err
    assert live_rig.parameter('record_path') == str(path) and str(path) in out
    code, out, err = rigctl(capsys, 'record', 'on')
    assert code == EXIT_REFUSED
    assert_one_line_error(err, 'already recording')
    assert rigctl(capsys, 'step', 3)[0] == 0
    code, out, err = rigctl(capsys, 'record', 'off')
    assert code == 0 and str(path) in out, err
    with SessionReader(path) as reader:
        assert reader.finalized
        assert {'/rig/joint_states', '/rig/events'} <= {c.topic for c in reader.channels}
    assert rigctl(capsys, 'record', 'off')[1] == 'not recording\n'


# -------------------------------------------------------------- no rig, help

def test_no_rig_is_one_line_within_the_timeout(capsys):
    # (It gives up after the timeout it was given: the message says which; pytest-timeout
    # guards against a wait that never ends.)
    code, out, err = rigctl(capsys, '--rig', '/absent', '--timeout', 1, 'get', 'law')
    assert code == EXIT_NO_RIG
    assert_one_line_error(err, 'no rig /absent', 'within 1 s', f'ROS_DOMAIN_ID={TEST_DOMAIN_ID}',
                          'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')


def test_help_states_the_units_and_the_options_go_either_side_of_the_verb(capsys):
    assert main(['rigctl', '--help']) == 0
    out = capsys.readouterr().out
    assert all(unit in out for unit in ('m/s', ' N', 'dimensionless', 'exit codes'))
    code, out, err = rigctl(capsys, 'get', 'law', '--rig', 'absent', '--timeout', '0.5')
    assert code == EXIT_NO_RIG and 'no rig /absent' in err


# ------------------------------------------------------------ events, watch

def start(argv, **kwargs):
    """Start rigctl as a subprocess on the test's domain (the environment conftest set)."""
    return subprocess.Popen(RIGCTL + list(argv), cwd=REPO_ROOT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED='1'), **kwargs)


def read_lines(stream, lines):
    for line in iter(stream.readline, ''):
        lines.put(line)


def test_events_prints_one_line_per_event_and_ends_on_ctrl_c(live_rig, capsys):
    proc = start(['events'], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        lines = queue.Queue()
        threading.Thread(target=read_lines, args=(proc.stdout, lines), daemon=True).start()
        live_rig.wait_for(lambda: live_rig.events_readers() >= 2, 'rigctl events subscribed')
        assert rigctl(capsys, 'impulse', 0, 0.02)[0] == 0
        assert rigctl(capsys, 'stop')[0] == 0
        seen = []
        end = time.monotonic() + TIMEOUT
        while not any('cause=stop' in line for line in seen):
            assert time.monotonic() < end, f'timed out waiting for the stick line: {seen}'
            try:
                seen.append(lines.get(timeout=0.1))
            except queue.Empty:
                pass
        impulse = [line for line in seen if 'type=impulse' in line]
        assert len(impulse) == 1 and 'd_xi2_dot=0.2' in impulse[0], seen
        assert any('type=stop' in line for line in seen), seen
        assert any(' stick ' in line and 'cause=stop' in line for line in seen), seen
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=TIMEOUT) == 0
        assert 'Traceback' not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_events_json_count_ends_by_itself(live_rig, capsys):
    proc = start(['events', '--json', '--count', '1'], stdout=subprocess.PIPE,
                 stderr=subprocess.PIPE)
    try:
        live_rig.wait_for(lambda: live_rig.events_readers() >= 2, 'rigctl events subscribed')
        assert rigctl(capsys, 'displace', 0.001, 0)[0] == 0
        out, err = proc.communicate(timeout=TIMEOUT)
        assert proc.returncode == 0, err
        event = json.loads(out)
        assert (event['kind'], event['type'], event['d_xi1']) == ('disturbance', 'displacement',
                                                                  pytest.approx(1.0))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def frames(raw):
    """Split a terminal capture of watch into frames of plain text."""
    return [f for f in ANSI.sub('', raw.replace('\r', '')).split('Ctrl-C ends') if 'time' in f]


def test_watch_on_a_terminal_refreshes_and_ends_cleanly_on_ctrl_c(make_live_rig):
    make_live_rig(units='si', start_paused=False)
    master, slave = pty.openpty()
    proc = start(['watch'], stdin=slave, stdout=slave, stderr=slave)
    os.close(slave)
    raw = b''
    try:
        def read_until(done, what):
            """Read the terminal until ``done(text)`` or its end (the child closed it)."""
            nonlocal raw
            end = time.monotonic() + TIMEOUT
            while not done(raw.decode(errors='replace')):
                assert time.monotonic() < end, f'timed out waiting for {what}: {raw!r}'
                ready, _, _ = select.select([master], [], [], 0.05)
                if ready:
                    try:
                        chunk = os.read(master, 65536)
                    except OSError:    # the child closed the terminal
                        return
                    if not chunk:
                        return
                    raw += chunk

        def live(text):                # two whole frames, time going on between them
            taus = [float(m) for f in frames(text)[:-1]
                    for m in re.findall(r'tau = ([0-9.]+)', f)]
            return len(taus) >= 2 and taus[-1] > taus[0]
        read_until(live, 'two frames of a live rig')
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=TIMEOUT) == 0
        read_until(lambda text: False, 'the end of the terminal')
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    text = raw.decode(errors='replace')
    assert 'Traceback' not in text
    assert text.rstrip().endswith('\x1b[?25h')      # the cursor is given back
    shown = [f for f in frames(text) if 'tau = ' in f]
    assert len(shown) >= 2, text
    assert 'rig /rig' in shown[-1] and 'units: si (m, m/s, N)' in shown[-1]
    for label, unit in (('xi2_dot', 'm/s'), ('contact_force', 'N'), ('drive_velocity', 'm/s')):
        assert re.search(rf'^{label} +-?[0-9.e+-]+ {unit} *$', shown[-1], re.M), shown[-1]
    assert re.search(r'^phase +(stick|slip_forward|slip_backward) *$', shown[-1], re.M)
    taus = [float(m) for m in re.findall(r'tau = ([0-9.]+)', ''.join(shown))]
    assert taus[-1] > taus[0]                  # live: time goes on between frames


# ------------------------------------------------------------------ the view

def text_of(state, now, width=120):
    """Return the watch view as a terminal of ``width`` columns shows it, without styles."""
    console = Console(width=width, record=True, color_system=None, file=open(os.devnull, 'w'))
    console.print(render(state, now))
    console.file.close()
    return console.export_text()


def si_state():
    state = WatchState('/rig', 'si', ('m', 'm/s', 'N'), omega0=100.0)
    state.on_state(t=1.5, xi2_dot=0.0942, contact_force=-7.5, now=10.0)
    state.phase, state.drive_velocity = 'slip_forward', 0.0942
    state.on_event({'tau': 150.0, 't': 1.5, 'kind': 'stick', 'mode_before': 'slip_forward',
                    'mode_after': 'stick', 'stick_count': 4, 'cause': 'stop',
                    'state': {'xi1': 1.0}})
    state.on_diagnostics({'ticks_on_time_fraction': '0.9991', 'tick_rate_achieved': '999.1',
                          'tick_rate_target': '1000', 'tick_period_p99_ms': '1.29',
                          'real_time_factor_achieved': '1.0002', 'stick_count': '4',
                          'recorder_state': 'recording', 'inputs_rejected': '2'}, 'OK running')
    return state


def test_the_view_shows_every_field_in_the_rigs_units():
    text = text_of(si_state(), now=10.5)
    lines = {line.split()[0]: ' '.join(line.split()[1:]) for line in text.splitlines()
             if line.strip()}
    assert 'units: si (m, m/s, N)' in text and text.startswith('rig /rig')
    assert lines['time'] == 'tau = 150.000 t = 1.5000 s'     # tau = omega0 t
    assert lines['phase'] == 'slip_forward'
    assert lines['xi2_dot'] == '0.0942 m/s'
    assert lines['contact_force'] == '-7.5 N'
    assert lines['drive_velocity'] == '0.0942 m/s'
    assert lines['sticks'] == '4'
    assert lines['ticks'] == '99.91 % on time, 999.1 of 1000 Hz, p99 period 1.29 ms'
    assert re.search(r'^real time +1\.0002 x wall time *$', text, re.M)
    assert lines['rig'] == 'OK running, recorder recording, 2 inputs rejected'
    event = next(line for line in text.splitlines() if 'cause=stop' in line)
    assert 'tau=150' in event and 'slip_forward -> stick' in event and 'sticks=4' in event
    assert 'xi1' not in event      # the state is left to events --json


def test_the_view_says_when_the_rig_is_silent_and_when_nothing_came_yet():
    assert 'no state from /rig for 2.5 s' in text_of(si_state(), now=12.5)
    empty = dict(rows(WatchState('/ns/rig', 'si', ('m', 'm/s', 'N'), 100.0), now=0.0))
    assert empty['time'] == '-   (no state from /ns/rig yet)'
    assert empty['xi2_dot'] == empty['sticks'] == '-'
    assert empty['ticks'] == 'no /diagnostics yet'


def test_the_view_in_dimensionless_units():
    state = WatchState('/rig', 'dimensionless', ('', '', ''), omega0=100.0)
    state.on_state(t=0.02, xi2_dot=0.942, contact_force=-0.75, now=0.0)
    shown = dict(rows(state, now=0.0))
    assert (shown['xi2_dot'], shown['contact_force']) == ('0.942', '-0.75')
    assert 'dimensionless' in text_of(state, now=0.0) and 'm/s' not in text_of(state, now=0.0)
    assert set(SYSTEMS) == {'si', 'dimensionless'}     # the two the view labels


def test_format_event_lines():
    reset = {'tau': 0.0, 't': 0.0, 'kind': 'reset', 'mode_before': 'stick',
             'mode_after': 'slip_forward', 'tau_before': 12.5, 'perturbation': None,
             'stick_count': 0, 'state': {}}
    line = format_event(reset)
    assert line.startswith('t=0 s  tau=0  reset  ')
    assert 'stick -> slip_forward' in line and 'tau_before=12.5' in line
    assert 'perturbation=null' in line       # JSON's null: no perturbation
    kick = format_event({'tau': 3.25, 't': 0.0325, 'kind': 'disturbance', 'type': 'impulse',
                         'mode_before': 'stick', 'mode_after': 'stick', 'd_xi1_dot': 0.0,
                         'd_xi2_dot': -0.2, 'stick_count': 1})
    assert 'type=impulse' in kick and 'd_xi2_dot=-0.2' in kick and '->' not in kick

"""
``rigctl instrument``, ``rigctl fault`` and what ``rigctl watch`` shows of them.

The verbs run in-process against a rig node spun by an executor thread; the watch view is a
pure function of its state, tested without a terminal.
"""

import pytest

from stickslip_ros.ros.rigctl import main
from stickslip_ros.ros.rigctl_client import EXIT_REFUSED, EXIT_USAGE
from stickslip_ros.ros.rigctl_view import rows, WatchState
from test_rigctl import LiveRig     # a paused rig at 50 Hz, an events observer, spun


@pytest.fixture
def live_rig():
    rig = LiveRig()
    yield rig
    rig.close()


def rigctl(capsys, *argv):
    code = main(['rigctl', *map(str, argv)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_line_error(err, *parts):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('rigctl: error: '), err
    for part in parts:
        assert part in lines[0], (part, err)


def test_instrument_sets_settings_lists_them_and_turns_them_off(live_rig, capsys):
    code, out, err = rigctl(capsys, 'instrument', 'x1', 'noise=0.01', 'bias=0.5', 'latency=3')
    assert code == 0, err
    assert out == 'instrument x1: noise = 0.01, bias = 0.5, latency = 3\n'
    assert (live_rig.parameter('instrument.x1.noise'), live_rig.parameter('instrument.x1.bias'),
            live_rig.parameter('instrument.x1.latency')) == (0.01, 0.5, 3)
    live_rig.wait_for(lambda: len([e for e in live_rig.events if e['kind'] == 'instrument'])
                      == 3, 'the three instrument events')
    code, out, _ = rigctl(capsys, 'instrument')
    assert code == 0
    assert out.splitlines() == ['x1 noise=0.01 bias=0.5 latency=3 ticks', 'x2 off', 'x1_dot off',
                                'x2_dot off', 'contact_force off', 'drive_force off']
    code, out, _ = rigctl(capsys, 'instrument', 'x1', 'off')
    assert code == 0
    assert (live_rig.parameter('instrument.x1.noise'), live_rig.parameter('instrument.x1.bias'),
            live_rig.parameter('instrument.x1.latency')) == (0.0, 0.0, 0)


def test_fault_switches_a_sensor_fault_and_its_value(live_rig, capsys):
    code, out, err = rigctl(capsys, 'fault', 'contact_force', 'offset', '0.5')
    assert code == 0, err
    assert out == 'fault contact_force: offset 0.5\n'
    assert live_rig.parameter('instrument.contact_force.fault') == 'offset'
    assert live_rig.parameter('instrument.contact_force.fault_value') == 0.5
    code, out, _ = rigctl(capsys, 'fault', 'x2', 'stuck')
    assert (code, out) == (0, 'fault x2: stuck\n')
    code, out, _ = rigctl(capsys, 'instrument')
    assert 'x2 off; fault stuck' in out.splitlines()
    assert 'contact_force off; fault offset 0.5' in out.splitlines()
    code, out, _ = rigctl(capsys, 'fault', 'x2', 'none')
    assert (code, out) == (0, 'fault x2: none\n')
    assert live_rig.parameter('instrument.x2.fault') == 'none'


@pytest.mark.parametrize('argv, code, words', [
    (('instrument', 'x1', 'noise=-1'), EXIT_REFUSED,
     ['/rig refused instrument.x1.noise = -1.0', 'out of range']),
    (('instrument', 'x1', 'noise=loud'), EXIT_USAGE, ['loud']),
    (('instrument', 'x9', 'noise=1'), EXIT_USAGE,
     ["no instrument 'x9'; the quantities are x1, x2, x1_dot, x2_dot, contact_force, "
      'drive_force']),
    (('instrument', 'x1', 'loudness=1'), EXIT_USAGE, ["'loudness=1' is not SETTING=VALUE"]),
    (('instrument', 'x1', 'fault=stuck'), EXIT_USAGE, ['(faults: rigctl fault)']),
    (('fault', 'x1', 'offset'), EXIT_USAGE, ['fault x1 offset needs its VALUE']),
    (('fault', 'x1', 'stuck', '2'), EXIT_USAGE, ['fault x1 stuck takes no VALUE']),
])
def test_a_bad_instrument_or_fault_is_one_line_and_changes_nothing(live_rig, capsys, argv,
                                                                   code, words):
    before = {n: live_rig.parameter(n) for n in (
        'instrument.x1.noise', 'instrument.x1.fault', 'instrument.x1.fault_value')}
    got, out, err = rigctl(capsys, *argv)
    assert got == code and not out
    one_line_error(err, *words)
    assert {n: live_rig.parameter(n) for n in before} == before


def test_fault_takes_only_the_faults_there_are(capsys):
    assert main(['rigctl', 'fault', 'x1', 'broken']) == EXIT_USAGE
    assert "invalid choice: 'broken'" in capsys.readouterr().err


def test_watch_shows_the_instruments_faults_and_limits_that_are_on():
    state = WatchState('/rig', 'si', ('m', 'm/s', 'N'), omega0=100.0)
    assert dict(rows(state, 0.0))['instruments'] == 'all off (exact)'
    state.on_parameters({'instrument.x1.noise': 1e-6, 'instrument.x1.fault': 'none',
                         'instrument.x2.fault': 'stuck', 'drive_velocity_limit': 0.5,
                         'drive_acceleration_limit': 0.0})
    shown = dict(rows(state, 0.0))
    assert shown['instruments'] == 'x1 noise=1e-06'
    assert shown['faults'] == 'x2 stuck'
    assert shown['drive limits'] == 'velocity 0.5, acceleration none (dimensionless)'
    # then the rig's events keep it up to date
    state.on_event({'kind': 'instrument', 'tau': 1.0, 'quantity': 'contact_force',
                    'changed': {'fault': 'drift'},
                    'spec': {'noise': 0.0, 'bias': 0.0, 'drift': 0.0, 'resolution': 0.0,
                             'sample_rate': 0.0, 'bandwidth': 200.0, 'latency': 0,
                             'fault': 'drift', 'fault_value': 0.25}})
    state.on_event({'kind': 'drive_limits', 'tau': 2.0, 'velocity_limit': 0.0,
                    'acceleration_limit': 0.02})
    shown = dict(rows(state, 0.0))
    assert shown['instruments'] == 'x1 noise=1e-06; contact_force bandwidth=200 Hz'
    assert shown['faults'] == 'x2 stuck; contact_force drift 0.25/s'
    assert shown['drive limits'] == 'velocity none, acceleration 0.02 (dimensionless)'

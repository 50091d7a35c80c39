"""
The ``stickslip`` command: run, figures, stability, sweep, info, and its errors.

The commands are called through ``stickslip_ros.studies.cli.main`` (in-process, fast); the error
path is also checked through the installed console script, as a user meets it.
"""

import csv
import json
import math
import os
import subprocess
import time

from console_scripts import console_script
import numpy as np
from PIL import Image
import pytest

from stickslip_ros.core import critical_damping, growth_rate, Parameters
from stickslip_ros.rig.events import event_records
from stickslip_ros.sessions import load_session, SessionReader
from stickslip_ros.studies import cli
from stickslip_ros.studies.scenarios import list_scenarios, load_scenario

PI = math.pi


def assert_png(path):
    """Check a PNG: PIL reads and verifies it, and it has a plausible figure size."""
    assert os.path.getsize(path) > 1000, path
    with Image.open(path) as image:
        image.verify()
    with Image.open(path) as image:
        assert image.format == 'PNG'
        width, height = image.size
        assert width >= 200 and height >= 100


def run_cli(*argv):
    """Call main(); return its exit code."""
    return cli.main(['--no-progress' if a == '@np' else a for a in argv])


@pytest.fixture(scope='module')
def figures(tmp_path_factory):
    """`stickslip figures --quick` into a temporary folder."""
    out = tmp_path_factory.mktemp('figures')
    assert run_cli('figures', '--quick', '--out', str(out), '@np') == 0
    return out


def _csv(path):
    with open(path, newline='', encoding='utf-8') as f:
        return list(csv.DictReader(f))


def test_figures_quick_writes_report_with_a_row_per_law_and_valid_pngs(figures):
    report = (figures / 'report.md').read_text(encoding='utf-8')
    rows = _csv(figures / 'report.csv')
    expected = {(s.name, c.key, law) for s in map(load_scenario, list_scenarios())
                for c in s.cases for law in s.laws}
    assert {(r['scenario'], r['case'], r['law'].split()[1]) for r in rows} == expected
    judged = [r for r in rows if r['paper']]
    assert judged and all(r['agree'] == 'True' for r in judged)
    for r in rows:
        assert int(r['stick_phases']) >= int(r['cycles']) >= 0
    # both tables, the rules and the section-8 numbers are in the Markdown report
    assert '## 1. Statements of sections 4-8' in report
    assert '| Fig. | case | law | stick phases before the stop |' in report
    assert 'terminal' in report and 'forced' in report
    assert f'{critical_damping(0.02):.5f}' in report and '0.0277' in report
    pngs = sorted(figures.glob('*.png'))
    assert {p.name for p in pngs} >= {'fig06_sudden_stop.png', 'fig11_coulomb_large_'
                                      'deceleration_reference.png', 'fig09_10_permanent_'
                                      'contact_force.png'}
    for png in pngs:
        assert png.name in report
        assert_png(png)


def test_the_agreement_count_covers_every_row(figures):
    claims = _csv(figures / 'claims.csv')
    rows = _csv(figures / 'report.csv')
    report = (figures / 'report.md').read_text(encoding='utf-8')
    verdicts = [c['verdict'] for c in claims]
    assert len(claims) >= 30 and set(verdicts) == {'reproduced', 'differs', 'not checkable'}
    judged = [r for r in rows if r['paper']]
    reproduced = verdicts.count('reproduced') + sum(r['agree'] == 'True' for r in judged) + 1
    total = len(verdicts) - verdicts.count('not checkable') + len(judged) + 1   # + same-count
    assert f'**{reproduced} of {total} rows reproduced;' in report
    assert f'{verdicts.count("differs")} differ' in report
    # every "differs" row says why, and the table numbers its rows as the notes do
    for n, c in enumerate(claims, 1):
        if c['verdict'] == 'differs':
            assert len(c['why']) > 40, c['key']
            assert f'{n}. *differs* ({c["key"]}):' in report


@pytest.fixture(scope='module')
def fig7(tmp_path_factory):
    """`stickslip run fig7` into a temporary folder."""
    out = tmp_path_factory.mktemp('fig7')
    assert run_cli('run', 'fig7', '--out', str(out), '@np') == 0
    return out


def test_run_writes_session_npz_and_plots(fig7):
    tmp_path = fig7
    stem = tmp_path / 'fig07_law_iv_low_velocity_IV'
    # the paper's Fig. 7: panels (a) velocity and (b) contact force in one figure
    assert_png(tmp_path / 'fig07_law_iv_low_velocity.png')
    assert (tmp_path / 'fig07_law_iv_low_velocity.pdf').read_bytes()[:5] == b'%PDF-'
    data = np.load(f'{stem}.npz')
    stats = json.loads(str(data['stats_json']))
    assert stats['outcome'] == 'stick_slip'
    kinds = list(data['event_kind'])
    assert kinds.count('stick') >= stats['n_stick'] > 0
    # the session holds the same trajectory (dimensionless) at the same taus
    session = load_session(f'{stem}.mcap')
    omega0 = 100.0    # the node's default scales: k = 1e4 N/m, m = 1 kg
    xi2_dot = session['/rig/xi2_dot']
    np.testing.assert_array_equal(xi2_dot['data'], data['xi2_dot'])
    np.testing.assert_array_equal(xi2_dot.publish_time,
                                  np.round(data['tau'] * 1e9 / omega0).astype(np.int64))
    # log_time = start wall time + simulated time, the same offset for every message
    offsets = np.unique(xi2_dot.log_time - xi2_dot.publish_time)
    assert len(offsets) == 1 and offsets[0] > 1.6e18
    events = [e for s in session['/rig/events']['data'] for e in event_records(s)]
    assert [e['kind'] for e in events] == kinds
    assert events[-1]['stick_count'] == kinds.count('stick')
    assert all(e['t'] == pytest.approx(e['tau'] / omega0) for e in events)
    with SessionReader(f'{stem}.mcap') as reader:
        assert reader.parameters['law'] == 'IV'
        assert reader.parameters['units'] == 'dimensionless'
        assert reader.session['scenario'] == 'fig07_law_iv_low_velocity'
        assert 'case' not in reader.session        # Fig. 7 has no cases: no empty entry


def test_run_restricts_laws_and_writes_the_formats_asked_for(tmp_path):
    assert run_cli('run', 'fig06_sudden_stop', '--laws', 'II', '--no-session', '--format',
                   'svg', '--out', str(tmp_path), '@np') == 0
    assert sorted(p.name for p in tmp_path.glob('*.npz')) == ['fig06_sudden_stop_II.npz']
    assert not list(tmp_path.glob('*.mcap'))
    assert [p.name for p in tmp_path.glob('fig06*.*') if p.suffix != '.npz'] == \
        ['fig06_sudden_stop.svg']
    assert '<svg' in (tmp_path / 'fig06_sudden_stop.svg').read_text(encoding='utf-8')


def test_batch_session_matches_the_live_rig_node(tmp_path, fig7):
    # the same topics, types, frame ids and joint names as a recording of the node
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from stickslip_ros.ros import rig_node

    live_path = str(tmp_path / 'live.mcap')
    context = Context()
    rclpy.init(context=context)
    try:
        node = rig_node.RigNode(context=context, parameter_overrides=[
            Parameter('start_paused', value=True), Parameter('tick_rate', value=200.0),
            Parameter('units', value='dimensionless'), Parameter('record', value=True),
            Parameter('record_path', value=live_path)])
        probe = rclpy.create_node('probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        try:
            # a tick published is a tick recorded: destroy_node finalizes it into the file (the
            # node is spun too: it learns of the probe's subscription there)
            ticks = []
            probe.create_subscription(JointState, '/rig/joint_states', ticks.append,
                                      qos_profile_sensor_data)
            executor.add_node(probe)
            executor.add_node(node)
            deadline = time.monotonic() + 60
            while not ticks:
                if time.monotonic() > deadline:
                    pytest.fail('timed out waiting for the rig to publish a tick')
                executor.spin_once(timeout_sec=0.1)
        finally:
            executor.shutdown()
            probe.destroy_node()
            node.destroy_node()
    finally:
        context.try_shutdown()
    batch_path = str(fig7 / 'fig07_law_iv_low_velocity_IV.mcap')
    with SessionReader(live_path) as live, SessionReader(batch_path) as batch:
        live_channels = {c.topic: c for c in live.channels}
        batch_channels = {c.topic: c for c in batch.channels}
        live_keys, batch_keys = set(live.session), set(batch.session)
        live_parameters, batch_parameters = live.parameters, batch.parameters
    # every output of the node (its inputs and /diagnostics carry nothing in a batch run)
    outputs = [t for t in live_channels if t.startswith('/rig/') and '/disturbance/' not in t
               and not t.endswith(('_setpoint', '/joint_commands'))] + ['/clock']
    assert list(batch_channels) == outputs
    for topic in outputs:
        assert batch_channels[topic].schema_name == live_channels[topic].schema_name
        assert batch_channels[topic].metadata == live_channels[topic].metadata
    # a batch run has no /diagnostics, so no sequence number of it either
    assert live_keys - {'diagnostics_sequence_at_start'} <= batch_keys
    for name in Parameters().as_dict():
        assert type(batch_parameters[name]) is type(live_parameters[name])
    live_s, batch_s = load_session(live_path), load_session(batch_path)
    for topic in ('/rig/joint_states', '/rig/contact_wrench'):
        assert set(live_s[topic]['frame_id']) == set(batch_s[topic]['frame_id'])
    assert set(live_s['/rig/joint_states'].keys()) == set(batch_s['/rig/joint_states'].keys())


def test_stability_numbers_and_plot(tmp_path, capsys):
    assert run_cli('stability', '--out', str(tmp_path), '--points', '11', '--format',
                   'png') == 0
    out = capsys.readouterr().out
    assert '0.92286' in out and '0.02758' in out and '0.0277' in out
    with open(tmp_path / 'stability_boundary.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 11
    for row in rows[1:]:
        # on the curve the largest real part of the sliding eigenvalues changes sign
        p = Parameters().replace(law='custom', rho=1.0, D_star=float(row['D_star']))
        d = float(row['D_critical'])
        assert growth_rate(p.replace(D=0.99 * d)) > 0.0 > growth_rate(p.replace(D=1.01 * d))
    assert float(rows[0]['D_critical']) == 0.0      # D* = 0: stable for every D > 0
    assert_png(tmp_path / 'stability_boundary.png')


def test_sweep_of_damping_for_law_III(tmp_path, capsys):
    out = tmp_path / 'serial'
    assert run_cli('sweep', '--param', 'D', '--values', '0.005,0.01,0.03', '--scenario',
                   'fig04_05_undisturbed', '--law', 'III', '--workers', '1', '--format', 'png',
                   '--out', str(out), '@np') == 0
    rows = _csv(out / 'sweep_D.csv')
    assert [float(r['D']) for r in rows] == [0.005, 0.01, 0.03]
    cycles = [int(r['n_cycles']) for r in rows]
    # more internal damping, less negative damping 2(D - D*): fewer cycles, stable at 0.03
    assert cycles[0] > cycles[1] > cycles[2] == 0
    assert [r['outcome'] for r in rows] == ['stick_slip', 'stick_slip', 'sliding']
    # the onset of the first cycle: -onset is how long before the stop it begins
    assert float(rows[0]['cycle_onset_tau']) < float(rows[1]['cycle_onset_tau']) < 0
    assert rows[2]['cycle_onset_tau'] == ''
    assert_png(out / 'sweep_D.png')
    assert '3 points: 2 stick-slip, 1 sliding, 0 invalid' in capsys.readouterr().out


def test_sweep_two_parameters_in_parallel_equals_serial(tmp_path):
    args = ['sweep', '--param', 'eta0', '--values', '0.05pi:0.2pi:3', '--param2', 'D_star',
            '--values2=-0.02,0.0', '--law', 'II', '--format', 'png', '@np']
    assert run_cli(*args, '--workers', '1', '--out', str(tmp_path / 's')) == 0
    assert run_cli(*args, '--workers', '2', '--out', str(tmp_path / 'p')) == 0
    serial = _csv(tmp_path / 's' / 'sweep_eta0_D_star.csv')
    parallel = _csv(tmp_path / 'p' / 'sweep_eta0_D_star.csv')
    assert len(serial) == 6 and serial == parallel
    assert {float(r['D_star']) for r in serial} == {-0.02, 0.0}
    for name in ('cycles', 'onset'):
        assert_png(tmp_path / 'p' / f'sweep_eta0_D_star_{name}.png')


def test_sweep_says_why_a_point_is_invalid(tmp_path, capsys):
    # eta0' above the initial drive velocity v = 0.3 pi is never reached
    assert run_cli('sweep', '--param', 'eta0', '--values', '0.1pi,0.5pi', '--format', 'png',
                   '--out', str(tmp_path), '@np') == 0
    rows = _csv(tmp_path / 'sweep_eta0.csv')
    assert [r['outcome'] for r in rows] == ['stick_slip', 'invalid']
    assert rows[0]['reason'] == '' and rows[1]['reason'] == (
        "eta0' = 0.5 pi is above the initial drive velocity v = 0.3 pi: the drive never "
        'passes it')
    out = capsys.readouterr().out
    assert '1 invalid' in out and ("invalid (1): eta0' above the initial drive velocity v = "
                                   '0.3 pi: the drive never passes it') in out


def test_info_prints_the_session_summary(fig7, capsys):
    assert run_cli('info', str(fig7 / 'fig07_law_iv_low_velocity_IV.mcap')) == 0
    out = capsys.readouterr().out
    assert '/rig/joint_states' in out and 'sensor_msgs/msg/JointState' in out
    assert 'finalized' in out
    # every metadata line has a value (no empty "case:" for a figure without cases)
    assert 'scenario:        fig07_law_iv_low_velocity' in out
    assert not [line for line in out.splitlines() if line.rstrip().endswith(':')
                and not line.startswith(('topics', 'parameters'))]
    # a key longer than the column keeps a space before its value
    assert 'physical_parameters: {"M": 5.0' in out
    # a batch run has no wall clock: its log times say what they are
    assert 'wall clock' not in out and '(log_time: write start + simulation time)' in out


def test_resim_of_a_batch_session_reproduces_it(fig7, capsys, tmp_path):
    session = fig7 / 'fig07_law_iv_low_velocity_IV.mcap'
    assert run_cli('resim', str(session)) == 0
    assert 'xi2_dot' in capsys.readouterr().out
    # a copy whose recorded law differs cannot reproduce the trajectory
    from stickslip_ros.sessions import SessionReader, SessionWriter
    tampered = tmp_path / 'tampered.mcap'
    with SessionReader(str(session)) as reader:
        metadata = {k: v for k, v in reader.session.items()
                    if k not in ('format_version', 'package_version', 'start_time')}
        metadata['parameters'] = dict(reader.parameters, D=0.02)
        writer = SessionWriter(str(tampered), metadata)
        for c in reader.channels:
            writer.add_channel(c.topic, c.schema_name, c.metadata['offered_qos_profiles'])
        for m in reader.messages(raw=True):
            writer.write_serialized(m.topic, m.message, m.log_time, m.publish_time)
        writer.close()
    assert run_cli('resim', str(tampered)) == 1


@pytest.mark.parametrize('argv, words', [
    (['run', 'fig99'], 'unknown scenario'),
    (['run', '/nonexistent.yaml'], '/nonexistent.yaml: no such file'),
    (['run', 'fig6', '--laws', 'V'], 'no law V'),
    (['run', 'fig6', '--dt', '-1'], 'argument --dt: must be > 0 (the sample step in tau)'),
    (['run', 'fig6', '--dt', '0'], 'argument --dt: must be > 0'),
    (['run', 'fig6', '--dt', 'abc'], 'argument --dt: expected a number'),
    (['run', 'fig6', '--dt', 'nan'], 'argument --dt: must be > 0'),
    (['run', 'fig6', '--dpi', '0'], 'argument --dpi: must be >= 1'),
    (['run', 'fig6', '--format', 'bmp'], 'unknown format bmp'),
    (['run', 'fig6', '--units', 'furlongs'], "invalid choice: 'furlongs'"),
    (['run'], 'the following arguments are required: scenario'),
    (['figures', '--workers', '0'], 'argument --workers: must be >= 1'),
    (['figures', '--scenarios', 'fig99'], 'unknown scenario'),
    (['stability', '--points', '1'], 'argument --points: must be >= 2'),
    (['stability', '--D-star-max', '-0.1'], 'argument --D-star-max: must be > 0'),
    (['info', '/nonexistent/session.mcap'], 'session.mcap'),
    (['sweep', '--param', 'D', '--values', '0.01:x:3'], '--values'),
    (['sweep', '--param', 'D', '--values', '0.01:0.02:x'], 'must be an integer'),
    (['sweep', '--param', 'a', '--values', '0.01'], 'a must be < 0'),
    (['sweep', '--param', 'D', '--values', '0.01', '--values2', '1'], '--values2 needs'),
    (['sweep', '--param', 'D', '--values', '0.01', '--case', 'z'], "no case 'z'"),
    (['sweep', '--param', 'q', '--values', '1'], "invalid choice: 'q'"),
    (['sweep', '--param', 'D', '--values', '0.01', '--scheduler', 'tcp://127.0.0.1:9'],
     'cannot connect to the Dask scheduler'),
    (['frobnicate'], "invalid choice: 'frobnicate'"),
])
def test_errors_are_one_line_with_exit_code_2(argv, words, capsys):
    assert cli.main(argv + (['--no-progress'] if argv[0] in ('run', 'sweep') else [])) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('stickslip: error:'), captured.err
    assert words.lower() in lines[0].lower()
    # no argparse usage block, no names of the parser's own functions
    assert 'usage' not in lines[0] and ' _' not in lines[0] and 'invalid _' not in lines[0]


def test_a_refused_dt_writes_nothing(tmp_path):
    assert run_cli('run', 'fig6', '--dt', '-1', '--out', str(tmp_path / 'x'), '@np') == 2
    assert not (tmp_path / 'x').exists()


def test_console_script_error_has_no_traceback():
    exe = console_script('stickslip')
    proc = subprocess.run([exe, 'run', 'no_such_scenario'], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert 'unknown scenario' in proc.stderr

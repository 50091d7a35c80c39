"""
Sweeps at scale: a real Dask cluster gives the local results, and Ctrl-C keeps what finished.

The cluster is ``distributed.LocalCluster`` with two worker processes, started once for the
module.  One interrupt test runs ``stickslip sweep`` as a user does, in its own process, and
sends it SIGINT once its progress bar shows finished points; the others raise
KeyboardInterrupt where Ctrl-C raises it, in the loop that collects the finished chunks.
"""

import csv
import os
import re
import signal
import subprocess
import threading
import time

from console_scripts import console_script
import numpy as np
import pytest

from stickslip_ros.studies import cli

GRID = ['--param', 'eta0', '--values', '0.05pi:0.25pi:4', '--param2', 'D_star',
        '--values2=-0.02:0.01:3', '--law', 'II', '--format', 'png', '--no-progress']
# A grid that takes a while (about 40 s of work on two workers), to be interrupted.
LONG = ['sweep', '--param', 'eta0', '--values', '0.02pi:0.18pi:100', '--param2', 'D_star',
        '--values2=-0.03:0.01:100', '--law', 'II', '--format', 'png']


def _csv(path):
    with open(path, newline='', encoding='utf-8') as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope='module')
def cluster():
    """Start a local Dask cluster of two worker processes (one thread each)."""
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=60) as c:
        yield c


def test_a_sweep_on_dask_equals_the_local_one(tmp_path, cluster):
    assert cli.main(['sweep', *GRID, '--workers', '1', '--out', str(tmp_path / 'local')]) == 0
    assert cli.main(['sweep', *GRID, '--scheduler', cluster.scheduler_address, '--out',
                     str(tmp_path / 'dask')]) == 0
    local = _csv(tmp_path / 'local' / 'sweep_eta0_D_star.csv')
    dask = _csv(tmp_path / 'dask' / 'sweep_eta0_D_star.csv')
    assert len(local) == 12 and dask == local
    assert {r['outcome'] for r in local} == {'sliding', 'stick_slip'}


def _stickslip():
    return console_script('stickslip')


def _interrupt(argv, out):
    """Start a sweep, SIGINT it once points finished; return (seconds to exit, proc, err)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS='1')
    proc = subprocess.Popen([_stickslip(), *argv, '--out', str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)
    err = []

    def read():
        for chunk in iter(lambda: proc.stderr.read1(4096), b''):
            err.append(chunk.decode(errors='replace'))
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            done = [int(n) for n in re.findall(r'\| *(\d+)/\d+', ''.join(err))]
            if done and max(done) > 0:
                break
            assert proc.poll() is None, ''.join(err)
            time.sleep(0.05)
        else:
            pytest.fail('the sweep showed no progress: ' + ''.join(err))
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        elapsed = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=5)
    return elapsed, proc, ''.join(err)


def _check_partial(out, err, proc):
    assert proc.returncode == 130, err
    last = err.replace('\r', '\n').strip().splitlines()[-1]
    m = re.fullmatch(r'stickslip: interrupted: (\d+) of 10000 points done; wrote them to '
                     r'(\S+) \(the others are not_run\)', last)
    assert m, err
    rows = _csv(m.group(2))
    assert len(rows) == 10000 and os.path.dirname(m.group(2)) == str(out)
    finished = [r for r in rows if r['outcome'] != 'not_run']
    assert 0 < len(finished) == int(m.group(1)) < 10000
    assert all(r['n_cycles'] != '' for r in finished)
    assert {r['reason'] for r in rows if r['outcome'] == 'not_run'} == \
        {'interrupted before it ran'}


def test_ctrl_c_stops_a_local_sweep_at_once_and_keeps_what_finished(tmp_path):
    elapsed, proc, err = _interrupt(LONG + ['--workers', '2'], tmp_path)
    _check_partial(tmp_path, err, proc)
    # far sooner than the rest of the grid would take (the bench measures the latency)
    assert elapsed < 10.0, elapsed


def _interrupted_in_process(scheduler=None, workers=2):
    """Run a long sweep whose second finished chunk raises KeyboardInterrupt, as Ctrl-C does."""
    from stickslip_ros.studies.scenarios import load_scenario
    from stickslip_ros.studies.sweep import grid_points, SweepTask
    from stickslip_ros.studies.sweep_exec import execute
    scenario = load_scenario('fig06_sudden_stop')
    names = ('eta0', 'D_star')
    points = grid_points(names, (np.linspace(0.02, 0.18, 60) * np.pi,
                                 np.linspace(-0.03, 0.01, 60)))
    task = SweepTask(scenario.cases[0], 'II', scenario.terminal_fraction, names)
    done = []
    raised = []

    def finished(chunk):
        done.extend(chunk)
        if len(done) > len(chunk) and not raised:
            raised.append(time.monotonic())
            raise KeyboardInterrupt
    interrupted = execute(task, points, finished, workers=workers, scheduler=scheduler)
    return interrupted, time.monotonic() - raised[0], done, len(points)


def _task_count(dask_scheduler):
    return len(dask_scheduler.tasks)


def test_an_interrupt_on_dask_cancels_what_has_not_run(cluster):
    from distributed import Client
    interrupted, elapsed, done, total = _interrupted_in_process(cluster.scheduler_address)
    assert interrupted and elapsed < 2.0, elapsed
    assert 0 < len(done) < total and len({index for index, _ in done}) == len(done)
    # the cluster is free again: the pending chunks were cancelled, not run
    with Client(cluster.scheduler_address, timeout='10s') as client:
        deadline = time.monotonic() + 5
        while any(client.processing().values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(client.processing().values())
        while client.run_on_scheduler(_task_count) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert client.run_on_scheduler(_task_count) == 0


def test_an_interrupt_of_local_workers_returns_the_finished_points():
    interrupted, elapsed, done, total = _interrupted_in_process(workers=2)
    assert interrupted and elapsed < 2.0, elapsed
    assert 0 < len(done) < total
    assert all(p.outcome in ('sliding', 'stick_slip') for _, p in done)

"""
Sweeps at scale: a real Dask cluster gives the local results, and Ctrl-C keeps what finished.

The cluster is ``distributed.LocalCluster`` with two worker processes, started once for the
module.  One interrupt test runs ``stickslip sweep`` as a user does, in its own process, on a
grid of 100 000 points (minutes of work), and sends it SIGINT once its progress bar shows
finished points.  The others run a sweep whose points after the first two chunks wait for the
test (``held_sweep``), and raise KeyboardInterrupt where Ctrl-C raises it, in the loop that
collects the finished chunks: the interrupt always finds work that cannot have finished.
"""

import csv
import multiprocessing
import os
import re
import signal
import subprocess
import threading
import time

from console_scripts import console_script
import distributed
import held_sweep
import numpy as np
import pytest

from stickslip_ros.studies import cli

GRID = ['--param', 'eta0', '--values', '0.05pi:0.25pi:4', '--param2', 'D_star',
        '--values2=-0.02:0.01:3', '--law', 'II', '--format', 'png', '--no-progress']
# A grid of 100 000 points, minutes of work on two workers: it is interrupted as soon as its
# first points are done, far from its end.
LONG_POINTS = 100_000
LONG = ['sweep', '--param', 'eta0', '--values', '0.02pi:0.18pi:100', '--param2', 'D_star',
        '--values2=-0.03:0.01:1000', '--law', 'II', '--format', 'png']


def _csv(path):
    with open(path, newline='', encoding='utf-8') as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope='module')
def cluster():
    """Start a local Dask cluster of two worker processes (one thread each)."""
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
    """Start a sweep, SIGINT it once points finished; return (proc, its stderr)."""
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
        while True:
            done = [int(n) for n in re.findall(r'\| *(\d+)/\d+', ''.join(err))]
            if done and max(done) > 0:
                break
            assert proc.poll() is None, ''.join(err)
            if time.monotonic() > deadline:
                pytest.fail('timed out waiting for the sweep to show progress: ' + ''.join(err))
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            pytest.fail('timed out waiting for the sweep to exit after SIGINT')
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=5)
    return proc, ''.join(err)


def _check_partial(out, err, proc):
    assert proc.returncode == 130, err
    last = err.replace('\r', '\n').strip().splitlines()[-1]
    m = re.fullmatch(r'stickslip: interrupted: (\d+) of 100000 points done; wrote them to '
                     r'(\S+) \(the others are not_run\)', last)
    assert m, err
    rows = _csv(m.group(2))
    assert len(rows) == LONG_POINTS and os.path.dirname(m.group(2)) == str(out)
    finished = [r for r in rows if r['outcome'] != 'not_run']
    assert 0 < len(finished) == int(m.group(1)) < LONG_POINTS
    assert all(r['n_cycles'] != '' for r in finished)
    assert {r['reason'] for r in rows if r['outcome'] == 'not_run'} == \
        {'interrupted before it ran'}


def test_ctrl_c_stops_a_local_sweep_at_once_and_keeps_what_finished(tmp_path):
    # the seconds from SIGINT to exit are bench/bench_studies.py's figure
    proc, err = _interrupt(LONG + ['--workers', '2'], tmp_path / 'out')
    _check_partial(tmp_path / 'out', err, proc)


# The grid of the in-process interrupts: 60 x 60 points in chunks of 16 on two workers.
_SIZE = 16


def _interrupted_in_process(folder, scheduler=None, workers=2):
    """
    Interrupt a held sweep at its second finished chunk, as Ctrl-C does; release it after.

    Only the points of two chunks can run before the release, so the interrupt comes while
    the rest of the grid is waiting.  Return (interrupted, the points handed over, total).
    """
    from stickslip_ros.studies.scenarios import load_scenario
    from stickslip_ros.studies.sweep import grid_points
    from stickslip_ros.studies.sweep_exec import chunk_points, execute
    scenario = load_scenario('fig06_sudden_stop')
    names = ('eta0', 'D_star')
    points = grid_points(names, (np.linspace(0.02, 0.18, 60) * np.pi,
                                 np.linspace(-0.03, 0.01, 60)))
    chunks = chunk_points(points, workers)
    assert {len(c) for c in chunks} == {_SIZE}
    task = held_sweep.HeldTask(scenario.cases[0], 'II', scenario.terminal_fraction, names,
                               folder=str(folder), free=2, chunks=tuple(chunks))
    done = []
    handed = []

    def finished(chunk):
        done.extend(chunk)
        handed.append(len(chunk))
        if len(handed) == 2:
            raise KeyboardInterrupt
    interrupted = execute(task, points, finished, workers=workers, scheduler=scheduler)
    return interrupted, done, len(points)


def _task_count(dask_scheduler):
    return len(dask_scheduler.tasks)


def _wait_for(condition, what, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out waiting for {what}')
        time.sleep(0.05)


def test_an_interrupt_on_dask_cancels_what_has_not_run(cluster, tmp_path):
    interrupted, done, total = _interrupted_in_process(tmp_path, cluster.scheduler_address)
    assert interrupted
    # the two free chunks, each point once; the held ones are not handed over
    assert len(done) == 2 * _SIZE and len({index for index, _ in done}) == len(done)
    assert all(p.outcome in ('sliding', 'stick_slip') for _, p in done)
    # the cluster is free while the held points still wait: the pending chunks were cancelled
    # on the scheduler (a chunk left pending could not have finished)
    with distributed.Client(cluster.scheduler_address, timeout='10s') as client:
        _wait_for(lambda: not any(client.processing().values())
                  and client.run_on_scheduler(_task_count) == 0, 'the cluster to be free')
    assert held_sweep.ran(tmp_path) == 2 * _SIZE
    # the chunks already running on the two workers end on their own; nothing else runs
    held_sweep.release(tmp_path)
    _wait_for(lambda: held_sweep.ran(tmp_path) > 2 * _SIZE, 'the held chunks to run')
    assert held_sweep.ran(tmp_path) <= 4 * _SIZE


def test_an_interrupt_of_local_workers_returns_the_finished_points(tmp_path):
    before = set(multiprocessing.active_children())
    interrupted, done, total = _interrupted_in_process(tmp_path, workers=2)
    assert interrupted
    assert len(done) == 2 * _SIZE and len({index for index, _ in done}) == len(done)
    assert all(p.outcome in ('sliding', 'stick_slip') for _, p in done)
    # released, each worker finishes the point it waited in, sees the stop flag and leaves:
    # at most one more point per worker, and no chunk starts
    held_sweep.release(tmp_path)
    _wait_for(lambda: not set(multiprocessing.active_children()) - before,
              'the worker processes to exit')
    assert 2 * _SIZE <= held_sweep.ran(tmp_path) <= 2 * _SIZE + 2

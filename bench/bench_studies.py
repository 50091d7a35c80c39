#!/usr/bin/env python3
"""
Benchmark the paper-studies command line: ``stickslip figures``, a large sweep, Ctrl-C.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_studies.py [--grid 200] [--workers 2]
        [--no-scipy] [--scipy-sweep-points 20] [--skip figures,sweep,interrupt]

Prints wall times only (no assertions), with the load average beside them:

* ``stickslip figures`` (all scenarios, the report's evidence, PNG + PDF), and --quick, in a
  fresh interpreter each (so imports count, as for a user); the target is < 10 s;
* its simulation part alone, and the same runs on the scipy ``solve_ivp`` + events reference
  of the core's benchmark (test/oracles/scipy_reference.py, DOP853 at rtol 1e-10, atol
  1e-12), where that reference applies (two-mass runs without the seeded perturbation);
* a grid x grid sweep (eta0' x D* for law II around Fig. 6, as section 8 suggests) with
  ``--workers`` processes, against the same points run the plain way (a new integrator per
  point, integrated to the window's end) in this process; the target is 200 x 200 on two
  workers in <= 60 s;
* how long ``stickslip sweep`` takes to exit after SIGINT, locally and on a two-process
  ``distributed.LocalCluster`` (target: within a second).
"""

import argparse
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'test'))

import numpy as np  # noqa: E402
from stickslip_ros.core import simulate, Stop  # noqa: E402
from stickslip_ros.studies.outcome import classify  # noqa: E402
from stickslip_ros.studies.runs import run_scenario, simulate_law  # noqa: E402
from stickslip_ros.studies.scenarios import list_scenarios, load_scenario  # noqa: E402
from stickslip_ros.studies.sweep import evaluate_point, point_setup, RigCache  # noqa: E402
from stickslip_ros.studies.sweep_exec import run_sweep  # noqa: E402

SWEEP = ('eta0', 'D_star')


def _load():
    return '/'.join(f'{x:.1f}' for x in os.getloadavg())


def _stickslip():
    return [os.path.join(os.path.dirname(sys.executable), 'stickslip')]


def _cli(args, out):
    """Wall time of one `stickslip` invocation in a fresh interpreter."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS='1')
    start = time.perf_counter()
    subprocess.run(_stickslip() + [*args, '--out', out, '--no-progress'], check=True, cwd=ROOT,
                   env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def bench_figures():
    """`stickslip figures` full and --quick, fresh interpreters."""
    with tempfile.TemporaryDirectory() as tmp:
        full = _cli(['figures'], os.path.join(tmp, 'full'))
        load = _load()
        files = len([f for f in os.listdir(os.path.join(tmp, 'full'))
                     if f.endswith(('.png', '.pdf'))])
        quick = _cli(['figures', '--quick'], os.path.join(tmp, 'quick'))
    print(f'stickslip figures: {full:.1f} s (--quick: {quick:.1f} s), fresh interpreter, '
          f'report.md + {files} PNG/PDF files; load {load}')


def _scipy_run(params, tau_end, dt, t_out_start, disturbances):
    from oracles.scipy_reference import RefDisturbance, simulate_reference
    ref = [RefDisturbance('stop', d.time(params)) for d in disturbances
           if isinstance(d, Stop)]
    return simulate_reference(params, tau_end, dt=dt, t_out_start=t_out_start,
                              disturbances=ref)


def bench_simulations(scipy):
    """Core vs scipy on the runs of `figures` (the simulation part only)."""
    scenarios = [load_scenario(p) for p in list_scenarios()]
    start = time.perf_counter()
    results = [run_scenario(s) for s in scenarios]
    core_all = time.perf_counter() - start
    print(f'figures, simulations only (core, {sum(len(r.runs) for r in results)} runs, samples '
          f'every 0.1): {core_all:.2f} s; load {_load()}')
    if not scipy:
        return
    core_t = scipy_t = 0.0
    n = 0
    for res in results:
        for r in res.runs:
            case = r.case
            if r.params.model != 'two_mass' or case.perturbation_for(r.law) is not None:
                continue
            t0 = time.perf_counter()
            simulate_law(case, r.law)
            t1 = time.perf_counter()
            _scipy_run(r.params, case.tau_end, case.dt, case.output_start, case.disturbances())
            t2 = time.perf_counter()
            core_t += t1 - t0
            scipy_t += t2 - t1
            n += 1
    print(f'  the {n} runs scipy can do: core {core_t:.2f} s, scipy {scipy_t:.1f} s '
          f'({scipy_t / core_t:.0f}x slower)')


def _plain_point(case, law, point):
    """One grid point the plain way: a new integrator, integrated to the window's end."""
    setup = point_setup(case, law, point)
    run = simulate(setup.params, case.tau_end, dt=0.0, disturbances=setup.disturbances,
                   audit_energy=False)
    return classify(run.events, setup.params, case.window[0], 0.05)


def bench_sweep(grid, workers, scipy_points):
    """Time a grid x grid sweep of eta0' x D* (law II, Fig. 6)."""
    scenario = load_scenario('fig06_sudden_stop')
    case = scenario.cases[0]
    values = (np.linspace(0.02, 0.28, grid) * math.pi, np.linspace(-0.03, 0.01, grid))
    # a 20 x 10 subgrid, point by point the plain way and the sweep's way in turn (CPU time of
    # this process, so that other load on the machine counts less)
    sub = (values[0][::max(1, grid // 20)], values[1][::max(1, grid // 10)])
    cache = RigCache()
    plain = reused = 0.0
    n = 0
    for d_star in sub[1]:
        for eta0 in sub[0]:
            point = {'eta0': eta0, 'D_star': d_star}
            t0 = time.process_time()
            a = _plain_point(case, 'II', point)
            t1 = time.process_time()
            b = evaluate_point(case, 'II', 0.05, point, cache)
            t2 = time.process_time()
            assert (a.n_stick, a.n_cycles, a.outcome) == (b.n_stick, b.n_cycles, b.outcome)
            plain += t1 - t0
            reused += t2 - t1
            n += 1
    print(f'sweep points, CPU each: {reused / n * 1e3:.2f} ms (integrators reused, runs end at '
          f'the stop) against {plain / n * 1e3:.2f} ms the plain way (a new integrator, to the '
          f'window end); load {_load()}')
    print(f'  so {grid} x {grid} on {workers} idle cores would take about '
          f'{reused / n * grid ** 2 / workers:.0f} s')
    start = time.perf_counter()
    result = run_sweep(scenario, 'II', SWEEP, values, workers=workers)
    wall = time.perf_counter() - start
    counts = result.counts()
    print(f'sweep {grid} x {grid} ({" x ".join(SWEEP)}, law II, Fig. 6) with {workers} '
          f'worker(s): {wall:.1f} s, {wall / grid ** 2 * 1e3:.2f} ms per point, '
          f'{counts["stick_slip"]} stick-slip points; load {_load()}')
    if scipy_points:
        start = time.perf_counter()
        rng = np.random.default_rng(0)
        for i, j in rng.integers(0, grid, size=(scipy_points, 2)):
            setup = point_setup(case, 'II', {'eta0': values[0][i], 'D_star': values[1][j]})
            _scipy_run(setup.params, case.tau_end, case.tau_end, 0.0, setup.disturbances)
        scipy = (time.perf_counter() - start) / scipy_points
        print(f'  scipy reference: {scipy * 1e3:.0f} ms per point ({scipy_points} random '
              f'points), so about {scipy * grid ** 2 / max(1, workers):.0f} s for the grid '
              f'on {workers} worker(s)')


def _interrupt_latency(extra):
    """Seconds from SIGINT to the exit of a long `stickslip sweep`, once points finished."""
    argv = _stickslip() + ['sweep', '--param', 'eta0', '--values', '0.02pi:0.18pi:100',
                           '--param2', 'D_star', '--values2=-0.03:0.01:100', '--law', 'II',
                           '--format', 'png', *extra]
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen(argv + ['--out', tmp], stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE,
                                env=dict(os.environ, OPENBLAS_NUM_THREADS='1'))
        err = []
        reader = threading.Thread(target=lambda: err.extend(
            iter(lambda: proc.stderr.read1(4096).decode(errors='replace'), '')), daemon=True)
        reader.start()
        while not any(int(n) > 0 for n in re.findall(r'\| *(\d+)/\d+', ''.join(err))):
            if proc.poll() is not None:
                raise RuntimeError(''.join(err))
            time.sleep(0.02)
        time.sleep(1.0)
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        proc.wait()
        return time.perf_counter() - sent, ''.join(err).replace('\r', '\n').splitlines()[-1]


def bench_interrupt():
    """Ctrl-C latency of a sweep on local processes and on a Dask LocalCluster."""
    latency, line = _interrupt_latency(['--workers', '2'])
    print(f'Ctrl-C of a local 2-worker sweep: exit {latency:.2f} s after SIGINT; load {_load()}'
          f'\n  {line}')
    try:
        from distributed import LocalCluster
    except ImportError:
        print('  (no dask.distributed: the Dask latency is not measured)')
        return
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=60) as cluster:
        latency, line = _interrupt_latency(['--scheduler', cluster.scheduler_address])
    print(f'Ctrl-C of a sweep on a 2-process Dask LocalCluster: exit {latency:.2f} s after '
          f'SIGINT; load {_load()}\n  {line}')


def main(argv=None):
    """Run the benchmarks and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--grid', type=int, default=200)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--no-scipy', action='store_true')
    parser.add_argument('--scipy-sweep-points', type=int, default=20)
    parser.add_argument('--skip', default='', help='comma-separated: figures,sweep,interrupt')
    args = parser.parse_args(argv)
    skip = set(args.skip.split(','))
    print(f'python {sys.version.split()[0]}, {os.cpu_count()} cores, load {_load()}')
    if 'figures' not in skip:
        bench_figures()
        bench_simulations(not args.no_scipy)
    if 'sweep' not in skip:
        bench_sweep(args.grid, args.workers, 0 if args.no_scipy else args.scipy_sweep_points)
    if 'interrupt' not in skip:
        bench_interrupt()
    return 0


if __name__ == '__main__':
    sys.exit(main())

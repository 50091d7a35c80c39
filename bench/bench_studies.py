#!/usr/bin/env python3
"""
Benchmark the paper-studies command line: ``stickslip figures`` and a 50 x 50 sweep.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_studies.py [--grid 50] [--workers 2]
        [--no-scipy] [--scipy-sweep-points 20]

Prints wall times only (no assertions):

* ``stickslip figures`` (all 9 scenarios, 22 runs, report and 17 PNGs), full and --quick, in
  a fresh interpreter each (so imports count, as for a user);
* its simulation part alone, and the same runs on the scipy ``solve_ivp`` + events
  reference of the core's benchmark (test/oracles/scipy_reference.py, DOP853 at rtol 1e-10,
  atol 1e-12), where that reference applies: two-mass runs without the seeded perturbation
  (it models neither the one-mass system nor the kick);
* a grid x grid sweep (default eta0' x D* for law II around Fig. 6, as section 8 suggests)
  with ``--workers`` processes, and a scipy estimate for it from ``--scipy-sweep-points``
  points of the same grid.
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'test'))

import numpy as np  # noqa: E402
from stickslip_ros.core import Stop  # noqa: E402
from stickslip_ros.studies.runs import run_scenario, simulate_law  # noqa: E402
from stickslip_ros.studies.scenarios import list_scenarios, load_scenario  # noqa: E402
from stickslip_ros.studies.sweep import point_setup, run_sweep  # noqa: E402


def _cli(args, out):
    """Wall time of one `stickslip` invocation in a fresh interpreter."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS='1')
    start = time.perf_counter()
    subprocess.run([sys.executable, '-m', 'stickslip_ros.studies.cli', *args,
                    '--out', out, '--no-progress'],
                   check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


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
          f'every 0.1): {core_all:.2f} s')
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
            core = simulate_law(case, r.law)
            t1 = time.perf_counter()
            ref = _scipy_run(r.params, case.tau_end, case.dt, case.output_start,
                             case.disturbances())
            t2 = time.perf_counter()
            core_t += t1 - t0
            scipy_t += t2 - t1
            n += 1
            core_sticks = sum(1 for e in core.events if e.kind == 'stick')
            if core_sticks != ref.stick_count:
                print(f'  note: {r.stem}: core {core_sticks} stick phases, scipy '
                      f'{ref.stick_count}')
    print(f'  the {n} runs scipy can do: core {core_t:.2f} s, scipy {scipy_t:.1f} s '
          f'({scipy_t / core_t:.0f}x slower)')


def bench_sweep(grid, workers, scipy_points):
    """Time a grid x grid sweep of eta0' x D* (law II, Fig. 6)."""
    scenario = load_scenario('fig06_sudden_stop')
    values = (np.linspace(0.02, 0.28, grid) * math.pi, np.linspace(-0.03, 0.01, grid))
    names = ('eta0', 'D_star')
    for w in sorted({1, workers}) if grid <= 10 else [workers]:
        start = time.perf_counter()
        result = run_sweep(scenario, 'II', names, values, workers=w)
        wall = time.perf_counter() - start
        print(f'sweep {grid} x {grid} (eta0 x D_star, law II, Fig. 6) with {w} worker(s): '
              f'{wall:.1f} s, {wall / grid ** 2 * 1e3:.1f} ms per point, '
              f'{int((result.outcome == 1).sum())} stick-slip points')
    if scipy_points:
        rng = np.random.default_rng(0)
        case = scenario.cases[0]
        picks = rng.integers(0, grid, size=(scipy_points, 2))
        start = time.perf_counter()
        for i, j in picks:
            point = {'eta0': values[0][i], 'D_star': values[1][j]}
            params, disturbances = point_setup(case, 'II', point)
            _scipy_run(params, case.tau_end, case.tau_end, 0.0, disturbances)
        per_point = (time.perf_counter() - start) / scipy_points
        print(f'  scipy reference: {per_point * 1e3:.0f} ms per point ({scipy_points} random '
              f'points), so about {per_point * grid ** 2 / max(1, workers):.0f} s for the grid '
              f'on {workers} worker(s)')


def main(argv=None):
    """Run the benchmarks and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--grid', type=int, default=50)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--no-scipy', action='store_true')
    parser.add_argument('--scipy-sweep-points', type=int, default=20)
    args = parser.parse_args(argv)
    print(f'python {sys.version.split()[0]}, {os.cpu_count()} cores')
    with tempfile.TemporaryDirectory() as tmp:
        full = _cli(['figures'], os.path.join(tmp, 'full'))
        quick = _cli(['figures', '--quick'], os.path.join(tmp, 'quick'))
    print(f'stickslip figures: {full:.1f} s (--quick: {quick:.1f} s), fresh interpreter, '
          'report.md + 17 PNGs')
    bench_simulations(not args.no_scipy)
    bench_sweep(args.grid, args.workers, 0 if args.no_scipy else args.scipy_sweep_points)
    return 0


if __name__ == '__main__':
    sys.exit(main())

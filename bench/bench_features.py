#!/usr/bin/env python3
"""
Benchmark the features-only path (``core.run_features``) against scipy DOP853 with events.

In one run, with the load average before and after:

* sweep points of the Fig. 6 map (law II, eta0' and D* random), as ``stickslip sweep`` runs
  them (``studies.sweep.evaluate_point``: integrators kept per parameter set, the features
  path, the counts compiled), beside the same points through Event objects and
  ``outcome.classify`` (``evaluate_point_events``), against the independent scipy
  ``solve_ivp`` + events reference (test/oracles/scipy_reference.py) at rtol 1e-10,
  atol 1e-12 on the same points;
* the section-7 study (2400 pi, u = 0.1, alpha = 0.85, laws I-IV): ``run_features`` with the
  samples every 0.05 against the scipy reference's run with the same output grid.

Both sides run the same points the same number of times (``--repeat``; the best of each is
kept); a warm-up run of each side comes first (compilation, imports, the mode systems).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_features.py [--points 24] [--laws II]
"""

import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), 'test'))

from oracles.scenarios import section7  # noqa: E402
from oracles.scipy_reference import RefDisturbance, simulate_reference  # noqa: E402
from stickslip_ros.core import run_features, warm_up  # noqa: E402

DT = 0.05


def _load():
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def _best(function, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - t0)
    return best


def sweep_points(count, repeat):
    """Time sweep points: the features path, the Event path, scipy DOP853 (the same points)."""
    from stickslip_ros.studies.scenarios import load_scenario
    from stickslip_ros.studies.sweep import (evaluate_point, evaluate_point_events,
                                             point_setup, RigCache)
    case = load_scenario('fig06_sudden_stop').cases[0]
    rng = np.random.default_rng(1)
    points = [{'eta0': e * math.pi, 'D_star': d}
              for e, d in zip(rng.uniform(0.02, 0.28, count), rng.uniform(-0.03, 0.01, count))]
    cache = RigCache(size=count)
    for point in points:      # the integrators and their mode systems built once
        evaluate_point(case, 'II', 0.05, point, cache)

    def scipy_point(point):
        setup = point_setup(case, 'II', point)
        ref = [RefDisturbance('stop', d.time(setup.params)) for d in setup.disturbances]
        simulate_reference(setup.params, setup.params.stop_time, dt=setup.params.stop_time,
                           disturbances=ref, rtol=1e-10, atol=1e-12, method='DOP853')

    scipy_point(points[0])
    core = _best(lambda: [evaluate_point(case, 'II', 0.05, p, cache) for p in points],
                 repeat) / count
    events = _best(lambda: [evaluate_point_events(case, 'II', 0.05, p, cache) for p in points],
                   repeat) / count
    scipy = _best(lambda: [scipy_point(p) for p in points], repeat) / count
    print(f'sweep point (Fig. 6 map, law II, {count} random points, best of {repeat}): '
          f'features path {core * 1e3:.3f} ms, Event path {events * 1e3:.3f} ms, scipy DOP853 '
          f'{scipy * 1e3:.1f} ms: {scipy / core:.0f}x (Event path {scipy / events:.0f}x); '
          f'load {_load()}', flush=True)
    return scipy / core


def study(laws, repeat):
    """Time the section-7 study: run_features with samples every DT against scipy DOP853."""
    total_core = total_scipy = 0.0
    cells = []
    for law in laws:
        scenario = section7(law)
        p, tau_end = scenario.params, scenario.tau_end
        grid = DT * np.arange(int(math.floor(tau_end / DT + 1e-9)) + 1)
        run_features(p, 10.0, sample_at=grid[grid <= 10.0])
        simulate_reference(p, 10.0, dt=DT)
        core = _best(lambda: run_features(p, tau_end, sample_at=grid), repeat)
        scipy = _best(lambda: simulate_reference(p, tau_end, dt=DT, rtol=1e-10, atol=1e-12,
                                                 method='DOP853'), repeat)
        sticks = int((run_features(p, tau_end).switches()[1] == 0).sum())
        total_core += core
        total_scipy += scipy
        cells.append(f'{law}: {core:.3f} s / {scipy:.1f} s = {scipy / core:.0f}x '
                     f'({sticks} sticks)')
        print(f'section 7 law {law}: features path {core:.3f} s, scipy DOP853 {scipy:.2f} s, '
              f'{scipy / core:.0f}x, {sticks} sticks; load {_load()}', flush=True)
    print(f'section 7, all laws (best of {repeat}): features path {total_core:.3f} s, scipy '
          f'DOP853 {total_scipy:.2f} s: {total_scipy / total_core:.0f}x; load {_load()}')
    return total_scipy / total_core


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--points', type=int, default=24)
    parser.add_argument('--laws', nargs='+', default=['I', 'II', 'III', 'IV'])
    parser.add_argument('--repeat', type=int, default=1, help='runs of each side (best kept)')
    args = parser.parse_args(argv)
    warm_up()
    print(f'load {_load()}')
    ratio_point = sweep_points(args.points, args.repeat)
    ratio_study = study(args.laws, args.repeat)
    print(f'targets >= 1000x: sweep point {ratio_point:.0f}x, section-7 study '
          f'{ratio_study:.0f}x; load {_load()}')


if __name__ == '__main__':
    main()

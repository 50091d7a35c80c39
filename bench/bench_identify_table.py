#!/usr/bin/env python3
"""
The 40-set ground-truth table of ``stickslip identify``: truth, estimate, interval, covered.

The sets and the measurement are test/test_identify.py's (test/identify_truth.py: seed 7,
the paper's ranges, at least ten stick-slip cycles, noise and quantization; the noise's
generator seeded 1), identified with the test's settings (``test_identify.FAST``) or, with
``--command``, the command's.  Per set and parameter: the truth, the estimate, its 95 %
interval and whether it covers the truth (``*`` where it misses); then per parameter how
many intervals cover the truth, how many sets meet every bound (rho 1 %, D* 0.002, D 10 %,
mu and sigma 5 %, the law's class), each miss, the interval methods, and the wall time with
the load average before and after.

    OPENBLAS_NUM_THREADS=1 nice -n 19 .venv/bin/python bench/bench_identify_table.py
        [--workers 2] [--sets 40] [--command]
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), 'test'))

from identify_truth import measured, truth_sets  # noqa: E402, I100
from stickslip_ros.core import warm_up  # noqa: E402
from stickslip_ros.studies.identify import identify, Measurement  # noqa: E402

NAMES = ('rho', 'D_star', 'mu', 'sigma', 'D')


def _load():
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def checks(p, result) -> dict:
    """Return which of the issue's bounds the estimates meet."""
    e = {name: result.value(name) for name in NAMES}
    return {'rho': abs(e['rho'] - p.rho) <= 0.01 * p.rho,
            'D_star': abs(e['D_star'] - p.D_star) <= 0.002,
            'D': abs(e['D'] - p.D) <= 0.1 * p.D, 'mu': abs(e['mu'] - p.mu) <= 0.05 * p.mu,
            'sigma': abs(e['sigma'] - p.sigma) <= 0.05 * p.sigma, 'law': result.law == p.law}


def table(count: int, workers: int, settings: dict) -> dict:
    """Identify the sets; print the table and the summary; return the coverage counts."""
    sets = truth_sets(seed=7, count=count)
    rng = np.random.default_rng(1)
    covered = dict.fromkeys(NAMES, 0)
    hits, misses, methods = 0, [], {}
    print('| set | law (fit) | ' + ' | '.join(f'{n}: truth, estimate [95 %]' for n in NAMES)
          + ' | within |')
    print('|---' * (3 + len(NAMES)) + '|')
    t0 = time.perf_counter()
    for i, (p, samples) in enumerate(sets):
        result = identify(Measurement(samples.tau, measured(samples, rng)), seed=i,
                          workers=workers, **settings)
        ok = checks(p, result)
        hits += all(ok.values())
        cells = []
        for name in NAMES:
            e = result.estimates[name]
            truth = getattr(p, name)
            inside = e.covers(truth)
            covered[name] += inside
            methods[name] = e.method
            cells.append(f'{truth:.4g}, {e.value:.4g} [{e.low:.4g}, {e.high:.4g}]'
                         + ('' if inside else ' *'))
            if not inside:
                misses.append(f'set {i}: the {name} interval [{e.low:.4g}, {e.high:.4g}] '
                              f'misses {truth:.4g}')
        if not all(ok.values()):
            misses.append(f'set {i}: outside the bound of '
                          + ', '.join(k for k, v in ok.items() if not v))
        print(f'| {i} | {p.law} ({result.law}) | ' + ' | '.join(cells)
              + f' | {"yes" if all(ok.values()) else "no"} |', flush=True)
    wall = time.perf_counter() - t0
    n = len(sets)
    print(f'\nintervals covering the truth (95 %: {0.95 * n:.0f} of {n} expected): '
          + ', '.join(f'{k} {covered[k]}/{n}' for k in NAMES))
    print(f'{hits} of {n} sets within every bound (target >= 38)')
    for name in NAMES:
        print(f'  {name}: {methods[name]}')
    for line in misses:
        print(f'  miss: {line}')
    print(f'{n} sets in {wall:.1f} s ({wall / n:.2f} s each, {workers} workers); '
          f'load {_load()}')
    return covered


def main(argv=None):
    from test_identify import FAST
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--sets', type=int, default=40)
    parser.add_argument('--command', action='store_true',
                        help="the command's settings (global search always), not the test's")
    args = parser.parse_args(argv)
    warm_up()
    print(f'load {_load()}')
    table(args.sets, args.workers, {} if args.command else dict(FAST))
    print(f'load {_load()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

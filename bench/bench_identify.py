#!/usr/bin/env python3
"""
Benchmark ``stickslip identify``: a 10 s, 1 kHz session, and the 40-set ground-truth table.

In one run, with the load average before and after:

* the wall time of ``stickslip identify`` (the command, global search on ``--workers``
  processes) on a session MCAP of 10 s at 1 kHz (omega0 = 100 rad/s: tau in [0, 1000],
  10 001 samples per signal) written by the batch session writer from a law III set with
  the noise and quantization of test/identify_truth.py added to its values;
* the 40 seeded parameter sets of test/test_identify.py, identified as the command does
  (global search always, its default size): ``bench_identify_table.table``'s table (truth,
  estimate, 95 % interval, covered), the coverage counts and the misses.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_identify.py [--workers 2] [--sets 40]
"""

import argparse
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), 'test'))

from identify_truth import measured, NOISE  # noqa: E402, I100
from stickslip_ros.core import Parameters, simulate, warm_up  # noqa: E402


def _load():
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def long_session(workers):
    """Identify a 10 s, 1 kHz session MCAP through the command; print its wall time."""
    from stickslip_ros.sessions.batch_session import write_session
    from stickslip_ros.studies.cli import main
    p = Parameters.paper(law='III').replace(u=0.1, alpha=0.85, mu=6.0, sigma=12.0, D=0.015)
    run = simulate(p, 1000.0, dt=0.1, audit_energy=False)
    rng = np.random.default_rng(3)
    values = measured(run.samples, rng)
    s = run.samples
    s.xi2[:], s.xi2_dot[:], s.contact_force[:], s.eta_dot[:] = (
        values['x2'], values['x2_dot'], values['contact_force'], values['drive_velocity'])
    sticks = int(np.sum(np.diff((s.mode == 0).astype(int)) == 1))
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'rig.mcap')
        write_session(path, run, units='dimensionless')
        print(f'10 s, 1 kHz session: law III, mu 6, sigma 12, D 0.015, {s.tau.size} samples, '
              f'{sticks} stick phases, noise {NOISE}; load {_load()}', flush=True)
        t0 = time.perf_counter()
        code = main(['identify', path, '--out', os.path.join(folder, 'out'), '--workers',
                     str(workers)])
        wall = time.perf_counter() - t0
    print(f'stickslip identify, 10 s at 1 kHz, {workers} workers: {wall:.1f} s wall (exit '
          f'{code}; target <= 60 s); load {_load()}', flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--sets', type=int, default=40)
    parser.add_argument('--no-table', action='store_true', help='only the long session')
    args = parser.parse_args(argv)
    warm_up()
    print(f'load {_load()}')
    long_session(args.workers)
    if not args.no_table:
        from bench_identify_table import table
        table(args.sets, args.workers, {})
    print(f'load {_load()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""
Benchmark the exact core against scipy on the paper's permanent-disturbance study (section 7).

For each friction law: 2400 pi with u = 0.1, alpha = 0.85 (v = 2.4 pi, a = -0.001), output
every dtau = 0.05 on [0, 2400 pi], computed by

* the core, ``stickslip_ros.integrator.simulate`` (best of ``--repeat`` wall times);
* the independent scipy ``solve_ivp`` + events reference (test/oracles/scipy_reference.py)
  at rtol 1e-10, atol 1e-12 (``--method``, DOP853 by default: the fastest scipy method at
  this tolerance; RK45 is scipy's default and about 3x slower);

and prints the wall-time ratio, the stick-phase counts, and the largest switching-time error
of each against the exact solution recomputed at 40 digits (test/oracles/high_precision.py).
The exact chain always starts at tau = 0 and follows every phase; ``--hp-last N`` only limits
the reported maximum to the last N events (where the stick-slip is), it does not save time.
A switch that scipy missed stops its chain there (reported with the error up to it).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_core.py [--laws II IV] [--no-hp]

Prints figures only (no assertions).  Targets (issue 2): >= 100x faster than scipy, switching
times within 1e-10 of the exact values.  The full run takes about four minutes on two cores,
most of it in the 40-digit recomputation (law III has ~2000 events).
"""

import argparse
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), 'test'))

from oracles.high_precision import MissedSwitch, recompute  # noqa: E402
from oracles.scenarios import section7  # noqa: E402
from oracles.scipy_reference import simulate_reference  # noqa: E402
from stickslip_ros.integrator import simulate  # noqa: E402

DT = 0.05


def _hp_errors(params, events, last):
    """Return (max error, index, kind, events checked, missed-at tau or None)."""
    missed = None
    try:
        hp = recompute(params, events)
    except MissedSwitch as exc:
        hp = exc.partial
        missed = float(events[len(hp.taus)].tau)
    errors = hp.errors(events[:len(hp.taus)])
    first = max(0, len(events) - last) if last else 0
    window = [(err, i) for i, err in enumerate(errors) if i >= first]
    if not window:
        return math.nan, -1, '', 0, missed
    err, i = max(window)
    return err, i, events[i].kind, len(window), missed


def _first_difference(core_events, ref_events):
    for i, (a, b) in enumerate(zip(core_events, ref_events)):
        if a.kind != b.kind or abs(a.tau - b.tau) > 1e-3:
            return i
    if len(core_events) != len(ref_events):
        return min(len(core_events), len(ref_events))
    return None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--laws', nargs='+', default=['I', 'II', 'III', 'IV'])
    parser.add_argument('--repeat', type=int, default=3, help='core runs (best time kept)')
    parser.add_argument('--method', default='DOP853', help='solve_ivp method')
    parser.add_argument('--rtol', type=float, default=1e-10)
    parser.add_argument('--atol', type=float, default=1e-12)
    parser.add_argument('--hp-last', type=int, default=0,
                        help='report the exact-solution error over the last N events only')
    parser.add_argument('--no-hp', action='store_true', help='skip the 40-digit check')
    args = parser.parse_args(argv)

    print(f'section 7: tau in [0, 2400 pi], u = 0.1, alpha = 0.85, output every {DT}; '
          f'scipy {args.method} rtol={args.rtol:g} atol={args.atol:g}')
    rows = []
    for law in args.laws:
        scenario = section7(law)
        p, tau_end = scenario.params, scenario.tau_end
        simulate(p, 10.0, dt=DT)                      # warm-up (imports, caches)
        t_core = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            run = simulate(p, tau_end, dt=DT)
            t_core = min(t_core, time.perf_counter() - t0)
        t0 = time.perf_counter()
        ref = simulate_reference(p, tau_end, dt=DT, rtol=args.rtol, atol=args.atol,
                                 method=args.method)
        t_ref = time.perf_counter() - t0
        assert len(run.samples) == len(ref.tau)
        core_sticks = sum(1 for e in run.events if e.kind == 'stick')
        row = {'law': law, 'core_s': t_core, 'scipy_s': t_ref, 'ratio': t_ref / t_core,
               'core_sticks': core_sticks, 'scipy_sticks': ref.stick_count,
               'core_events': len(run.events), 'scipy_events': len(ref.events),
               'first_diff': _first_difference(run.events, ref.events),
               'samples': len(ref.tau), 'energy': run.energy.relative_residual}
        print(f'law {law:>3}: core {t_core:7.3f} s  scipy {t_ref:7.2f} s  '
              f'ratio {row["ratio"]:6.1f}x  sticks core {core_sticks} scipy {ref.stick_count}  '
              f'events {len(run.events)}/{len(ref.events)}  samples {len(ref.tau)}  '
              f'energy residual {row["energy"]:.1e}', flush=True)
        if row['first_diff'] is not None:
            i = row['first_diff']
            a = run.events[i] if i < len(run.events) else None
            b = ref.events[i] if i < len(ref.events) else None
            print(f'         sequences differ from event {i}: core '
                  f'{(a.tau, a.kind) if a else None} scipy {(b.tau, b.kind) if b else None}')
        if not args.no_hp:
            for name, events in (('core', run.events), ('scipy', ref.events)):
                t0 = time.perf_counter()
                err, i, kind, n, missed = _hp_errors(p, events, args.hp_last)
                row[f'{name}_err'] = err
                where = f'#{i} {kind} at tau={events[i].tau:.6f}' if i >= 0 else ''
                miss = f'; MISSED a switch before tau={missed:.6f}' if missed else ''
                print(f'         {name:>5} vs 40 digits: max |dtau| {err:.2e} over {n} '
                      f'events ({where}){miss}  [{time.perf_counter() - t0:.0f} s]',
                      flush=True)
                row[f'{name}_missed'] = missed
        rows.append(row)

    print()
    print('| law | core [s] | scipy [s] | ratio | sticks core / scipy | max err core | '
          'max err scipy |')
    print('|---|---|---|---|---|---|---|')
    for r in rows:
        ce = f'{r["core_err"]:.1e}' if 'core_err' in r else '-'
        se = f'{r["scipy_err"]:.1e}' if 'scipy_err' in r else '-'
        if r.get('scipy_missed'):
            se += f' (missed a switch at {r["scipy_missed"]:.2f})'
        print(f'| {r["law"]} | {r["core_s"]:.3f} | {r["scipy_s"]:.2f} | {r["ratio"]:.0f}x | '
              f'{r["core_sticks"]} / {r["scipy_sticks"]} | {ce} | {se} |')
    total_core = sum(r['core_s'] for r in rows)
    total_ref = sum(r['scipy_s'] for r in rows)
    print(f'\nall laws: core {total_core:.3f} s, scipy {total_ref:.2f} s, '
          f'ratio {total_ref / total_core:.1f}x (target >= 100x)')
    if not args.no_hp:
        worst = max(r['core_err'] for r in rows)
        print(f'core switching times: worst {worst:.2e} (target <= 1e-10)')


if __name__ == '__main__':
    main()

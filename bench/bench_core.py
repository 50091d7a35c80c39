#!/usr/bin/env python3
"""
Benchmark the exact core against scipy on the paper's permanent-disturbance study (section 7).

For each friction law: 2400 pi with u = 0.1, alpha = 0.85 (v = 2.4 pi, a = -0.001), output
every dtau = 0.05 on [0, 2400 pi], computed by

* the core, ``stickslip_ros.core.simulate`` (best of ``--repeat`` wall times), with
  its energy audit (the ratio reported) and without it (scipy integrates no energy);
* the independent scipy ``solve_ivp`` + events reference (test/oracles/scipy_reference.py)
  at rtol 1e-10, atol 1e-12, for each ``--methods`` entry the best of as many runs as the
  core's: DOP853 (the fastest scipy method at this tolerance, the stricter baseline) and RK45
  (``solve_ivp``'s default);

and prints the wall-time ratio, the stick-phase counts, and the largest switching-time error
of each against the exact solution recomputed at 40 digits (test/oracles/high_precision.py).
The exact chain always starts at tau = 0 and follows every phase; ``--hp-last N`` only limits
the reported maximum to the last N events (where the stick-slip is), it does not save time.
A switch that scipy missed stops its chain there (reported with the error up to it).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_core.py [--laws II IV] [--no-hp]
    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_core.py --work

``--work`` instead measures what a live rig pays per tick: 0.1-tau advances (a 1 kHz tick at
omega0 = 100 rad/s) of quiet sliding on parameter sets from the paper's to the stiffest, the
phases each costs (counted) against ``work_per_tau``'s prediction, and the time per phase, from
which a real-time limit on ``work_per_tau(params).phases`` follows.

After the study (skip with ``--no-extras``, or run only them with ``--extras-only``):

* the kernel's cold compile time and its warm start (``core.warm_up`` in a fresh
  interpreter with an empty numba cache, then again with it filled);
* the core in this process on its numpy path (``simulate(..., compiled=False)``, the
  reference the kernel is tested against) beside the kernel;
* a rig tick, ``advance(tau + 0.01)`` plus ``snapshot()`` on law III: p50 / p99 / max;
* disturbances at a tick boundary (kick, stop_mass, displace on a running law III rig): the
  cost of each, and a burst of 100 inputs at one tau;
* a sweep point of the section-8 map (``stickslip_ros.studies.sweep.evaluate_point``,
  integrators reused) against the scipy reference for the same point;
* the memory a 2400 pi run with dense output (every 0.05) holds: its samples and events,
  and the peak allocated while it runs (tracemalloc).

Prints figures only (no assertions).  Targets (issue 12): the study >= 250x DOP853 and
>= 600x RK45, switching times within 1e-10 of the exact values, stick counts 109 / 104 / 849
/ 99; a tick p99 <= 5 us; a sweep point >= 1000x scipy.  The full run takes about four
minutes on two cores, most of it in the 40-digit recomputation (law III has ~2000 events).
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), 'test'))

from oracles.high_precision import MissedSwitch, recompute  # noqa: E402
from oracles.scenarios import section7  # noqa: E402
from oracles.scipy_reference import simulate_reference  # noqa: E402
from stickslip_ros.core import (fastest_frequency, HybridIntegrator, Parameters,  # noqa: E402
                                simulate, work_per_tau)

try:
    from stickslip_ros.core.kernel import AVAILABLE as KERNEL  # noqa: E402
    from stickslip_ros.core.warmup import warm_up  # noqa: E402
except ImportError:     # a core without the kernel (a checkout before it)
    KERNEL, warm_up = False, None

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


WORK_CASES = [
    ('paper, law II', {}),
    ('mu = 1e-3, sigma = 1e3', {'mu': 1e-3, 'sigma': 1e3}),
    ('mu = 1e-4, sigma = 1e4', {'mu': 1e-4, 'sigma': 1e4}),
    ('mu = 1e-5, sigma = 1e5', {'mu': 1e-5, 'sigma': 1e5}),
    ('mu = 1e-6, sigma = 1e6', {'mu': 1e-6, 'sigma': 1e6}),
]


def work_table(repeat):
    """Print the cost of 0.1-tau advances of quiet sliding (no energy audit, as the rig)."""
    print('quiet sliding, advances of 0.1 tau without the energy audit (best of '
          f'{repeat} x 10 advances)')
    print('| case | fastest_frequency | phases / 0.1 tau (predicted) | ms / advance | '
          'us / phase |')
    print('|---|---|---|---|---|')
    for name, changes in WORK_CASES:
        p = Parameters.paper(law='II').replace(**changes)
        rig = HybridIntegrator(p, audit_energy=False, max_phases=None)
        rig.advance(0.1)                              # builds the mode systems
        best, phases = math.inf, 0
        for _ in range(repeat):
            before, t0 = rig.work.phases, time.perf_counter()
            for _ in range(10):
                rig.advance(rig.tau + 0.1)
            best = min(best, (time.perf_counter() - t0) / 10)
            phases = (rig.work.phases - before) / 10
        per_phase = best / phases * 1e6 if phases else math.nan
        print(f'| {name} | {fastest_frequency(p):.3g} | {phases:.3g} '
              f'({0.1 * work_per_tau(p).phases:.3g}) | {best * 1e3:.3f} | {per_phase:.0f} |',
              flush=True)


def _load():
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def _best(function, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_compile():
    """Cold compile time and warm start of the kernel, each in a fresh interpreter."""
    if warm_up is None:
        print('kernel: none in this core')
        return
    code = ('import time; t = time.perf_counter(); from stickslip_ros.core.kernel import '
            'warm_up, cache_location; w = warm_up(); print(time.perf_counter() - t, w, '
            'cache_location())')
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, OPENBLAS_NUM_THREADS='1')
        times = []
        for _ in range(2):
            out = subprocess.run([sys.executable, '-c', code], env=env, cwd=os.path.dirname(HERE),
                                 check=True, capture_output=True, text=True).stdout.split()
            times.append((float(out[0]), float(out[1])))
    (cold_all, cold), (warm_all, warm) = times
    print(f'kernel warm_up(): cold {cold:.1f} s (compiling, empty cache), warm {warm:.2f} s '
          f'(loaded from the disk cache); with the import {cold_all:.1f} s / {warm_all:.2f} s; '
          f'load {_load()}')


def bench_tick(ticks=100_000, dtau=0.01):
    """Time a rig tick on law III: advance by dtau, then snapshot (no energy audit, as the rig)."""
    rig = HybridIntegrator(Parameters.paper(law='III'), audit_energy=False)
    rig.advance(200.0)
    times = np.empty(ticks)
    clock = time.perf_counter
    for i in range(ticks):
        t0 = clock()
        rig.advance(rig.tau + dtau)
        rig.snapshot()
        times[i] = clock() - t0
    p50, p99, p999 = np.percentile(times, [50, 99, 99.9]) * 1e6
    print(f'rig tick (advance {dtau} tau + snapshot, law III, {ticks} ticks, '
          f'{"compiled" if rig.compiled else "numpy path"}): p50 {p50:.2f} us, p99 {p99:.2f} '
          f'us, p99.9 {p999:.1f} us, max {times.max() * 1e6:.0f} us; load {_load()}')


def bench_disturbances(count=2000):
    """Time a disturbance at a tick boundary on a running law III rig."""
    rig = HybridIntegrator(Parameters.paper(law='III'), audit_energy=False)
    rig.advance(300.0)
    inputs = {'kick': lambda: rig.kick(0.0, 1e-3), 'stop_mass': rig.stop_mass,
              'displace': lambda: rig.displace(0.0, 1e-4)}
    cells = []
    for name, apply in inputs.items():
        times = np.empty(count)
        for i in range(count):
            rig.advance(rig.tau + 0.01)
            t0 = time.perf_counter()
            apply()
            times[i] = time.perf_counter() - t0
        cells.append(f'{name} {np.median(times) * 1e6:.0f} us (p99 '
                     f'{np.percentile(times, 99) * 1e6:.0f})')
    burst = 100
    rig.advance(rig.tau + 0.01)
    t0 = time.perf_counter()
    for i in range(burst):
        rig.kick(0.0, 1e-4 * (-1) ** i)
    per_input = (time.perf_counter() - t0) / burst
    rig.advance(rig.tau + 0.01)
    # the rig's way: the kicks of one instant together, in groups of the controller's size
    group = 32
    t0 = time.perf_counter()
    for k in range(0, burst, group):
        rig.kick_all([(0.0, 1e-4 * (-1) ** i) for i in range(k, min(k + group, burst))])
    per_grouped = (time.perf_counter() - t0) / burst
    rig.advance(rig.tau + 0.01)
    print(f'disturbances at a tick boundary (law III, '
          f'{"compiled" if rig.compiled else "numpy path"}): {", ".join(cells)}; a burst of '
          f'{burst} kicks at one tau: {per_input * 1e6:.0f} us each, {1 / per_input:.0f} '
          f'inputs/s; together in groups of {group} (kick_all): {per_grouped * 1e6:.1f} us '
          f'each, {1 / per_grouped:.0f} inputs/s ({per_input / per_grouped:.1f}x); '
          f'load {_load()}')


def bench_sweep_point(repeat, rows=3, columns=8):
    """
    Section-8 sweep points: the core (as a sweep runs them) against the scipy reference.

    Points of one D* row share their parameter set (the sweep's integrators are kept per
    parameter set and reset per point); the first point of a row also builds its mode systems
    (reported apart).
    """
    from stickslip_ros.studies.scenarios import load_scenario
    from stickslip_ros.studies.sweep import evaluate_point, point_setup, RigCache
    from oracles.scipy_reference import RefDisturbance
    case = load_scenario('fig06_sudden_stop').cases[0]
    rng = np.random.default_rng(1)
    grid = [[{'eta0': e * math.pi, 'D_star': d} for e in rng.uniform(0.02, 0.28, columns)]
            for d in rng.uniform(-0.03, 0.01, rows)]
    cache = RigCache()
    first = _best(lambda: [evaluate_point(case, 'II', 0.05, row[0], RigCache())
                           for row in grid], 1) / rows
    for row in grid:
        evaluate_point(case, 'II', 0.05, row[0], cache)       # integrators built
    points = [point for row in grid for point in row]
    core = _best(lambda: [evaluate_point(case, 'II', 0.05, point, cache)
                          for point in points], repeat) / len(points)

    def reference():
        for point in points[::2]:
            setup = point_setup(case, 'II', point)
            ref = [RefDisturbance('stop', d.time(setup.params)) for d in setup.disturbances]
            simulate_reference(setup.params, setup.params.stop_time,
                               dt=setup.params.stop_time, disturbances=ref)
    scipy = _best(reference, repeat) / len(points[::2])
    print(f'sweep point (Fig. 6 map, law II, {len(points)} random points in {rows} D* rows; '
          f'best of {repeat} passes, the core and scipy alike): '
          f'core {core * 1e3:.3f} ms ({first * 1e3:.2f} ms for the first of a parameter set), '
          f'scipy DOP853 reference {scipy * 1e3:.0f} ms: {scipy / core:.0f}x; 200 x 200 on 2 '
          f'idle cores would take about {core * 40000 / 2:.0f} s; load {_load()}')


def bench_memory():
    """Measure what a 2400 pi run with dense output (every 0.05) holds, and its peak."""
    scenario = section7('III')
    tracemalloc.start()
    run = simulate(scenario.params, scenario.tau_end, dt=DT)
    held, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    samples = sum(a.nbytes for a in run.samples.as_dict().values())
    print(f'memory, section 7 law III ({len(run.samples)} samples, {len(run.events)} events): '
          f'the samples {samples / 2 ** 20:.1f} MiB, the run held {held / 2 ** 20:.1f} MiB, peak '
          f'{peak / 2 ** 20:.1f} MiB while it ran')


def numpy_path_table(laws, repeat):
    """Time the section-7 runs on the numpy path beside the kernel (this process)."""
    cells = []
    total_numpy = total_kernel = 0.0
    for law in laws:
        scenario = section7(law)
        t_numpy = _best(lambda: simulate(scenario.params, scenario.tau_end, dt=DT,
                                         compiled=False), repeat)
        t_kernel = _best(lambda: simulate(scenario.params, scenario.tau_end, dt=DT), repeat)
        total_numpy += t_numpy
        total_kernel += t_kernel
        cells.append(f'{law} {t_numpy:.3f} / {t_kernel:.3f} s')
    print(f'section 7, numpy path / kernel, this process: {", ".join(cells)}; all '
          f'{total_numpy:.3f} / {total_kernel:.3f} s ({total_numpy / total_kernel:.1f}x); load '
          f'{_load()}')


def extras(laws, repeat):
    """Print the figures after the study (see the module docstring)."""
    print()
    bench_compile()
    if KERNEL:
        numpy_path_table(laws, repeat)
    bench_tick()
    bench_disturbances()
    bench_sweep_point(repeat)
    bench_memory()
    print(f'load {_load()}')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--laws', nargs='+', default=['I', 'II', 'III', 'IV'])
    parser.add_argument('--repeat', type=int, default=3,
                        help='runs of the core and of scipy each (best time kept)')
    parser.add_argument('--methods', nargs='+', default=['DOP853', 'RK45'],
                        help='solve_ivp methods to compare against (each is a baseline)')
    parser.add_argument('--rtol', type=float, default=1e-10)
    parser.add_argument('--atol', type=float, default=1e-12)
    parser.add_argument('--hp-last', type=int, default=0,
                        help='report the exact-solution error over the last N events only')
    parser.add_argument('--no-hp', action='store_true', help='skip the 40-digit check')
    parser.add_argument('--work', action='store_true',
                        help='only the cost per tick of quiet sliding (phases, time per phase)')
    parser.add_argument('--no-extras', action='store_true',
                        help='the study only (no compile, tick, disturbance, sweep, memory)')
    parser.add_argument('--extras-only', action='store_true', help='only the figures after it')
    args = parser.parse_args(argv)
    if args.work:
        print(f'load {_load()}')
        work_table(args.repeat)
        print(f'load {_load()}')
        return
    if warm_up is not None:
        warm_up()
    print(f'load {_load()}; kernel {"compiled" if KERNEL else "absent: numpy path"}')
    if args.extras_only:
        extras(args.laws, args.repeat)
        return

    print(f'section 7: tau in [0, 2400 pi], u = 0.1, alpha = 0.85, output every {DT}; '
          f'scipy {", ".join(args.methods)} at rtol={args.rtol:g} atol={args.atol:g}; '
          f'wall times: best of {args.repeat} runs, the core and scipy alike')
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
        t_plain = math.inf      # the same run without the energy audit (scipy has none)
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            simulate(p, tau_end, dt=DT, audit_energy=False)
            t_plain = min(t_plain, time.perf_counter() - t0)
        core_sticks = sum(1 for e in run.events if e.kind == 'stick')
        row = {'law': law, 'core_s': t_core, 'plain_s': t_plain, 'core_sticks': core_sticks,
               'energy': run.energy.relative_residual, 'methods': {}}
        print(f'law {law:>3}: core {t_core:7.3f} s (without its energy audit {t_plain:.3f} s)  '
              f'sticks {core_sticks}  events '
              f'{len(run.events)}  samples {len(run.samples)}  energy residual '
              f'{row["energy"]:.1e}', flush=True)
        refs = []
        for method in args.methods:
            t_ref = math.inf        # best of as many runs as the core's
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                ref = simulate_reference(p, tau_end, dt=DT, rtol=args.rtol, atol=args.atol,
                                         method=method)
                t_ref = min(t_ref, time.perf_counter() - t0)
            assert len(run.samples) == len(ref.tau)
            row['methods'][method] = m = {'s': t_ref, 'ratio': t_ref / t_core,
                                          'sticks': ref.stick_count}
            refs.append((method, ref))
            print(f'         scipy {method:>6}: {t_ref:7.2f} s  ratio {m["ratio"]:6.1f}x  '
                  f'sticks {ref.stick_count}  events {len(ref.events)}', flush=True)
            i = _first_difference(run.events, ref.events)
            if i is not None:
                a = run.events[i] if i < len(run.events) else None
                b = ref.events[i] if i < len(ref.events) else None
                print(f'         sequences differ from event {i}: core '
                      f'{(a.tau, a.kind) if a else None} {method} '
                      f'{(b.tau, b.kind) if b else None}')
        if not args.no_hp:
            for name, events in [('core', run.events)] + [(m, r.events) for m, r in refs]:
                t0 = time.perf_counter()
                err, i, kind, n, missed = _hp_errors(p, events, args.hp_last)
                target = row if name == 'core' else row['methods'][name]
                target['err'], target['missed'] = err, missed
                where = f'#{i} {kind} at tau={events[i].tau:.6f}' if i >= 0 else ''
                miss = f'; MISSED a switch before tau={missed:.6f}' if missed else ''
                print(f'         {name:>6} vs 40 digits: max |dtau| {err:.2e} over {n} '
                      f'events ({where}){miss}  [{time.perf_counter() - t0:.0f} s]',
                      flush=True)
        rows.append(row)

    def err(entry):
        if 'err' not in entry:
            return '-'
        text = f'{entry["err"]:.1e}'
        if entry.get('missed'):
            text += f' (missed a switch at {entry["missed"]:.2f})'
        return text

    print()
    head = ''.join(f' {m} [s] | ratio | sticks | max err |' for m in args.methods)
    print(f'| law | core [s] | sticks | max err |{head}')
    print('|---' * (4 + 4 * len(args.methods)) + '|')
    for r in rows:
        cells = ''.join(f' {m["s"]:.2f} | {m["ratio"]:.0f}x | {m["sticks"]} | {err(m)} |'
                        for m in r['methods'].values())
        print(f'| {r["law"]} | {r["core_s"]:.3f} | {r["core_sticks"]} | {err(r)} |{cells}')
    total_core = sum(r['core_s'] for r in rows)
    total_plain = sum(r['plain_s'] for r in rows)
    print(f'\nall laws: core {total_core:.3f} s (without its energy audit {total_plain:.3f} s)')
    for method in args.methods:
        total_ref = sum(r['methods'][method]['s'] for r in rows)
        print(f'  vs scipy {method}: {total_ref:.2f} s, ratio {total_ref / total_core:.1f}x '
              f'(without the audit {total_ref / total_plain:.1f}x)')
    if not args.no_hp:
        worst = max(r['err'] for r in rows)
        print(f'core switching times: worst {worst:.2e} (target <= 1e-10)')
    print(f'load {_load()}')
    if not args.no_extras:
        extras(args.laws, args.repeat)


if __name__ == '__main__':
    main()

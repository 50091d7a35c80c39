"""
Parameter studies of section 8: stick-phase count and stick-slip onset over a grid.

One or two of D, D*, a, u, alpha and eta0' (the drive velocity of a sudden stop, section 6)
are varied around one law of one scenario case; every grid point is a full run of the exact
integrator (no samples, only events), classified as in ``stickslip_ros.studies.report``.

Conventions:

* ``a``: the time to the drive stop is kept (v = -a tau_s), as the paper does ("the initial
  driving velocity v depends on a and the arbitrarily chosen time of integration", Fig. 11:
  a = -0.01 with v = 3 pi), so windows and counting stay the same;
* ``D_star``: the law becomes custom with the law's rho;
* ``eta0``: replaces the case's disturbance by a stop of m at that mean drive velocity; a
  point where the drive never reaches it (eta0' > v) is invalid (NaN, blank in the maps).

Points run in parallel on processes (concurrent.futures) or, given a scheduler address, on a
Dask cluster (dask.distributed, an optional dependency: the workers need stickslip_ros).
"""

from dataclasses import dataclass
import math

import numpy as np

from stickslip_ros.core import Stop
from stickslip_ros.studies.report import classify
from stickslip_ros.studies.scenarios import evaluate

PARAMETERS = ('D', 'D_star', 'a', 'u', 'alpha', 'eta0')
OUTCOME_CODES = {'sliding': 0, 'stick_slip': 1}


_RANGES = {
    'a': (lambda x: x < 0.0, '< 0 (a decelerating drive, eq. 7)'),
    'D': (lambda x: x >= 0.0, '>= 0'),
    'u': (lambda x: x >= 0.0, '>= 0'),
    'alpha': (lambda x: x >= 0.0, '>= 0'),
    'eta0': (lambda x: x > 0.0, "> 0 (the mean drive velocity eta0' of the stop)"),
}


class SweepError(ValueError):
    """A sweep that cannot run: one-line message."""


def parse_values(text):
    """
    Grid values from text: 'x1,x2,...' and/or 'start:stop:num' (linspace, inclusive).

    Items may be expressions of pi ('0.05 pi:0.3 pi:26').
    """
    values = []
    for item in str(text).split(','):
        item = item.strip()
        if not item:
            continue
        parts = item.split(':')
        try:
            if len(parts) == 1:
                values.append(evaluate(parts[0]))
            elif len(parts) == 3:
                num = int(parts[2])
                if num < 1:
                    raise ValueError(f'need at least 1 point in {item!r}')
                values.extend(np.linspace(evaluate(parts[0]), evaluate(parts[1]), num))
            else:
                raise ValueError(f'{item!r} is neither a value nor start:stop:num')
        except ValueError as exc:
            raise SweepError(f'bad --values: {exc}') from None
    if not values:
        raise SweepError('bad --values: no values given')
    return np.array(values, dtype=float)


def point_setup(case, law, assignment):
    """(params, disturbances) of one grid point; SweepError/ValueError if impossible."""
    params = case.parameters(law)
    disturbances = case.disturbances()
    changes = {}
    for name, value in assignment.items():
        if name in ('D', 'u', 'alpha'):
            changes[name] = float(value)
        elif name == 'D_star':
            changes['D_star'] = float(value)
            changes['rho'] = params.rho
        elif name == 'a':
            if not value < 0.0:
                raise SweepError(f'a must be < 0 (a decelerating drive), got {value}')
            changes['a'] = float(value)
            changes['v'] = -float(value) * case.tau_stop
        elif name == 'eta0':
            disturbances = [Stop(drive_velocity=float(value))]
        else:
            raise SweepError(f'cannot sweep {name!r} (choose from {", ".join(PARAMETERS)})')
    params = params.replace(**changes).validate() if changes else params
    return params, disturbances


def evaluate_point(case, law, terminal_fraction, assignment):
    """Stick statistics of one grid point as a tuple, or None when the point is invalid."""
    from stickslip_ros.core import simulate
    try:
        params, disturbances = point_setup(case, law, assignment)
        for d in disturbances:
            tau_d = d.time(params)
            if not 0.0 <= tau_d <= case.tau_end:
                return None
    except ValueError:
        return None
    run = simulate(params, case.tau_end, dt=0.0, disturbances=disturbances,
                   perturbation=case.perturbation_for(law), audit_energy=False)
    s = classify(run.events, params, case.window[0], terminal_fraction)
    return (s.n_stick, s.n_cycles, s.n_terminal, s.tau_first, OUTCOME_CODES[s.outcome])


def _evaluate_chunk(case, law, terminal_fraction, names, chunk):
    return [(index, evaluate_point(case, law, terminal_fraction, dict(zip(names, values))))
            for index, values in chunk]


@dataclass
class SweepResult:
    """Grid of a sweep: arrays shaped like the grid (len(values[0]) [, len(values[1])])."""

    scenario: object
    case: object
    law: str
    names: tuple
    values: tuple
    n_stick: np.ndarray      # stick phases before the stop (in the window)
    n_cycles: np.ndarray     # stick-slip cycles (studies.classify)
    n_terminal: np.ndarray
    onset: np.ndarray        # tau of the first stick before the stop, minus tau_s (NaN: none)
    outcome: np.ndarray      # 1 stick_slip, 0 sliding, -1 invalid point

    def rows(self):
        """CSV rows: one per grid point."""
        out = []
        for index in np.ndindex(self.n_stick.shape):
            point = [float(self.values[k][i]) for k, i in enumerate(index)]
            code = int(self.outcome[index])
            out.append(point + [
                '' if code < 0 else int(self.n_stick[index]),
                '' if code < 0 else int(self.n_cycles[index]),
                '' if code < 0 else int(self.n_terminal[index]),
                '' if not math.isfinite(self.onset[index]) else float(self.onset[index]),
                {-1: 'invalid', 0: 'sliding', 1: 'stick_slip'}[code]])
        return out

    def header(self):
        """CSV column names."""
        return list(self.names) + ['n_stick', 'n_cycles', 'n_terminal', 'onset_tau',
                                   'outcome']

    def write_csv(self, path):
        """Write the grid as CSV."""
        import csv
        with open(path, 'w', newline='', encoding='utf-8') as f:
            w = csv.writer(f)
            w.writerow(self.header())
            w.writerows(self.rows())
        return path


def _chunks(items, size):
    return [items[i:i + size] for i in range(0, len(items), size)]


def run_sweep(scenario, law, names, values, case=None, workers=1, scheduler=None,
              progress=False, chunk_size=None):
    """Run a sweep; ``names``/``values``: one or two parameter names and their grids."""
    names = tuple(names)
    values = tuple(np.asarray(v, dtype=float) for v in values)
    if not 1 <= len(names) <= 2 or len(names) != len(values):
        raise SweepError('a sweep takes one or two parameters, each with values')
    if len(set(names)) != len(names):
        raise SweepError('the two sweep parameters must differ')
    for name, grid in zip(names, values):
        if name not in PARAMETERS:
            raise SweepError(f'cannot sweep {name!r} (choose from {", ".join(PARAMETERS)})')
        check, need = _RANGES.get(name, (None, None))
        if check is not None and not np.all(check(grid)):
            raise SweepError(f'{name} must be {need}, got {grid[~check(grid)][0]:g}')
    if law not in scenario.laws:
        raise SweepError(f'{scenario.name} has no law {law} (it has {", ".join(scenario.laws)})')
    if case is None:
        case = scenario.cases[0]
    elif isinstance(case, str):
        matches = [c for c in scenario.cases if c.key == case]
        if not matches:
            raise SweepError(f'{scenario.name} has no case {case!r} '
                             f'(it has {", ".join(c.key for c in scenario.cases) or "none"})')
        case = matches[0]
    shape = tuple(len(v) for v in values)
    points = [(index, tuple(float(values[k][i]) for k, i in enumerate(index)))
              for index in np.ndindex(shape)]
    workers = max(1, int(workers))
    size = chunk_size or max(1, min(25, math.ceil(len(points) / (8 * workers))))
    chunks = _chunks(points, size)
    args = (case, law, scenario.terminal_fraction, names)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(points), desc=f'sweep {" x ".join(names)}', unit='run')
    results = {}
    try:
        for chunk_result in _execute(args, chunks, workers, scheduler):
            for index, stats in chunk_result:
                results[index] = stats
            if bar is not None:
                bar.update(len(chunk_result))
    finally:
        if bar is not None:
            bar.close()
    n_stick = np.zeros(shape, dtype=int)
    n_cycles = np.zeros(shape, dtype=int)
    n_terminal = np.zeros(shape, dtype=int)
    onset = np.full(shape, np.nan)
    outcome = np.full(shape, -1, dtype=int)
    for index, stats in results.items():
        if stats is None:
            n_stick[index] = n_cycles[index] = n_terminal[index] = -1
            continue
        n_stick[index], n_cycles[index], n_terminal[index], onset[index], outcome[index] = stats
    n_stick_f = np.where(outcome < 0, np.nan, n_stick.astype(float))
    return SweepResult(scenario, case, law, names, values, n_stick_f, n_cycles, n_terminal,
                       onset, outcome)


def _execute(args, chunks, workers, scheduler):
    """Yield the results of the chunks as they complete (serial, processes or Dask)."""
    if scheduler:
        try:
            from dask.distributed import as_completed, Client
        except ImportError:
            raise SweepError('--scheduler needs dask.distributed, an optional dependency: '
                             "pip install 'dask[distributed]'") from None
        try:
            client = Client(scheduler, timeout='10s')
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f'cannot connect to the Dask scheduler {scheduler}: {exc}') from None
        try:
            futures = [client.submit(_evaluate_chunk, *args, chunk, pure=False)
                       for chunk in chunks]
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.close()
        return
    if workers == 1 or len(chunks) == 1:
        for chunk in chunks:
            yield _evaluate_chunk(*args, chunk)
        return
    from concurrent.futures import as_completed, ProcessPoolExecutor
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_evaluate_chunk, *args, chunk) for chunk in chunks]
        for future in as_completed(futures):
            yield future.result()

"""
Parameter studies of section 8: stick-phase count and stick-slip onset over a grid.

One or two of D, D*, a, u, alpha and eta0' (the drive velocity of a sudden stop, section 6)
are varied around one law of one scenario case; every grid point is a run of the exact
integrator up to the drive stop (no samples, only events), classified by
``stickslip_ros.studies.outcome.classify``.

Conventions:

* ``a``: the time to the drive stop is kept (v = -a tau_s), as the paper does ("the initial
  driving velocity v depends on a and the arbitrarily chosen time of integration", Fig. 11:
  a = -0.01 with v = 3 pi), so windows and counting stay the same;
* ``D_star``: the law becomes custom with the law's rho;
* ``eta0``: replaces the case's disturbance by a stop of m at that mean drive velocity.

The values a sweep takes lie in the parameter's range of the one table (``AXES``, from
``stickslip_ros.core.RANGES``); a grid outside it is refused before any point runs.  A point
that cannot run (eta0' above the initial drive velocity, a disturbance outside the
run) is ``invalid``, with the reason in the CSV and the summary.  The points run serially, on
local processes or on a Dask cluster (``stickslip_ros.studies.sweep_exec.run_sweep``); Ctrl-C keeps
the points that finished and marks the others ``not_run``.
"""

from collections import Counter
from dataclasses import dataclass, field
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from stickslip_ros.core import (HybridIntegrator, ParameterRange, Parameters, RANGES,
                                run_features, Stop)
from stickslip_ros.studies.expressions import evaluate
from stickslip_ros.studies.outcome import classify, stick_stats
from stickslip_ros.studies.scenarios import Case, Scenario

# The range of each parameter a sweep may vary: a model parameter's is the model's own (the
# one table, core RANGES, which the rig node declares too); eta0' is a mean drive velocity,
# within the range of the initial drive velocity v.
AXES = {name: RANGES[name] for name in ('D', 'D_star', 'a', 'u', 'alpha')}
AXES['eta0'] = ParameterRange(0.0, RANGES['v'].hi, "mean drive velocity eta0' of the stop")
PARAMETERS = tuple(AXES)
OUTCOMES = ('sliding', 'stick_slip', 'invalid', 'not_run')
NOT_RUN = 'interrupted before it ran'

# What a grid point's run needs beyond the range: a drive that decelerates (v = -a tau_s), a
# stop before the drive's own.
_STRICT = {
    'a': (lambda x: x < 0.0, '< 0 (a decelerating drive, eq. 7)'),
    'eta0': (lambda x: x > 0.0, "> 0 (the mean drive velocity eta0' of the stop)"),
}


class SweepError(ValueError):
    """A sweep that cannot run: one-line message."""


class InvalidPoint(ValueError):
    """A grid point that cannot run: the message is its reason, ``kind`` the same for all."""

    def __init__(self, message: str, kind: str = ''):
        super().__init__(message)
        self.kind = kind or message


def parse_values(text: str, option: str = '--values') -> np.ndarray:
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
                try:
                    num = int(parts[2])
                except ValueError:
                    raise ValueError(f'the number of points in {item!r} must be an integer '
                                     'of at least 1') from None
                if num < 1:
                    raise ValueError(f'need at least 1 point in {item!r}')
                values.extend(np.linspace(evaluate(parts[0]), evaluate(parts[1]), num))
            else:
                raise ValueError(f'{item!r} is neither a value nor start:stop:num')
        except ValueError as exc:
            raise SweepError(f'bad {option}: {exc}') from None
    if not values:
        raise SweepError(f'bad {option}: no values given')
    return np.array(values, dtype=float)


@dataclass(frozen=True)
class PointSetup:
    """What one grid point runs: its parameters and disturbances."""

    params: Parameters
    disturbances: tuple


@dataclass(frozen=True)
class PointStats:
    """Result of one grid point (the CSV row's values)."""

    outcome: str                 # one of OUTCOMES
    n_stick: int = 0
    n_cycles: int = 0
    n_terminal: int = 0
    onset: float = math.nan        # first natural stick minus tau_s
    cycle_onset: float = math.nan  # first stick-slip cycle minus tau_s
    reason: str = ''             # why a point is invalid or not run
    kind: str = ''               # the reason without the point's own values (the summary's)


_NOT_RUN = PointStats('not_run', reason=NOT_RUN)


def point_setup(case: Case, law: str, assignment: Dict[str, float]) -> PointSetup:
    """Return the parameters and disturbances of one grid point; InvalidPoint if impossible."""
    params = case.parameters(law)
    disturbances = tuple(case.disturbances())
    changes = {}
    for name, value in assignment.items():
        value = float(value)
        if name in ('D', 'u', 'alpha'):
            changes[name] = value
        elif name == 'D_star':
            changes.update(D_star=value, rho=params.rho)
        elif name == 'a':
            if not value < 0.0:
                raise InvalidPoint(f'a = {value:g} is not a deceleration (a < 0)',
                                   'a is not a deceleration (a < 0)')
            changes.update(a=value, v=-value * case.tau_stop)
        elif name == 'eta0':
            disturbances = (Stop(drive_velocity=value),)
        else:
            raise SweepError(f'cannot sweep {name!r} (choose from {", ".join(PARAMETERS)})')
    if changes:
        try:
            params = params.replace(**changes).validate()
        except ValueError as exc:
            raise InvalidPoint(str(exc)) from None
    for d in disturbances:
        try:
            tau_d = d.time(params)
        except ValueError as exc:
            raise InvalidPoint(str(exc)) from None
        if isinstance(d, Stop) and d.drive_velocity is not None and tau_d < 0.0:
            v = f'the initial drive velocity v = {params.v / math.pi:.4g} pi'
            raise InvalidPoint(f"eta0' = {d.drive_velocity / math.pi:.4g} pi is above {v}: the "
                               'drive never passes it', f"eta0' above {v}: the drive never "
                               'passes it')
        if not 0.0 <= tau_d <= params.stop_time:
            raise InvalidPoint(f'the disturbance at tau = {tau_d:.4g} lies outside the run '
                               f'[0, {params.stop_time:.4g}]',
                               'the disturbance lies outside the run (before 0 or after the '
                               'stop)')
    return PointSetup(params, disturbances)


class RigCache:
    """Integrators kept per parameter set: a new point resets one instead of building one."""

    def __init__(self, size: int = 8):
        self._rigs = {}
        self._size = size

    def rig(self, params: Parameters, perturbation) -> HybridIntegrator:
        """Return an integrator of ``params`` at tau = 0 in the trivial solution."""
        key = (params, perturbation)
        rig = self._rigs.get(key)
        if rig is None:
            if len(self._rigs) >= self._size:
                self._rigs.pop(next(iter(self._rigs)))
            rig = self._rigs[key] = HybridIntegrator(params, perturbation=perturbation,
                                                     audit_energy=False)
        else:
            rig.reset()
        return rig


def evaluate_point(case: Case, law: str, terminal_fraction: float,
                   assignment: Dict[str, float], cache: Optional[RigCache] = None) -> PointStats:
    """
    Run and classify one grid point, on the features-only path (``core.run_features``).

    Where the run up to the first disturbance is the trivial solution (no harmonic, no
    perturbation), it starts there (``skip_quiet``): the same switching points after it.

    The run ends at the drive stop: the counting (outcome rule) ends there too.
    """
    try:
        setup = point_setup(case, law, assignment)
    except InvalidPoint as exc:
        return PointStats('invalid', reason=str(exc), kind=exc.kind)
    p = setup.params
    rig = (cache or RigCache(1)).rig(p, case.perturbation_for(law))
    last = max((d.time(p) for d in setup.disturbances), default=0.0)
    features = run_features(p, max(last, p.stop_time), disturbances=setup.disturbances,
                            rig=rig, reset=False, skip_quiet=True)
    s = stick_stats(features, p, case.window[0], terminal_fraction)
    return PointStats(s.outcome, s.n_stick, s.n_cycles, s.n_terminal, s.tau_first,
                      s.cycle_onset)


def evaluate_point_events(case: Case, law: str, terminal_fraction: float,
                          assignment: Dict[str, float],
                          cache: Optional[RigCache] = None) -> PointStats:
    """``evaluate_point`` through ``Event`` objects and ``outcome.classify`` (its reference)."""
    try:
        setup = point_setup(case, law, assignment)
    except InvalidPoint as exc:
        return PointStats('invalid', reason=str(exc), kind=exc.kind)
    rig = (cache or RigCache(1)).rig(setup.params, case.perturbation_for(law))
    events = []
    for d in sorted(setup.disturbances, key=lambda d: d.time(setup.params)):
        events += rig.advance(d.time(setup.params))
        events += d.apply(rig)
    events += rig.advance(max(rig.tau, setup.params.stop_time))
    s = classify(events, setup.params, case.window[0], terminal_fraction)
    return PointStats(s.outcome, s.n_stick, s.n_cycles, s.n_terminal, s.tau_first,
                      s.cycle_onset)


@dataclass(frozen=True)
class SweepTask:
    """What every worker needs to evaluate points: pickled once per worker or cluster."""

    case: Case
    law: str
    terminal_fraction: float
    names: Tuple[str, ...]

    def evaluate(self, values: Sequence[float], cache: Optional[RigCache] = None) -> PointStats:
        """Run and classify the point of these values (one per name); a subclass may wrap it."""
        return evaluate_point(self.case, self.law, self.terminal_fraction,
                              dict(zip(self.names, values)), cache)


class _Column:
    """A field of PointStats over the grid, as a float array (NaN where no run gave one)."""

    def __init__(self, doc: str):
        self.__doc__ = doc

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, result, owner=None):
        if result is None:
            return self
        return result._array(self.name)


@dataclass
class SweepResult:
    """Grid of a sweep: ``points[index]`` for every index of the grid's shape."""

    scenario: Scenario
    case: Case
    law: str
    names: Tuple[str, ...]
    values: Tuple[np.ndarray, ...]
    points: Dict[tuple, PointStats] = field(default_factory=dict)
    interrupted: bool = False

    @property
    def shape(self) -> tuple:
        """Return the grid's shape: one axis per swept parameter."""
        return tuple(len(v) for v in self.values)

    def point(self, index: tuple) -> PointStats:
        """Return the result at ``index`` (not_run when it never ran)."""
        return self.points.get(index, _NOT_RUN)

    def _array(self, name: str) -> np.ndarray:
        out = np.full(self.shape, np.nan)
        for index in np.ndindex(self.shape):
            p = self.point(index)
            if p.outcome in ('sliding', 'stick_slip'):
                out[index] = getattr(p, name)
        return out

    n_stick = _Column('Stick phases before the stop (NaN where a point has no result).')
    n_cycles = _Column('Stick-slip cycles before the stop (NaN where a point has no result).')
    onset = _Column('First natural stick minus tau_s (NaN where there is none).')
    cycle_onset = _Column('First stick-slip cycle minus tau_s (NaN where there is none).')

    @property
    def outcome(self) -> np.ndarray:
        """Outcome names, shaped like the grid."""
        out = np.empty(self.shape, dtype=object)
        for index in np.ndindex(self.shape):
            out[index] = self.point(index).outcome
        return out

    def counts(self) -> Counter:
        """Return how many points have each outcome."""
        return Counter(self.point(i).outcome for i in np.ndindex(self.shape))

    def reasons(self) -> Counter:
        """Return how many points are invalid for each kind of reason."""
        return Counter(self.point(i).kind for i in np.ndindex(self.shape)
                       if self.point(i).outcome == 'invalid')

    def header(self) -> List[str]:
        """CSV column names."""
        return list(self.names) + ['n_stick', 'n_cycles', 'n_terminal', 'onset_tau',
                                   'cycle_onset_tau', 'outcome', 'reason']

    def rows(self) -> List[list]:
        """CSV rows: one per grid point."""
        def number(x):
            return '' if not math.isfinite(x) else float(x)
        out = []
        for index in np.ndindex(self.shape):
            p = self.point(index)
            ran = p.outcome in ('sliding', 'stick_slip')
            out.append([float(self.values[k][i]) for k, i in enumerate(index)] + [
                p.n_stick if ran else '', p.n_cycles if ran else '',
                p.n_terminal if ran else '', number(p.onset), number(p.cycle_onset),
                p.outcome, p.reason])
        return out

    def write_csv(self, path: str) -> str:
        """Write the grid as CSV; return the path."""
        import csv
        with open(path, 'w', newline='', encoding='utf-8') as f:
            w = csv.writer(f)
            w.writerow(self.header())
            w.writerows(self.rows())
        return path


def caveats(result: 'SweepResult') -> List[str]:
    """Return what a reader of the sweep's map must know to read it right."""
    notes = []
    kick = result.case.perturbation_for(result.law)
    if kick is not None and not result.case.disturbances() and 'eta0' not in result.names:
        notes.append(f'Undisturbed but for the seeded kick of size {kick.size:g}: where the '
                     'outcome flips depends on the size of that kick; it is not the stability '
                     'boundary (drawn where D or D* is varied, from the eigenvalues).')
    return notes


def stability_line(result: 'SweepResult') -> Optional[Tuple[np.ndarray, Optional[np.ndarray]]]:
    """
    Return the stability boundary on the sweep's axes, (x, y), or None where there is none.

    A sweep of D alone: x holds the critical damping of the base's D*, y is None.  A sweep of
    D and D*: the curve D_crit(D*), x along the first swept name and y along the second.
    """
    from stickslip_ros.core import critical_damping
    p = result.case.parameters(result.law)
    if result.names == ('D',):
        d = critical_damping(p.D_star, p)
        return (np.array([d]), None) if d > 0.0 else None
    if set(result.names) == {'D', 'D_star'}:
        k = result.names.index('D_star')
        d_star = np.linspace(min(result.values[k]), max(result.values[k]), 60)
        d = np.array([critical_damping(x, p, D_max=0.4) for x in d_star])
        if not np.any(d > 0.0):
            return None
        return (d_star, d) if k == 0 else (d, d_star)
    return None


def check_grid(names: Sequence[str], values: Sequence[np.ndarray]) -> None:
    """Raise SweepError unless names and values make a 1-D or 2-D grid of allowed values."""
    if not 1 <= len(names) <= 2 or len(names) != len(values):
        raise SweepError('a sweep takes one or two parameters, each with values')
    if len(set(names)) != len(names):
        raise SweepError('the two sweep parameters must differ')
    for name, grid in zip(names, values):
        if name not in PARAMETERS:
            raise SweepError(f'cannot sweep {name!r} (choose from {", ".join(PARAMETERS)})')
        if not np.all(np.isfinite(grid)):
            raise SweepError(f'{name}: every value must be finite')
        check, need = _STRICT.get(name, (None, None))
        if check is not None and not np.all(check(grid)):
            raise SweepError(f'{name} must be {need}, got {grid[~check(grid)][0]:g}')
        r = AXES[name]
        outside = grid[(grid < r.lo) | (grid > r.hi)]
        if outside.size:
            raise SweepError(f'{name} ({r.meaning}) must lie in [{r.lo:g}, {r.hi:g}], got '
                             f'{outside[0]:g}')


def select_case(scenario: Scenario, case=None) -> Case:
    """Return the scenario's case by key (default: its first paper case)."""
    if case is None:
        return scenario.paper_cases[0] if scenario.paper_cases else scenario.cases[0]
    if isinstance(case, Case):
        return case
    matches = [c for c in scenario.cases if c.key == case]
    if not matches:
        raise SweepError(f'{scenario.name} has no case {case!r} '
                         f'(it has {", ".join(c.key for c in scenario.cases) or "none"})')
    return matches[0]


def grid_points(names: Sequence[str], values: Sequence[np.ndarray]) -> List[tuple]:
    """
    Return the grid's (index, values) pairs, ordered for the integrator cache.

    Points that share their parameters (they differ only in eta0') come one after another,
    so that a worker resets one integrator for them instead of building one per point.
    """
    shape = tuple(len(v) for v in values)
    order = [k for k, n in enumerate(names) if n != 'eta0'] + \
        [k for k, n in enumerate(names) if n == 'eta0']
    indices = sorted(np.ndindex(shape), key=lambda index: tuple(index[k] for k in order))
    return [(index, tuple(float(values[k][i]) for k, i in enumerate(index)))
            for index in indices]


__all__ = ['AXES', 'caveats', 'check_grid', 'evaluate_point', 'evaluate_point_events',
           'grid_points', 'InvalidPoint', 'OUTCOMES', 'PARAMETERS', 'parse_values', 'point_setup',
           'PointSetup', 'PointStats', 'RigCache', 'select_case', 'stability_line', 'SweepError',
           'SweepResult', 'SweepTask']

"""
The paper's studies: run a scenario over its laws, count stick phases, classify, report.

Counting (sections 5-8).  Stick phases are counted in the plotted window, from its start up
to the drive stop tau_s = -v/a (eq. 7); a stick that begins at tau_s itself (the mass comes
to rest with the drive, Fig. 5's jump from active to passive) is not "before the stop".

Outcome rule.  The paper sorts every disturbed motion into two classes (section 6): "transient
damped vibrations tending to the smooth trivial motion" (permanent sliding) or "a permanent
stick-slip motion".  A run is ``stick_slip`` when at least one stick-slip cycle happens
before the drive stops, where a cycle is a stick phase that

1. is entered by the motion itself, through eq. (5) (xi2' reaches 0 while sliding).  The
   first stick of a sudden disturbance (Fig. 6: xi2' := 0 at eta0') is *forced*: it is the
   disturbance, not a response to it, and it always ends in slip because the drive goes on.
   Counting it would make every disturbed law stick-slip, against section 6;
2. ends in slip (breakaway, eq. 6) before the drive stops; and
3. begins while the mean drive velocity is at least ``terminal_fraction`` (5 %) of its value at
   the window start, i.e. of the velocity scale of the paper's plots.  Any residual damped
   vibration meets the vanishing drive velocity in the last moments before the stop and
   gives a few *terminal* sticks whose velocity excursions (at most that drive velocity) are
   invisible at the paper's scale; the paper calls such motions permanent sliding (Fig. 6,
   laws I and IV).  Terminal sticks are counted and reported, but are not stick-slip.

Everything else is ``sliding``.  The report states the raw counts next to the outcome, so a
reader can apply another rule.
"""

from dataclasses import dataclass, field
import json
import math

import numpy as np

from stickslip_ros.core import MODE_NAMES, SAMPLE_FIELDS, simulate, STICK
from stickslip_ros.rig.events import json_safe

# Rules of the report, quoted in report.md.
RULES = (
    "A stick phase counts as stick-slip when (1) it is entered by eq. (5) (xi2' reaches 0 "
    "while sliding), not forced by the disturbance itself (xi2' := 0 of section 6); (2) it "
    'ends in breakaway (eq. 6) before the drive stops; (3) it begins while the mean drive '
    'velocity is at least {terminal:.0%} of its value at the window start (the velocity scale '
    'of the plot); later sticks are terminal: a residual damped vibration meeting the vanishing '
    "drive velocity, invisible at the paper's scale. Outcome stick_slip if there is at least "
    'one such phase, else sliding.')


def mean_drive_velocity(params, tau):
    """Mean drive velocity at tau: v ramped at |a| towards the setpoint (eq. 7, u = 0)."""
    if params.a == 0.0:
        return params.v
    if params.v >= params.setpoint:
        return max(params.setpoint, params.v - abs(params.a) * tau)
    return min(params.setpoint, params.v + abs(params.a) * tau)


@dataclass(frozen=True)
class StickStats:
    """Stick phases of one run in [window start, drive stop) and its outcome."""

    n_stick: int            # stick phases entered (all causes)
    n_forced: int           # ... begun by the disturbance itself (xi2' := 0)
    n_cycles: int           # ... stick-slip cycles (rule of the module docstring)
    n_terminal: int         # ... natural ones begun in the terminal zone
    tau_first: float        # first natural stick minus tau_stop (nan if none): onset
    onset_velocity: float   # mean drive velocity at that stick (nan if none)
    n_inadmissible: int     # passive force reached +1 in forward_only mode (section 3)
    outcome: str            # 'sliding' | 'stick_slip'

    def as_dict(self):
        """Plain dict (JSON-friendly: nan becomes None)."""
        out = dict(self.__dict__)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out


def classify(events, params, window_start, terminal_fraction):
    """Count the stick phases of a run's events and classify the outcome (module docstring)."""
    tau_stop = params.stop_time
    eps = 1e-9 * max(1.0, abs(tau_stop)) if math.isfinite(tau_stop) else 0.0
    v_ref = abs(mean_drive_velocity(params, window_start))
    threshold = terminal_fraction * v_ref
    n_stick = n_forced = n_cycles = n_terminal = n_inadmissible = 0
    tau_first = onset = math.nan
    open_stick = None          # (natural, terminal) of the stick phase in progress
    for e in events:
        before_stop = e.tau < tau_stop - eps
        if e.kind == 'inadmissible_stick' and window_start <= e.tau and before_stop:
            n_inadmissible += 1
        if e.mode_after == STICK and e.mode_before != STICK:
            open_stick = None
            if not (window_start <= e.tau and before_stop):
                continue
            natural = e.info.get('cause') == 'zero_velocity'
            n_stick += 1
            if not natural:
                n_forced += 1
                open_stick = (False, False)
                continue
            w = abs(mean_drive_velocity(params, e.tau))
            terminal = w < threshold
            n_terminal += terminal
            if math.isnan(tau_first):
                tau_first, onset = e.tau - tau_stop, w
            open_stick = (True, terminal)
        elif e.mode_before == STICK and e.mode_after != STICK:
            if open_stick is not None and before_stop and open_stick == (True, False):
                n_cycles += 1
            open_stick = None
    return StickStats(n_stick=n_stick, n_forced=n_forced, n_cycles=n_cycles,
                      n_terminal=n_terminal, tau_first=tau_first, onset_velocity=onset,
                      n_inadmissible=n_inadmissible,
                      outcome='stick_slip' if n_cycles else 'sliding')


@dataclass
class LawRun:
    """One law of one case of a scenario, simulated."""

    scenario: object
    case: object
    law: str
    run: object                  # stickslip_ros.core.integrator.Run
    stats: StickStats
    expected: str = None         # the paper's outcome, if the scenario states one

    @property
    def params(self):
        """Parameters of the run."""
        return self.run.params

    @property
    def agrees(self):
        """Whether the outcome is the paper's (None when the paper states none)."""
        if self.expected is None:
            return None
        return self.stats.outcome == self.expected

    @property
    def label(self):
        """Panel label: law (and case) as the paper names them."""
        p = self.params
        name = f'law {self.law}' if self.law != 'custom' else \
            f'law custom (rho={p.rho:g}, D*={p.D_star:+g})'
        if self.case.key:
            return f'({self.case.key}) {self.case.title}, {name}'
        return name

    @property
    def stem(self):
        """File name stem: scenario[_case]_law."""
        parts = [self.scenario.name] + ([self.case.key] if self.case.key else []) + [self.law]
        return '_'.join(parts)

    def trajectory(self, window=True):
        """
        Return the samples merged with the exact event states (by tau), as arrays.

        The events put the switching points (xi2' exactly 0, force jumps) into the curves.
        """
        s = self.run.samples
        cols = {name: [getattr(s, name)] for name in SAMPLE_FIELDS}
        keys = [np.ones(len(s))]
        snaps = [e.snapshot for e in self.run.events]
        if snaps:
            for name in SAMPLE_FIELDS:
                cols[name].append(np.array([getattr(x, name) for x in snaps],
                                           dtype=getattr(s, name).dtype))
            keys.append(np.zeros(len(snaps)))
        merged = {name: np.concatenate(parts) for name, parts in cols.items()}
        # events before samples at equal tau (a sample shows the state after an event)
        order = np.lexsort((np.concatenate(keys), merged['tau']))
        merged = {name: values[order] for name, values in merged.items()}
        if window:
            lo, hi = self.case.window
            keep = (merged['tau'] >= lo) & (merged['tau'] <= hi)
            merged = {name: values[keep] for name, values in merged.items()}
        return merged

    def events_json(self):
        """Return the events as JSON lines (Event.as_dict())."""
        return [json.dumps(json_safe(e.as_dict()), allow_nan=False) for e in self.run.events]


@dataclass
class GroupCheck:
    """Section 7: "the number of stick phases are approximately the same in all cases"."""

    case: str
    counts: dict
    tolerance: float

    @property
    def mean(self):
        """Mean count over the laws."""
        return float(np.mean(list(self.counts.values())))

    @property
    def worst(self):
        """Largest relative deviation from the mean."""
        m = self.mean
        return max(abs(n - m) for n in self.counts.values()) / m if m else math.inf

    @property
    def agrees(self):
        """Whether every law's count lies within the tolerance of the mean."""
        return self.mean > 0 and self.worst <= self.tolerance


@dataclass
class ScenarioResult:
    """All runs of one scenario."""

    scenario: object
    runs: list = field(default_factory=list)

    @property
    def group_checks(self):
        """Same-count checks of the cases (when the scenario asks for one)."""
        tol = self.scenario.same_count_tolerance
        if tol is None:
            return []
        out = []
        for case in self.scenario.cases:
            counts = {r.law: r.stats.n_stick for r in self.runs if r.case is case}
            if len(counts) > 1:
                out.append(GroupCheck(case.key, counts, tol))
        return out


def simulate_law(case, law, samples=True, audit_energy=True, dt=None):
    """Simulate one law of a case: stickslip_ros.core.integrator.Run."""
    params = case.parameters(law)
    step = (dt or case.dt) if samples else 0.0
    return simulate(params, case.tau_end, dt=step, t_out_start=case.output_start,
                    disturbances=case.disturbances(), perturbation=case.perturbation_for(law),
                    audit_energy=audit_energy)


def run_scenario(scenario, laws=None, dt=None, samples=True, audit_energy=True, progress=None):
    """
    Run every case and law of a scenario (``laws`` restricts them); ScenarioResult.

    ``progress``: a callable taking a label, called after each run (for a progress bar).
    """
    laws = tuple(laws) if laws else scenario.laws
    unknown = [law for law in laws if law not in scenario.laws]
    if unknown:
        raise ValueError(f'{scenario.name} has no law {", ".join(unknown)} '
                         f'(it has {", ".join(scenario.laws)})')
    result = ScenarioResult(scenario)
    for case in scenario.cases:
        for law in laws:
            run = simulate_law(case, law, samples=samples, audit_energy=audit_energy, dt=dt)
            stats = classify(run.events, run.params, case.window[0],
                             scenario.terminal_fraction)
            result.runs.append(LawRun(scenario, case, law, run, stats,
                                      expected=case.expect.get(law)))
            if progress is not None:
                progress(f'{scenario.name} {case.key + " " if case.key else ""}{law}')
    return result


# ----------------------------------------------------------------------------------- report

def _fmt_tau(value):
    if value is None or not math.isfinite(value):
        return '-'
    return f'{value:.1f} ({value / math.pi:.1f} pi)'


def explain(r):
    """Why a run came out as it did, in a few words (for the report's note column)."""
    s = r.stats
    parts = []
    if s.n_forced:
        parts.append(f'{s.n_forced} forced stick (the disturbance)')
    if s.n_terminal:
        parts.append(f'{s.n_terminal} terminal stick(s) (onset at drive velocity '
                     f'{s.onset_velocity:.3g} < {r.scenario.terminal_fraction:.0%} of plot '
                     'scale)' if s.n_cycles == 0 else f'{s.n_terminal} terminal stick(s)')
    if s.n_inadmissible:
        parts.append(f'{s.n_inadmissible} inadmissible stick(s): passive force reached +1')
    pert = r.case.perturbation_for(r.law)
    if pert is not None:
        parts.append(f'seeded perturbation {pert.size:g} (seed {pert.seed})')
    if r.agrees is False:
        if r.expected == 'sliding':
            parts.append(f'DISAGREES: {s.n_cycles} stick-slip cycle(s) from '
                         f'{_fmt_tau(s.tau_first)} before the stop where the paper sees '
                         'permanent sliding')
        else:
            parts.append('DISAGREES: no stick-slip cycle before the stop where the paper sees '
                         'stick-slip')
    return '; '.join(parts)


def report_rows(results):
    """Table rows (dicts) of several ScenarioResults."""
    rows = []
    for res in results:
        for r in res.runs:
            s = r.stats
            rows.append({
                'figure': res.scenario.figure, 'scenario': res.scenario.name,
                'case': r.case.key, 'law': r.law if r.law != 'custom' else
                f'custom (rho={r.params.rho:g}, D*={r.params.D_star:+g})',
                'stick_phases': s.n_stick, 'cycles': s.n_cycles,
                'tau_first': s.tau_first, 'paper': r.expected, 'ours': s.outcome,
                'agree': r.agrees, 'note': explain(r)})
    return rows


def report_markdown(results, images=(), title='Paper studies: stick-slip of decelerative sliding',
                    extra='', summary=''):
    """Return the report: agreement table, same-count checks, rules and notes, images."""
    lines = [f'# {title}', '']
    rows = report_rows(results)
    n_agree = sum(1 for r in rows if r['agree'] is True)
    n_judged = sum(1 for r in rows if r['agree'] is not None)
    checks = [(res, c) for res in results for c in res.group_checks]
    lines += [f'Agreement with the paper: **{n_agree} of {n_judged}** outcomes'
              + (f', {sum(c.agrees for _, c in checks)} of {len(checks)} same-count checks'
                 if checks else '') + '.' + (f' {summary}' if summary else ''), '']
    lines += ['| Fig. | case | law | stick phases before the stop | stick-slip cycles | '
              'first stick - stop (tau) | paper | ours | agree | note |',
              '|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        agree = {True: 'yes', False: '**no**', None: 'n/a'}[r['agree']]
        lines.append(f"| {r['figure']} | {r['case'] or '-'} | {r['law']} | {r['stick_phases']} "
                     f"| {r['cycles']} | {_fmt_tau(r['tau_first'])} | {r['paper'] or '-'} | "
                     f"{r['ours']} | {agree} | {r['note'] or ''} |")
    if checks:
        lines += ['', '## Same number of stick phases under permanent disturbances (section 7)',
                  '', '| Fig. | case | counts | mean | largest deviation | tolerance | agree |',
                  '|---|---|---|---|---|---|---|']
        for res, c in checks:
            counts = ', '.join(f'{k}: {v}' for k, v in c.counts.items())
            lines.append(f'| {res.scenario.figure} | {c.case or "-"} | {counts} | {c.mean:.1f} '
                         f'| {c.worst:.0%} | {c.tolerance:.0%} | '
                         f'{"yes" if c.agrees else "**no**"} |')
    terminal = sorted({res.scenario.terminal_fraction for res in results}) or [0.05]
    lines += ['', '## Rules', '', '- ' + RULES.format(terminal=terminal[0]),
              '- Stick phases are counted from the window start (the last 300 pi before the '
              'drive stop) up to the stop; a stick that begins at the stop itself is not '
              'before it. "first stick - stop" is the first stick entered by eq. (5).', '']
    lines += ['## Scenarios', '']
    for res in results:
        sc = res.scenario
        lines.append(f'- **Fig. {sc.figure}** `{sc.name}`: {sc.title}.'
                     + (f' Paper: "{sc.paper_statement}"' if sc.paper_statement else '')
                     + (f' Note: {sc.note}' if sc.note else ''))
        for case in sc.cases:
            if case.note:
                lines.append(f'  - ({case.key}) {case.note}')
    if extra:
        lines += ['', extra]
    if images:
        lines += ['', '## Figures', '']
        for path in images:
            lines.append(f'![{path}]({path})')
    return '\n'.join(lines) + '\n'


__all__ = ['GroupCheck', 'LawRun', 'MODE_NAMES', 'RULES', 'ScenarioResult', 'StickStats',
           'classify', 'explain', 'mean_drive_velocity', 'report_markdown', 'report_rows',
           'run_scenario', 'simulate_law']

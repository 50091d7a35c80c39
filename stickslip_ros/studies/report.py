"""
The report of ``stickslip figures``: report.md and its CSV tables.

Table 1 holds every statement of sections 4-8 with a number or a trend
(``stickslip_ros.studies.claims``), table 2 the outcome of every figure's run against the
paper's; the agreement count covers both.  The rows of table 2 are :class:`OutcomeRow` records,
small enough to come back from the worker processes that run and draw the figures.
"""

import csv
from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence

from stickslip_ros.studies.claims import Claim, tally
from stickslip_ros.studies.evidence import TREND_LAW
from stickslip_ros.studies.outcome import plural, RULES, StickStats
from stickslip_ros.studies.runs import GroupCheck, law_label, LawRun, ScenarioResult
from stickslip_ros.studies.scenarios import Scenario

TITLE = 'Paper studies: stick-slip of decelerative sliding'


@dataclass(frozen=True)
class OutcomeRow:
    """One law of one case: its stick counts, our outcome and the paper's."""

    figure: str
    scenario: str
    case: str
    case_label: str
    reference: bool
    law: str
    law_label: str
    stats: StickStats
    expected: Optional[str]
    note: str

    @property
    def agrees(self) -> Optional[bool]:
        """Whether the outcome is the paper's (None when the paper states none)."""
        return None if self.expected is None else self.stats.outcome == self.expected


def _fmt_tau(value: float) -> str:
    if value is None or not math.isfinite(value):
        return '-'
    return f'{value:.1f} ({value / math.pi:.1f} pi)'


def explain(r: LawRun) -> str:
    """Why a run came out as it did, in a few words (for the report's note column)."""
    s = r.stats
    parts = []
    if s.n_forced:
        parts.append(f'{plural(s.n_forced, "forced stick")} (the disturbance)')
    if s.n_terminal:
        terminal = plural(s.n_terminal, 'terminal stick')
        parts.append(terminal if s.n_cycles else
                     f'{terminal} (onset at drive velocity {s.onset_velocity:.3g} < '
                     f'{r.scenario.terminal_fraction:.0%} of plot scale)')
    if s.n_inadmissible:
        parts.append(f'{plural(s.n_inadmissible, "inadmissible stick")}: passive force '
                     'reached +1')
    pert = r.case.perturbation_for(r.law)
    if pert is not None:
        parts.append(f'seeded perturbation {pert.size:g} (seed {pert.seed})')
    if r.case.reference:
        parts.append('reference run, not in the paper')
    if r.agrees is False:
        if r.expected == 'sliding':
            parts.append(f'DISAGREES: {plural(s.n_cycles, "stick-slip cycle")} from '
                         f'{_fmt_tau(s.cycle_onset)} before the stop where the paper sees '
                         'permanent sliding')
        else:
            parts.append('DISAGREES: no stick-slip cycle before the stop where the paper sees '
                         'stick-slip')
    return '; '.join(parts)


def outcome_rows(result: ScenarioResult) -> List[OutcomeRow]:
    """Return the table-2 rows of a scenario's runs."""
    return [OutcomeRow(figure=result.scenario.figure, scenario=result.scenario.name,
                       case=r.case.key, case_label=r.case.label, reference=r.case.reference,
                       law=r.law, law_label=law_label(r.law, r.params), stats=r.stats,
                       expected=r.expected, note=explain(r)) for r in result.runs]


def outcome_table(rows: Sequence[OutcomeRow]) -> str:
    """Return table 2 as fixed-width text for the terminal."""
    lines = [f'{"fig":<6} {"case":<9} {"law":<30} {"sticks":>6} {"cycles":>6} '
             f'{"onset":>8} {"paper":<10} {"ours":<10} agree']
    for r in rows:
        s = r.stats
        onset = '-' if not math.isfinite(s.cycle_onset) else f'{s.cycle_onset:.1f}'
        agree = {True: 'yes', False: 'NO', None: '-'}[r.agrees]
        lines.append(f'{r.figure:<6} {r.case or "-":<9} {r.law_label:<30} {s.n_stick:>6} '
                     f'{s.n_cycles:>6} {onset:>8} {r.expected or "-":<10} {s.outcome:<10} '
                     f'{agree}')
    return '\n'.join(lines)


def agreement_line(claims: Sequence[Claim], rows: Sequence[OutcomeRow],
                   checks: Sequence[GroupCheck] = ()) -> str:
    """Return the headline count: every statement, figure outcome and same-count check."""
    counts = tally(claims)
    judged = [r for r in rows if r.agrees is not None]
    agree = sum(r.agrees for r in judged) + sum(c.agrees for c in checks)
    total = len(claims) - counts['not checkable'] + len(judged) + len(checks)
    parts = [f'{agree + counts["reproduced"]} of {total} rows reproduced']
    if claims:
        parts.append(f'statements of sections 4-8: {counts["reproduced"]} reproduced, '
                     f'{counts["differs"]} differ, {counts["not checkable"]} not checkable')
    parts.append(f'figure outcomes: {sum(r.agrees for r in judged)} of {len(judged)}')
    if checks:
        parts.append(f'same-count checks: {sum(c.agrees for c in checks)} of {len(checks)}')
    return '; '.join(parts)


def _claims_section(claims):
    lines = ['## 1. Statements of sections 4-8', '',
             'Every statement with a number or a trend. "differs" rows say why (notes below the '
             'table); "not checkable" rows state no measure.', '',
             '| # | sec. | Fig. | statement | paper | ours | verdict |',
             '|---|---|---|---|---|---|---|']
    for n, c in enumerate(claims, 1):
        verdict = f'**{c.verdict}**' if c.verdict == 'differs' else c.verdict
        lines.append(f'| {n} | {c.section} | {c.figure or "-"} | {c.statement} | {c.paper} | '
                     f'{c.ours} | {verdict} |')
    notes = [(n, c) for n, c in enumerate(claims, 1) if c.why]
    if notes:
        lines += ['', 'Notes:', '']
        lines += [f'{n}. *{c.verdict}* ({c.key}): {c.why}' for n, c in notes]
    return lines


def _outcomes_section(rows, checks):
    lines = ['## 2. Outcomes of the figures', '',
             '| Fig. | case | law | stick phases before the stop | stick-slip cycles | '
             'first cycle - stop (tau) | paper | ours | agree | note |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        agree = {True: 'yes', False: '**no**', None: 'n/a'}[r.agrees]
        s = r.stats
        lines.append(f'| {r.figure} | {r.case_label if r.case else "-"} | {r.law_label} | '
                     f'{s.n_stick} | {s.n_cycles} | {_fmt_tau(s.cycle_onset)} | '
                     f'{r.expected or "-"} | {s.outcome} | {agree} | {r.note} |')
    if checks:
        lines += ['', '### Same number of stick phases under permanent disturbances '
                  '(section 7)', '', '| case | counts | mean | largest deviation | tolerance '
                  '| agree |', '|---|---|---|---|---|---|']
        for c in checks:
            counts = ', '.join(f'{k}: {v}' for k, v in c.counts.items())
            lines.append(f'| {c.case or "-"} | {counts} | {c.mean:.1f} | {c.worst:.0%} | '
                         f'{c.tolerance:.0%} | {"yes" if c.agrees else "**no**"} |')
    return lines


def _sweep_tables(evidence):
    lines = []
    scan = evidence.get('eta0_scan')
    if scan:
        head = ' | '.join(f'{v / math.pi:g} pi' for v in scan['eta0'])
        lines += ['## 3. Sweeps the report runs', '',
                  "Stick-slip cycles before the stop after xi2' := 0 at eta0' (section 6; "
                  'a = -0.001, v = 0.3 pi):', '', f'| law | {head} |',
                  '|---|' + '---|' * len(scan['eta0'])]
        lines += [f'| {law} | ' + ' | '.join(map(str, c)) + ' |'
                  for law, c in scan['cycles'].items()]
    for key, name in (('deceleration_trend', 'a'), ('amplitude_trend', 'u'),
                      ('frequency_trend', 'alpha')):
        t = evidence.get(key)
        if not t:
            continue
        lines += ['', f'Section 8, {name} varied (Fig. 9 set-up, law {TREND_LAW}; '
                  'first cycle before the stop in units of pi):', '',
                  f'| {name} | ' + ' | '.join(f'{v:g}' for v in t['values']) + ' |',
                  '|---|' + '---|' * len(t['values']),
                  '| stick phases | ' + ' | '.join(map(str, t['n_stick'])) + ' |',
                  '| first cycle | ' + ' | '.join(
                      '-' if not math.isfinite(o) else f'{-o / math.pi:.0f}'
                      for o in t['cycle_onset']) + ' |']
    return lines


def report_markdown(rows: Sequence[OutcomeRow], scenarios: Sequence[Scenario],
                    claims: Sequence[Claim] = (), checks: Sequence[GroupCheck] = (),
                    evidence: Optional[Dict[str, dict]] = None, images: Sequence[str] = (),
                    extra: str = '') -> str:
    """Return report.md: agreement, statements, outcomes, sweeps, rules, scenarios, figures."""
    lines = [f'# {TITLE}', '',
             f'Agreement with the paper: **{agreement_line(claims, rows, checks)}**.', '']
    if claims:
        lines += _claims_section(claims) + ['']
    lines += _outcomes_section(rows, checks) + ['']
    if evidence:
        lines += _sweep_tables(evidence) + ['']
    terminal = sorted({s.terminal_fraction for s in scenarios}) or [0.05]
    lines += ['## Rules', '', '- ' + RULES.format(terminal=terminal[0]),
              '- Stick phases are counted from the window start (the last 300 pi before the '
              'drive stop) up to the stop; a stick that begins at the stop itself is not '
              'before it. "first cycle - stop" is the first stick-slip cycle by that rule.', '',
              '## Scenarios', '']
    for sc in scenarios:
        lines.append(f'- **Fig. {sc.figure}** `{sc.name}`: {sc.title}.'
                     + (f' Paper: "{sc.paper_statement}"' if sc.paper_statement else '')
                     + (f' Note: {sc.note}' if sc.note else ''))
        lines += [f'  - {case.label}: {case.note}' for case in sc.cases if case.note]
    if extra:
        lines += ['', extra]
    if images:
        lines += ['', '## Figures', ''] + [f'![{path}]({path})' for path in images]
    return '\n'.join(lines) + '\n'


def write_outcomes_csv(path: str, rows: Sequence[OutcomeRow]) -> str:
    """Write table 2 as CSV; return the path."""
    keys = ['figure', 'scenario', 'case', 'law', 'stick_phases', 'cycles', 'cycle_onset',
            'paper', 'ours', 'agree', 'note']
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in rows:
            onset = r.stats.cycle_onset
            w.writerow([r.figure, r.scenario, r.case, r.law_label, r.stats.n_stick,
                        r.stats.n_cycles, onset if math.isfinite(onset) else '',
                        r.expected or '', r.stats.outcome,
                        '' if r.agrees is None else r.agrees, r.note])
    return path


def write_claims_csv(path: str, claims: Sequence[Claim]) -> str:
    """Write table 1 as CSV; return the path."""
    keys = ['key', 'section', 'figure', 'statement', 'paper', 'ours', 'verdict', 'why']
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(keys)
        for c in claims:
            w.writerow([getattr(c, k) for k in keys])
    return path


__all__ = ['agreement_line', 'explain', 'outcome_rows', 'outcome_table', 'OutcomeRow',
           'report_markdown', 'TITLE', 'write_claims_csv', 'write_outcomes_csv']

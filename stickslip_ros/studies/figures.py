"""
``stickslip figures``: every scenario run and drawn, the statements checked, the report written.

The work is a set of independent tasks, one per scenario (run, draw, optionally write the
sessions) and one per entry of ``stickslip_ros.studies.evidence``; they run on a pool of
worker processes (two on a two-core machine) and come back as small records, from which
this process builds report.md, report.csv (the figure outcomes) and claims.csv (the
statements of sections 4-8).
"""

from concurrent.futures import as_completed, Future, ProcessPoolExecutor
from dataclasses import dataclass, field
import os
from typing import Callable, Dict, List, Optional, Sequence

from stickslip_ros.studies.claims import build_claims, Claim
from stickslip_ros.studies.evidence import gather, ORDER
from stickslip_ros.studies.plot_style import DEFAULT_DPI, DEFAULT_FORMATS
from stickslip_ros.studies.plots import plot_scenario
from stickslip_ros.studies.report import (agreement_line, outcome_rows, OutcomeRow,
                                          report_markdown, write_claims_csv,
                                          write_outcomes_csv)
from stickslip_ros.studies.runs import GroupCheck, run_scenario, session_metadata
from stickslip_ros.studies.scenarios import list_scenarios, load_scenario
from stickslip_ros.studies.stability_study import PAPER_CRITICAL_DAMPING


@dataclass
class ScenarioOutput:
    """What a worker hands back for one scenario."""

    name: str
    rows: List[OutcomeRow]
    checks: List[GroupCheck]
    files: List[str]


@dataclass
class FiguresReport:
    """Everything ``stickslip figures`` wrote and found."""

    report: str
    rows: List[OutcomeRow] = field(default_factory=list)
    claims: List[Claim] = field(default_factory=list)
    checks: List[GroupCheck] = field(default_factory=list)
    files: List[str] = field(default_factory=list)
    agreement: str = ''


def render_scenario(name: str, out: str, formats: Sequence[str], dpi: int,
                    dt: Optional[float] = None, sessions: bool = False) -> ScenarioOutput:
    """Run one scenario, draw its figures (and write its sessions); return the summary."""
    scenario = load_scenario(name)
    result = run_scenario(scenario, dt=dt)
    files = plot_scenario(result, out, formats=formats, dpi=dpi)
    if sessions:
        from stickslip_ros.sessions.batch_session import write_session
        for r in result.runs:
            path = os.path.join(out, f'{r.stem}.mcap')
            write_session(path, r.run, metadata=session_metadata(r))
            files.append(path)
    return ScenarioOutput(scenario.name, outcome_rows(result), result.group_checks, files)


def _stability_text(evidence: Dict[str, dict]) -> str:
    st = evidence['stability']
    w = st['natural_frequencies']
    rates = ', '.join(f'{law}: {r:+.5f}' for law, r in st['growth_rates'].items())
    return ('## Stability in the small (sections 4, 5, 8)\n\n'
            f'Natural frequencies of the free system: {w[0]:.4f}, {w[1]:.4f} (paper: lowest '
            f'0.92). Growth rates (largest real part of the sliding eigenvalues, D = 0.01): '
            f'{rates}. For D* = 0.02 the eigenvalues give the stability boundary D = '
            f"{st['critical_damping']:.5f}; the paper quotes {PAPER_CRITICAL_DAMPING}; "
            'D = 0.03 is stable. `stickslip stability` draws the boundary D(D*).')


class _Serial:
    """A stand-in for the pool when one worker is asked for: runs each task at once."""

    def submit(self, fn, *args):
        future = Future()
        future.set_result(fn(*args))
        return future

    def shutdown(self, wait=True, cancel_futures=False):
        pass


def make_figures(out: str, scenarios: Optional[Sequence[str]] = None,
                 formats: Sequence[str] = DEFAULT_FORMATS, dpi: int = DEFAULT_DPI,
                 dt: Optional[float] = None, sessions: bool = False, workers: int = 2,
                 progress: Optional[Callable[[str], None]] = None) -> FiguresReport:
    """
    Run and draw the scenarios (default: all) and write the report into ``out``.

    The statements of sections 4-8 need every scenario: with a subset (``scenarios``) the
    report has the figure outcomes only.
    """
    os.makedirs(out, exist_ok=True)
    paths = [load_scenario(s).path for s in scenarios] if scenarios else list_scenarios()
    loaded = {os.path.splitext(os.path.basename(p))[0]: load_scenario(p) for p in paths}
    everything = not scenarios
    # the costly scenarios first (most runs, longest integration), so the pool ends together
    names = sorted(loaded, key=lambda n: -len(loaded[n].cases) * len(loaded[n].laws)
                   * max(c.tau_end - c.output_start for c in loaded[n].cases))
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else _Serial()
    try:
        tasks = {}
        for name in names:
            tasks[pool.submit(render_scenario, name, out, tuple(formats), dpi, dt,
                              sessions)] = ('scenario', name)
            if everything and len(tasks) == 1:
                tasks[pool.submit(gather, ORDER[0])] = ('evidence', ORDER[0])
        if everything:
            for key in ORDER[1:]:
                tasks[pool.submit(gather, key)] = ('evidence', key)
        outputs, evidence = {}, {}
        for future in as_completed(tasks):
            kind, key = tasks[future]
            (outputs if kind == 'scenario' else evidence)[key] = future.result()
            if progress is not None:
                progress(key)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    ordered = [outputs[n] for n in loaded]
    rows = [row for o in ordered for row in o.rows]
    checks = [c for o in ordered for c in o.checks]
    files = [f for o in ordered for f in o.files]
    claims = []
    if everything:
        stats = {(r.scenario, r.case, r.law): r.stats for r in rows}
        claims = build_claims(evidence, stats, {o.name: c for o in ordered for c in o.checks})
    images = [os.path.basename(f) for f in files if f.endswith('.png')]
    text = report_markdown(rows, list(loaded.values()), claims, checks,
                           evidence if everything else None, images,
                           extra=_stability_text(evidence) if everything else '')
    report = os.path.join(out, 'report.md')
    with open(report, 'w', encoding='utf-8') as f:
        f.write(text)
    files += [report, write_outcomes_csv(os.path.join(out, 'report.csv'), rows)]
    if claims:
        files.append(write_claims_csv(os.path.join(out, 'claims.csv'), claims))
    return FiguresReport(report, rows, claims, checks, files,
                         agreement_line(claims, rows, checks))


__all__ = ['FiguresReport', 'make_figures', 'render_scenario', 'ScenarioOutput']

"""
A scenario's runs: every case and law simulated on the exact integrator and classified.

``run_scenario`` is what ``stickslip run`` and ``stickslip figures`` call; a :class:`LawRun`
holds one law of one case (the core's Run, its :class:`~stickslip_ros.studies.outcome.
StickStats` and the paper's expected outcome), a :class:`ScenarioResult` all of them.
"""

from dataclasses import dataclass, field
import json
import math
from typing import Callable, Dict, Iterable, List, Optional

import numpy as np

from stickslip_ros.core import Run, SAMPLE_FIELDS, simulate
from stickslip_ros.rig.events import json_safe
from stickslip_ros.studies.outcome import classify, StickStats
from stickslip_ros.studies.scenarios import Case, Scenario


def law_label(law: str, params) -> str:
    """Return the law as the paper names it ('law II', or 'law custom (rho, D*)')."""
    if law != 'custom':
        return f'law {law}'
    return f'law custom (rho = {params.rho:g}, D* = {params.D_star:+g})'


@dataclass
class LawRun:
    """One law of one case of a scenario, simulated."""

    scenario: Scenario
    case: Case
    law: str
    run: Run
    stats: StickStats
    expected: Optional[str] = None     # the paper's outcome, if the scenario states one

    @property
    def params(self):
        """Parameters of the run."""
        return self.run.params

    @property
    def agrees(self) -> Optional[bool]:
        """Whether the outcome is the paper's (None when the paper states none)."""
        if self.expected is None:
            return None
        return self.stats.outcome == self.expected

    @property
    def label(self) -> str:
        """Panel label: the case as the paper names it (if any), then the law."""
        name = law_label(self.law, self.params)
        return f'{self.case.label}, {name}' if self.case.key else name

    @property
    def stem(self) -> str:
        """File name stem: scenario[_case]_law."""
        parts = [self.scenario.name] + ([self.case.key] if self.case.key else []) + [self.law]
        return '_'.join(parts)

    def trajectory(self, window: bool = True) -> Dict[str, np.ndarray]:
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

    def events_json(self) -> List[str]:
        """Return the events as JSON lines (Event.as_dict())."""
        return [json.dumps(json_safe(e.as_dict()), allow_nan=False) for e in self.run.events]


@dataclass
class GroupCheck:
    """Section 7: "the number of stick phases are approximately the same in all cases"."""

    case: str
    counts: Dict[str, int]
    tolerance: float

    @property
    def mean(self) -> float:
        """Mean count over the laws."""
        return float(np.mean(list(self.counts.values())))

    @property
    def worst(self) -> float:
        """Largest relative deviation from the mean."""
        m = self.mean
        return max(abs(n - m) for n in self.counts.values()) / m if m else math.inf

    @property
    def agrees(self) -> bool:
        """Whether every law's count lies within the tolerance of the mean."""
        return self.mean > 0 and self.worst <= self.tolerance


@dataclass
class ScenarioResult:
    """All runs of one scenario."""

    scenario: Scenario
    runs: List[LawRun] = field(default_factory=list)

    @property
    def group_checks(self) -> List[GroupCheck]:
        """Same-count checks of the cases (when the scenario asks for one)."""
        tol = self.scenario.same_count_tolerance
        if tol is None:
            return []
        out = []
        for case in self.scenario.paper_cases:
            counts = {r.law: r.stats.n_stick for r in self.runs if r.case is case}
            if len(counts) > 1:
                out.append(GroupCheck(case.key, counts, tol))
        return out


def save_npz(path: str, r: LawRun) -> str:
    """Write a run's trajectory, events, parameters and counts as a compressed NPZ."""
    s = r.run.samples
    data = {name: np.asarray(getattr(s, name)) for name in SAMPLE_FIELDS}
    events = r.run.events
    data['event_tau'] = np.array([e.tau for e in events], dtype=float)
    data['event_kind'] = np.array([e.kind for e in events], dtype=str)
    data['events_json'] = np.array(r.events_json(), dtype=str)
    data['parameters_json'] = np.array(json.dumps(r.params.as_dict()))
    data['stats_json'] = np.array(json.dumps(r.stats.as_dict()))
    data['window'] = np.array(r.case.window, dtype=float)
    data['tau_stop'] = np.array(r.case.tau_stop)
    np.savez_compressed(path, **data)
    return path


def session_metadata(r: LawRun) -> Dict[str, str]:
    """Return the study's entries of a batch session's metadata (no empty values)."""
    meta = {'scenario': r.scenario.name, 'figure': r.scenario.figure, 'case': r.case.key,
            'outcome': r.stats.outcome}
    return {k: v for k, v in meta.items() if v}


def simulate_law(case: Case, law: str, samples: bool = True, audit_energy: bool = True,
                 dt: Optional[float] = None) -> Run:
    """Simulate one law of a case (``dt``: sample step, default the case's)."""
    step = (dt or case.dt) if samples else 0.0
    return simulate(case.parameters(law), case.tau_end, dt=step, t_out_start=case.output_start,
                    disturbances=case.disturbances(), perturbation=case.perturbation_for(law),
                    audit_energy=audit_energy)


def run_scenario(scenario: Scenario, laws: Optional[Iterable[str]] = None,
                 dt: Optional[float] = None, samples: bool = True, audit_energy: bool = True,
                 progress: Optional[Callable[[str], None]] = None) -> ScenarioResult:
    """
    Run every case and law of a scenario (``laws`` restricts them).

    ``dt`` is the sample step in tau (> 0; default the case's); ``progress`` a callable taking
    a label, called after each run (for a progress bar).
    """
    laws = tuple(laws) if laws else scenario.laws
    unknown = [law for law in laws if law not in scenario.laws]
    if unknown:
        raise ValueError(f'{scenario.name} has no law {", ".join(unknown)} '
                         f'(it has {", ".join(scenario.laws)})')
    if dt is not None and not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f'the sample step dt must be > 0 (in tau), got {dt:g}')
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


__all__ = ['GroupCheck', 'law_label', 'LawRun', 'run_scenario', 'save_npz', 'ScenarioResult',
           'session_metadata', 'simulate_law']

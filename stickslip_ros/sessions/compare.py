"""
Comparing a recorded tick with its re-simulation, message by message, and the report.

Deviations are absolute, in the paper's dimensionless units (section 3): positions in X0,
velocities in X0 omega0, forces in R_S, times in 1/omega0.  Every recorded output topic is
compared; a message the file has and the re-simulation does not (or the other way round) is
counted as missing (extra), and either fails the comparison.
"""

from dataclasses import dataclass, field
import json
import math
from typing import Dict, List, Optional

from stickslip_ros.rig import messages

UNIT_NAMES = {'position': 'X0', 'velocity': 'X0*omega0', 'force': 'R_S', 'time': '1/omega0',
              'state': '(as above)'}
STATE_FIELDS = ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'eta', 'eta_dot', 'contact_force')
# Event fields that are computed from the time scale, not recorded as such.
_DERIVED = ('t',)


@dataclass
class Deviation:
    """Largest absolute deviation of one recorded quantity from the re-simulation."""

    name: str
    unit: str
    count: int = 0
    max_abs: float = 0.0
    at_tau: float = math.nan

    def add(self, deviation: float, tau: float) -> None:
        """Take in the deviation of one compared value at ``tau``."""
        self.count += 1
        if not self.max_abs >= deviation:      # also takes a NaN
            self.max_abs = deviation
            self.at_tau = tau


@dataclass
class TopicCount:
    """Messages of one topic: compared, in the file only (missing), re-simulated only (extra)."""

    compared: int = 0
    missing: int = 0
    extra: int = 0


@dataclass
class EventComparison:
    """The recorded event sequence against the re-simulated one."""

    recorded: int = 0
    resimulated: int = 0
    matched: int = 0
    max_dtau: float = 0.0
    max_dstate: float = 0.0
    first_mismatch: Optional[str] = None    # text, or None when every event matched

    @property
    def ok_kinds(self) -> bool:
        """Return whether both sequences have the same events, kind by kind."""
        return self.first_mismatch is None and self.recorded == self.resimulated


@dataclass
class CutOff:
    """
    The end of a file whose writer was stopped before finishing it (read with recover).

    ``ticks``: the last tick, when the file ends inside it (0 or 1), not compared;
    ``messages``: its messages in the file; ``inputs``: input messages of it or of a later
    tick, not matched (their events are not in the file).
    """

    ticks: int = 0
    messages: int = 0
    inputs: int = 0

    def __str__(self) -> str:
        if not (self.ticks or self.inputs):
            return 'the file ends between two ticks: no tick cut off'
        return (f'{self.ticks} tick cut off, not compared ({self.messages} of its messages in '
                f'the file), {self.inputs} input message(s) of the cut-off end not matched')


@dataclass
class ResimReport:
    """
    The result of re-simulating a session; ``str()`` gives the table the CLI prints.

    ``deviations``: quantity -> Deviation; ``topics``: topic -> TopicCount; ``events``: the event
    comparison; ``inputs_recorded``/``inputs_matched``: input messages and how many matched the
    event of their application (``inputs_before_first_reset`` of them, in a recording started
    while the rig ran, only against the event recorded: the state there is not in the file);
    ``actions``: inputs fed to the rig by kind; ``samples`` and
    ``samples_on_grid``: ticks compared, and how many at their exact tick tau; ``cut_off``: a
    CutOff for a file that was not finished (its end is not a failure), else None.
    """

    path: str
    tolerance: float
    description: str = ''
    deviations: Dict[str, Deviation] = field(default_factory=dict)
    topics: Dict[str, TopicCount] = field(default_factory=dict)
    events: EventComparison = field(default_factory=EventComparison)
    phase_mismatches: int = 0
    inputs_recorded: int = 0
    inputs_matched: int = 0
    inputs_before_first_reset: int = 0
    actions: Dict[str, int] = field(default_factory=dict)
    samples: int = 0
    samples_on_grid: int = 0
    samples_skipped: int = 0
    diagnostics: int = 0
    diagnostics_missing: int = 0
    complete: bool = True
    cut_off: Optional[CutOff] = None
    notes: List[str] = field(default_factory=list)

    @property
    def max_deviation(self) -> float:
        """Return the largest deviation over all compared quantities (dimensionless)."""
        values = [d.max_abs for d in self.deviations.values() if d.count]
        return max(values) if values else math.nan

    @property
    def ok(self) -> bool:
        """Return whether the session re-simulates within the tolerance, message by message."""
        ev = self.events
        return bool(self.complete and self.samples > 0
                    and all(d.max_abs <= self.tolerance for d in self.deviations.values())
                    and all(not c.missing and not c.extra for c in self.topics.values())
                    and ev.ok_kinds and ev.max_dtau <= self.tolerance
                    and ev.max_dstate <= self.tolerance and self.phase_mismatches == 0
                    and self.inputs_matched + (self.cut_off.inputs if self.cut_off else 0)
                    == self.inputs_recorded
                    and self.samples_on_grid == self.samples
                    and self.diagnostics_missing == 0)

    def deviation(self, name: str, unit: str) -> Deviation:
        """Return the Deviation of ``name``, made on first use."""
        d = self.deviations.get(name)
        if d is None:
            d = self.deviations[name] = Deviation(name, UNIT_NAMES[unit])
        return d

    def __str__(self) -> str:
        lines = [f're-simulation of {self.path}', f'  {self.description}']
        actions = ', '.join(f'{n} {k}' for k, n in self.actions.items()) or 'none'
        lines.append(f'  inputs fed through the rig controller: {actions}')
        lines.append(f'  input messages: {self.inputs_recorded} recorded, '
                     f'{self.inputs_matched} matched to the event of their application'
                     + (f' ({self.inputs_before_first_reset} before the first reset: to the '
                        'recorded event, not re-simulated)' if self.inputs_before_first_reset
                        else ''))
        lines.append(f'  ticks: {self.samples} compared, {self.samples_on_grid} at their exact '
                     'tick tau' + (f', {self.samples_skipped} skipped' if self.samples_skipped
                                   else ''))
        if self.cut_off is not None:
            lines.append(f'  cut off at the end (the file was not finished): {self.cut_off}')
        lines.append('  messages per topic (compared / only in the file / only re-simulated):')
        for topic, c in self.topics.items():
            lines.append(f'    {topic:<30}{c.compared:>8}{c.missing:>6}{c.extra:>6}')
        lines.append(f'  /diagnostics: {self.diagnostics} recorded, '
                     f'{self.diagnostics_missing} missing from the sequence')
        lines.append('  absolute deviation, dimensionless (section 3):')
        lines.append(f'    {"quantity":<34}{"values":>9}{"max |dev|":>12}{"at tau":>13}  unit')
        for d in self.deviations.values():
            at = f'{d.at_tau:.6g}' if d.max_abs > 0 else '-'
            lines.append(f'    {d.name:<34}{d.count:>9}{d.max_abs:>12.3g}{at:>13}  {d.unit}')
        ev = self.events
        lines.append(f'    {"events: tau":<34}{ev.matched:>9}{ev.max_dtau:>12.3g}'
                     f'{"":>13}  1/omega0')
        lines.append(f'    {"events: state":<34}{ev.matched:>9}{ev.max_dstate:>12.3g}'
                     f'{"":>13}  (as above)')
        lines.append(f'  events: {ev.recorded} recorded, {ev.resimulated} re-simulated, '
                     + ('same kinds in the same order' if ev.ok_kinds
                        else f'DIFFER: {ev.first_mismatch or "counts differ"}'))
        lines.append(f'  phase: {self.phase_mismatches} ticks differ')
        for note in self.notes:
            lines.append(f'  note: {note}')
        verdict = 'OK' if self.ok else 'FAILED'
        lines.append(f'  result: {verdict} (tolerance {self.tolerance:g}, dimensionless)')
        return '\n'.join(lines)


def _stamp_ns(t):
    return t.sec * 1_000_000_000 + t.nanosec


class TickComparer:
    """Compare the recorded messages of a tick with the re-simulated ones, into a report."""

    def __init__(self, report: ResimReport, units, node: str):
        self.report = report
        self.units = units
        self.scale = {'position': units.position(1.0), 'velocity': units.velocity(1.0),
                      'force': units.force(1.0)}
        self.names = {t: t.resolve(node) for t in messages.OUTPUT_TOPICS}

    def _dev(self, name, unit, recorded, simulated, tau):
        scale = self.scale[unit]
        # no measurement (NaN) on both sides: the same
        same_gap = math.isnan(recorded) and math.isnan(simulated)
        self.report.deviation(name, unit).add(
            0.0 if same_gap else abs(recorded - simulated) / scale, tau)

    def _stamp(self, name, recorded, simulated, tau):
        self.report.deviation(name, 'time').add(
            abs(_stamp_ns(recorded) - _stamp_ns(simulated)) * 1e-9 * self.units.omega0, tau)

    def compare(self, recorded: Dict[str, list], simulated: list, tau: float) -> None:
        """Compare one tick: ``recorded`` topic -> messages in file order; ``simulated`` pairs."""
        by_topic = {}
        for topic, msg in simulated:
            by_topic.setdefault(self.names[topic], (topic, []))[1].append(msg)
        for name in set(recorded) | set(by_topic):
            if name not in self.names.values() or name == self.names[messages.EVENTS_TOPIC]:
                continue
            rec = recorded.get(name, [])
            topic, sim = by_topic.get(name, (None, []))
            count = self.report.topics.setdefault(name, TopicCount())
            count.missing += max(0, len(rec) - len(sim))
            count.extra += max(0, len(sim) - len(rec))
            if topic is None:
                continue
            for r, s in zip(rec, sim):
                count.compared += 1
                self._compare(topic, name, r, s, tau)

    def _compare(self, topic, name, r, s, tau):
        if topic.type is messages.Float64:
            self._dev(name, topic.unit, r.data, s.data, tau)
        elif topic is messages.JOINT_STATES or topic is messages.HW_STATES:
            same = (list(r.name) == list(s.name) and r.header.frame_id == s.header.frame_id
                    and len(r.position) == len(r.velocity) == len(r.effort) == 2)
            if not same:
                self.report.topics[name].missing += 1
                return
            for i, joint in enumerate(s.name):
                self._dev(f'{name} {joint} position', 'position', r.position[i],
                          s.position[i], tau)
                self._dev(f'{name} {joint} velocity', 'velocity', r.velocity[i],
                          s.velocity[i], tau)
                self._dev(f'{name} {joint} effort', 'force', r.effort[i], s.effort[i], tau)
            self._stamp(f'{name} stamp', r.header.stamp, s.header.stamp, tau)
        elif topic is messages.CONTACT_WRENCH:
            for part in ('force', 'torque'):
                for axis in 'xyz':
                    self._dev(f'{name} {part}.{axis}', 'force',
                              getattr(getattr(r.wrench, part), axis),
                              getattr(getattr(s.wrench, part), axis), tau)
            self._stamp(f'{name} stamp', r.header.stamp, s.header.stamp, tau)
        elif topic is messages.PHASE:
            if r.data != s.data:
                self.report.phase_mismatches += 1
        elif topic is messages.CLOCK:
            self._stamp(name, r.clock, s.clock, tau)


def compare_events(comparison: EventComparison, recorded: list, simulated: list) -> None:
    """Compare two event sequences (JSON objects) kind by kind, tau and state."""
    comparison.recorded, comparison.resimulated = len(recorded), len(simulated)
    for i, (r, s) in enumerate(zip(recorded, simulated)):
        difference = _event_difference(r, s)
        if difference:
            comparison.first_mismatch = (f'event {i}: recorded {_describe(r)}, re-simulated '
                                         f'{_describe(s)} ({difference})')
            break
        comparison.matched += 1
        comparison.max_dtau = max(comparison.max_dtau, abs(float(r['tau']) - float(s['tau'])))
        rs, ss = r.get('state') or {}, s.get('state') or {}
        for name in STATE_FIELDS:
            if rs.get(name) is not None and ss.get(name) is not None:
                comparison.max_dstate = max(comparison.max_dstate, abs(rs[name] - ss[name]))
    if comparison.first_mismatch is None and comparison.recorded != comparison.resimulated:
        longer, which = ((recorded, 'recorded') if comparison.recorded > comparison.resimulated
                         else (simulated, 're-simulated'))
        rest = len(longer) - comparison.matched
        comparison.first_mismatch = (f'only {which}: {_describe(longer[comparison.matched])}'
                                     + (f' and {rest - 1} more' if rest > 1 else ''))


def _event_difference(r: dict, s: dict) -> str:
    """Return what differs between two events beyond tau and state (which are measured)."""
    for key in sorted(set(r) | set(s)):
        if key in ('tau', 'state') or key in _DERIVED:
            continue
        a, b = r.get(key), s.get(key)
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(
                a, bool):
            if not math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12):
                return f'{key}: {a!r} against {b!r}'
        elif json.dumps(a, sort_keys=True) != json.dumps(b, sort_keys=True):
            return f'{key}: {a!r} against {b!r}'
    return ''


def _describe(event: dict) -> str:
    kind = event.get('kind')
    if event.get('type'):
        kind = f'{kind}/{event["type"]}'
    return f'{kind} at tau={event.get("tau")!r}'

# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Re-simulation of a recorded session: rebuild the rig, feed it the inputs, compare.

No ROS graph: the session is read with :mod:`stickslip_ros.sessions.mcap_io` and the rig
rebuilt as a :class:`stickslip_ros.core.integrator.HybridIntegrator` from the recorded parameters
(``Parameters.from_dict`` of the ``stickslip_ros/parameters`` record).

What a session gives, and what is taken from where:

* Inputs.  The node records each input message (``~/drive_setpoint``, ``~/disturbance/stop``,
  ``~/disturbance/impulse``, ``~/disturbance/displacement``) in its published units with
  ``publish_time`` = the simulation time it took effect at, rounded to 1 ns, i.e. to
  omega0 * 1e-9 in tau (1e-7 at the default omega0 = 100 rad/s): too coarse for 1e-9.  Every
  applied input also appears on ``~/events`` as a 'disturbance' event whose tau and
  dimensionless values are the exact floats the integrator used (JSON keeps a float's repr).
  So the events drive the re-simulation and each input message is matched to its event
  (same kind, same stamp, same value after unit conversion).  Parameter changes through the
  parameter services and ~/reset leave no input message, only their events ('parameters' or
  'setpoint' disturbances, 'reset', and the node-level 'model': the rig rebuilt from the new
  parameters at tau=0).  A file without ``~/events`` falls back to the input messages at
  their stamped tau (and says so).
* Output times.  Stamps are integer ns too.  The node's ticks lie on the grid
  tau_anchor + k * dtau, dtau = omega0 * real_time_factor / tick_rate (deadlines and tau
  targets from one anchor, stickslip_ros.rig.pacing; pause and step re-anchor on grid points,
  reset and a model change at 0, a change of tick_rate or real_time_factor at the tau of its
  'timing' event, which carries the new dtau), so a sample's tau is the grid point whose stamp
  is the recorded one; that is checked per sample.  A sample that is not on the grid (a batch
  file, or a file without the rates) is compared within its stamp's window [ns - 0.5, ns + 0.5]
  (the deviation that the rounding of the stamp cannot explain), and counted as such.
* Order.  Messages are taken in file order (the node's recording order).  A tick's messages
  share log_time and publish_time; the disturbances among its events were applied at the
  start of that tick, before its sample, so they are applied first.

Deviations are absolute, in the paper's dimensionless units (section 3): positions in X0,
velocities in X0 omega0, forces in R_S, times in 1/omega0.
"""

import json
import math
import sys

import numpy as np

from stickslip_ros.core import HybridIntegrator, MODE_NAMES, Parameters, Perturbation, Scales
from stickslip_ros.rig.topics import FLOAT_TOPICS
from stickslip_ros.rig.units import Units
from stickslip_ros.sessions import SessionError, SessionReader

TOLERANCE = 1e-9
UNIT_NAMES = {'position': 'X0', 'velocity': 'X0*omega0', 'force': 'R_S'}
# Input topic -> the 'disturbance' event type that applying it produces.
INPUT_TOPICS = {
    'drive_setpoint': 'setpoint',
    'disturbance/stop': 'stop',
    'disturbance/impulse': 'impulse',
    'disturbance/displacement': 'displacement',
}
ACTIONS = ('stop', 'impulse', 'displacement', 'setpoint', 'parameters')
STATE_FIELDS = ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'eta', 'eta_dot', 'contact_force')
DEFAULT_SCALES = {'m': 1.0, 'k': 1e4, 'R_S': 10.0}
_FLUSH_EVERY = 4096      # samples integrated per advance() call at most


class Deviation:
    """Largest absolute deviation of one recorded quantity from the re-simulation."""

    def __init__(self, name, unit):
        self.name = name
        self.unit = unit
        self.count = 0
        self.max_abs = 0.0
        self.at_tau = math.nan

    def add(self, deviations, taus):
        """Take in the deviations of some samples (numpy arrays)."""
        if not len(deviations):
            return
        self.count += len(deviations)
        i = int(np.argmax(deviations))
        if not self.max_abs >= deviations[i]:      # also takes a NaN
            self.max_abs = float(deviations[i])
            self.at_tau = float(taus[i])

    def __repr__(self):
        return f'Deviation({self.name!r}, count={self.count}, max_abs={self.max_abs!r})'


class EventComparison:
    """The recorded event sequence against the re-simulated one."""

    def __init__(self):
        self.recorded = 0
        self.resimulated = 0
        self.matched = 0
        self.max_dtau = 0.0
        self.max_dstate = 0.0
        self.first_mismatch = None    # text, or None when every event matched

    @property
    def ok_kinds(self):
        """Whether both sequences have the same events, kind by kind."""
        return self.first_mismatch is None and self.recorded == self.resimulated


class ResimReport:
    """
    The result of :func:`resimulate`; ``str()`` gives the table the CLI prints.

    ``deviations``: topic -> Deviation (the seven Float64 topics); ``events``:
    EventComparison; ``phase_mismatches``: samples whose /phase differs; ``inputs_recorded``
    and ``inputs_matched``: input messages and how many matched an applied disturbance;
    ``actions``: inputs fed to the rig by kind; ``samples`` and ``samples_on_grid``: ticks
    compared and how many at their exact tau; ``notes``: what limited the comparison.
    """

    def __init__(self, path, tolerance):
        self.path = path
        self.tolerance = tolerance
        self.description = ''
        self.deviations = {}
        self.events = EventComparison()
        self.phase_compared = 0
        self.phase_mismatches = 0
        self.inputs_recorded = 0
        self.inputs_matched = 0
        self.actions = {}
        self.samples = 0
        self.samples_on_grid = 0
        self.samples_skipped = 0
        self.complete = True
        self.notes = []

    @property
    def max_deviation(self):
        """Largest deviation over all compared topics (dimensionless)."""
        values = [d.max_abs for d in self.deviations.values() if d.count]
        return max(values) if values else math.nan

    @property
    def ok(self):
        """Whether the session re-simulates within the tolerance, events and inputs alike."""
        ev = self.events
        return bool(self.complete and self.samples > 0
                    and all(d.max_abs <= self.tolerance for d in self.deviations.values())
                    and ev.ok_kinds and ev.max_dtau <= self.tolerance
                    and ev.max_dstate <= self.tolerance and self.phase_mismatches == 0
                    and self.inputs_matched == self.inputs_recorded)

    def __str__(self):
        lines = [f're-simulation of {self.path}', f'  {self.description}']
        actions = ', '.join(f'{n} {k}' for k, n in self.actions.items()) or 'none'
        lines.append(f'  inputs fed at their recorded tau: {actions}')
        lines.append(f'  input messages: {self.inputs_recorded} recorded, '
                     f'{self.inputs_matched} matched to an applied disturbance')
        window = self.samples - self.samples_on_grid
        lines.append(f'  samples: {self.samples} compared, {self.samples_on_grid} at their '
                     f'exact tick tau, {window} within their 1 ns stamp window'
                     + (f', {self.samples_skipped} skipped' if self.samples_skipped else ''))
        lines.append('  absolute deviation, dimensionless (section 3):')
        lines.append(f'    {"topic":<24}{"samples":>9}{"max |dev|":>12}{"at tau":>13}  unit')
        for d in self.deviations.values():
            at = f'{d.at_tau:.6g}' if d.max_abs > 0 else '-'
            lines.append(f'    {d.name:<24}{d.count:>9}{d.max_abs:>12.3g}{at:>13}  {d.unit}')
        ev = self.events
        lines.append(f'    {"events: tau":<24}{ev.matched:>9}{ev.max_dtau:>12.3g}'
                     f'{"":>13}  1/omega0')
        lines.append(f'    {"events: state":<24}{ev.matched:>9}{ev.max_dstate:>12.3g}'
                     f'{"":>13}  (as above)')
        lines.append(f'  events: {ev.recorded} recorded, {ev.resimulated} re-simulated, '
                     + ('same kinds in the same order' if ev.ok_kinds
                        else f'DIFFER: {ev.first_mismatch or "counts differ"}'))
        lines.append(f'  phase: {self.phase_mismatches} of {self.phase_compared} samples '
                     'differ')
        for note in self.notes:
            lines.append(f'  note: {note}')
        verdict = 'OK' if self.ok else 'FAILED'
        lines.append(f'  result: {verdict} (tolerance {self.tolerance:g}, dimensionless)')
        return '\n'.join(lines)


def _number(value, name, path):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SessionError(f'{path}: recorded parameter {name} is not a number: {value!r}')
    return float(value)


def _tau_at_start(session):
    value = session.get('tau_at_start')
    if value is None and 'rig' in session:       # batch files keep it in a 'rig' record
        try:
            value = json.loads(session['rig']).get('tau_at_start')
        except (ValueError, AttributeError):
            value = None
    try:
        return float(value) if value is not None else 0.0
    except ValueError:
        return 0.0


class _Sample:
    """One recorded tick: stamp, dimensionless values by field, phase, the taus to sample."""

    __slots__ = ('ns', 'values', 'phase', 'taus', 'on_grid')

    def __init__(self, ns, values, phase, taus, on_grid):
        self.ns, self.values, self.phase, self.taus, self.on_grid = (
            ns, values, phase, taus, on_grid)


class _Batch:
    """Messages of one tick: they share log_time and publish_time."""

    __slots__ = ('key', 'values', 'phase', 'events')

    def __init__(self, key):
        self.key = key
        self.values = {}
        self.phase = None
        self.events = []


class _Resimulation:
    """The rebuilt rig, fed in file order; collects the report."""

    def __init__(self, reader, tolerance):
        path = reader.path
        recorded = reader.parameters
        if not recorded:
            raise SessionError(f'{path}: no recorded parameters (stickslip_ros/parameters '
                               'record): cannot rebuild the rig')
        session = reader.session
        self.report = report = ResimReport(path, tolerance)
        try:
            self.params = Parameters.from_dict(recorded).validate()
            scale_values = {n: _number(recorded.get(n, d), n, path)
                            for n, d in DEFAULT_SCALES.items()}
            self.units = Units(Scales(**scale_values), recorded.get('units', 'dimensionless'))
        except (TypeError, ValueError) as exc:
            raise SessionError(f'{path}: recorded parameters do not make a rig: {exc}') from None
        if any(n not in recorded for n in DEFAULT_SCALES):
            report.notes.append('scales m, k, R_S not all recorded: defaults used')
        size = recorded.get('perturbation_size', 0.0) or 0.0
        self.perturbation = (Perturbation(size=float(size),
                                          seed=int(recorded.get('perturbation_seed', 0)))
                             if size else None)
        self.dtau = None
        self.anchor = 0.0         # tau at which the tick grid starts
        if 'tick_rate' in recorded and 'real_time_factor' in recorded:
            self.dtau = (self.units.omega0 * float(recorded['real_time_factor'])
                         / float(recorded['tick_rate']))
        p, u = self.params, self.units
        report.description = (
            f'rig rebuilt from the recorded parameters: {p.model}, law {p.law} (rho={p.rho:g}, '
            f'D*={p.D_star:g}), mu={p.mu:g}, sigma={p.sigma:g}, D={p.D:g}, v={p.v:.6g}, '
            f'a={p.a:g}, u={p.u:g}, alpha={p.alpha:g}; units {u.system}, omega0={u.omega0:g} '
            f'rad/s, X0={u.x0:g} m' + (f'; tick dtau={self.dtau:g}' if self.dtau else ''))
        self.unit_scale = {'position': u.position(1.0), 'velocity': u.velocity(1.0),
                           'force': u.force(1.0)}

        namespace = session.get('node', '/rig').rstrip('/') or ''
        self.float_topics = {f'{namespace}/{t}': (field, kind) for t, field, kind in FLOAT_TOPICS}
        self.phase_topic = f'{namespace}/phase'
        self.events_topic = f'{namespace}/events'
        self.input_topics = {f'{namespace}/{t}': kind for t, kind in INPUT_TOPICS.items()}
        topics = {c.topic for c in reader.channels}
        self.use_events = self.events_topic in topics
        if not self.use_events:
            report.notes.append(f'no {self.events_topic} in the file: inputs applied at their '
                                'stamped tau (1 ns resolution), parameter changes and resets '
                                'unknown')
        missing = [t for t in self.float_topics if t not in topics]
        if missing:
            report.notes.append(f'not recorded: {", ".join(missing)}')
        for topic, (field, kind) in self.float_topics.items():
            if topic in topics:
                report.deviations[topic] = Deviation(topic, UNIT_NAMES[kind])
        self.wanted = (set(self.float_topics) | set(self.input_topics)
                       | {self.phase_topic, self.events_topic}) & topics

        tau_start = _tau_at_start(session)
        self.active = tau_start == 0.0
        if not self.active:
            report.notes.append(f'recording started at tau={tau_start!r}, not at 0: the state '
                                'then is not in the file; compared from the first reset')
        self.rig = self._integrator(self.params)
        self.node_params = self.params
        self.pending = []
        self.recorded_events = []
        self.resim_events = []
        self.inputs = []          # (kind, ns, values) of the input messages
        self.last_ns = None
        self.stopped = False

    # ------------------------------------------------------------------ reading

    def run(self, reader):
        batch = None
        for m in reader.messages(topics=self.wanted):
            if self.stopped:
                break
            topic = m.topic
            kind = self.input_topics.get(topic)
            if kind is not None:
                self._input(kind, m)
                continue
            key = (m.log_time, m.publish_time)
            if batch is None or batch.key != key:
                self._finish(batch)
                batch = _Batch(key)
            if topic == self.events_topic:
                try:
                    batch.events.append(json.loads(m.message.data))
                except ValueError:
                    self.report.notes.append(f'undecodable event at {m.publish_time} ns')
            elif topic == self.phase_topic:
                batch.phase = m.message.data
            else:
                field, unit = self.float_topics[topic]
                batch.values[field] = m.message.data / self.unit_scale[unit]
        self._finish(batch)
        self._flush()
        self._compare_events()
        self._match_inputs()
        return self.report

    def _input(self, kind, m):
        u, msg = self.units, m.message
        if kind == 'setpoint':
            values = {'velocity': u.to_velocity(msg.data)}
        elif kind == 'impulse':
            values = {'d_xi1_dot': u.to_velocity(msg.x), 'd_xi2_dot': u.to_velocity(msg.y)}
        elif kind == 'displacement':
            values = {'d_xi1': u.to_position(msg.x), 'd_xi2': u.to_position(msg.y)}
        else:
            values = {}
        if self.active:
            self.inputs.append((kind, m.publish_time, values))
        if not self.use_events and self.active:
            tau = m.publish_time * 1e-9 * u.omega0
            self._act({'type': kind, 'tau': tau, **values})

    def _finish(self, batch):
        """Apply a tick's disturbances, then queue its sample."""
        if batch is None or self.stopped:
            return
        for event in batch.events:
            kind = event.get('kind')
            if not self.active:
                if kind != 'reset':
                    continue
                self.active = True
            self.recorded_events.append(event)
            if kind in ('reset', 'model'):
                self._reset(event)
                if self.stopped:
                    return
            elif kind == 'timing':
                self._retime(event)
            elif kind == 'disturbance' and event.get('type') in ACTIONS:
                self._act(event)
        if not batch.values:
            return
        if not self.active:
            self.report.samples_skipped += 1
            return
        ns = batch.key[1]
        if self.last_ns is not None and ns < self.last_ns - 1 and not any(
                e.get('kind') in ('reset', 'model') for e in batch.events):
            self.report.notes.append(
                f'the rig restarted at tau=0 without a reset event at t={self.last_ns / 1e9:g} s '
                '(a model change?): not compared from there on')
            self.report.complete = False
            self.stopped = True
            return
        self.last_ns = ns
        self.pending.append(_Sample(ns, batch.values, batch.phase, *self._taus(ns)))
        if len(self.pending) >= _FLUSH_EVERY:
            self._flush()

    def _taus(self, ns):
        """Return the taus to sample a stamp at: its tick's exact tau, else its stamp window."""
        u = self.units
        tau = ns * 1e-9 * u.omega0
        if self.dtau:
            on_grid = self.anchor + round((tau - self.anchor) / self.dtau) * self.dtau
            if u.stamp_ns(on_grid) == ns:
                return (on_grid,), True
        half = 0.5e-9 * u.omega0
        return (tau - half, tau, tau + half), False

    # ---------------------------------------------------------------- simulating

    def _flush(self, limit=math.inf):
        """Integrate to the pending samples (none beyond ``limit``) and compare them."""
        pending, self.pending = self.pending, []
        if not pending:
            return
        rig = self.rig
        taus = np.array([t for s in pending for t in s.taus])
        taus = np.clip(taus, rig.tau, max(limit, rig.tau))
        # Windows of repeated stamps (a paused rig) overlap: sample each tau once.
        unique, where = np.unique(taus, return_inverse=True)
        events, samples = rig.advance(float(unique[-1]), sample_at=unique)
        self.resim_events.extend(events)
        self._compare(pending, {name: getattr(samples, name)[where]
                                for name in ('tau', 'mode', *STATE_FIELDS)})

    def _compare(self, pending, samples):
        """Compare pending samples with the simulated values at their taus (in order)."""
        report = self.report
        counts = np.array([len(s.taus) for s in pending])
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        grid = counts == 1
        report.samples += len(pending)
        report.samples_on_grid += int(grid.sum())
        mid_tau = samples['tau'][starts + (counts - 1) // 2]
        for topic, deviation in report.deviations.items():
            field = self.float_topics[topic][0]
            simulated = samples[field]
            have = np.array([field in s.values for s in pending])
            recorded = np.array([s.values.get(field, math.nan) for s in pending])
            lo = np.minimum.reduceat(simulated, starts)
            hi = np.maximum.reduceat(simulated, starts)
            # Outside [lo, hi]: on the grid lo == hi, the plain difference.
            dev = np.maximum(0.0, np.maximum(recorded - hi, lo - recorded))
            deviation.add(dev[have], mid_tau[have])
        modes = samples['mode']
        for i, s in enumerate(pending):
            if s.phase is None:
                continue
            report.phase_compared += 1
            window = modes[starts[i]:starts[i] + counts[i]]
            if not any(MODE_NAMES[int(mode)] == s.phase for mode in window):
                report.phase_mismatches += 1

    def _act(self, event):
        """Apply one recorded disturbance at its tau, as the node applied it."""
        kind, tau = event['type'], float(event['tau'])
        self._flush(limit=tau)
        rig = self.rig
        if tau > rig.tau:
            self.resim_events.extend(rig.advance(tau))
        try:
            if kind == 'stop':
                events = rig.stop_mass()
            elif kind == 'impulse':
                events = rig.kick(float(event['d_xi1_dot']), float(event['d_xi2_dot']))
            elif kind == 'displacement':
                events = rig.displace(float(event['d_xi1']), float(event['d_xi2']))
            elif kind == 'setpoint':
                velocity = float(event['velocity'])
                events = rig.set_setpoint(velocity)
                # The node's parameters follow (so a later reset or change uses it).
                self.node_params = self.node_params.replace(setpoint=velocity)
            else:
                # 'changed' is the new parameters' difference to the rig's: together they are
                # exactly the Parameters the node passed.
                new = Parameters.from_dict({**rig.params.as_dict(), **event['changed']})
                events = rig.set_parameters(new)
                self.node_params = new
        except (KeyError, TypeError, ValueError) as exc:
            self.report.notes.append(f'{kind} at tau={tau!r} could not be applied: {exc}')
            self.report.complete = False
            return
        self.resim_events.extend(events)
        self.report.actions[kind] = self.report.actions.get(kind, 0) + 1

    def _reset(self, event):
        """~/reset or a model change: a new rig, in the trivial solution at tau=0."""
        kind = event['kind']
        self._flush()
        if kind == 'model':
            try:
                self.node_params = Parameters.from_dict(event['parameters']).validate()
            except (KeyError, TypeError, ValueError) as exc:
                self.report.notes.append(f'model change could not be applied: {exc}')
                self.report.complete = False
                self.stopped = True
                return
        if 'perturbation' in event:
            # the perturbation in force at the reset (changed since the start, perhaps)
            given = event['perturbation']
            try:
                self.perturbation = None if not given else Perturbation(
                    size=float(given['size']), seed=int(given['seed']))
            except (KeyError, TypeError, ValueError) as exc:
                self.report.notes.append(f'{kind}: unreadable perturbation {given!r}: {exc}')
                self.report.complete = False
        self.rig = self._integrator(self.node_params)
        self.anchor = 0.0
        self.resim_events.append({'kind': kind, 'tau': 0.0,
                                  'state': self.rig.snapshot().as_dict()})
        self.report.actions[kind] = self.report.actions.get(kind, 0) + 1

    def _integrator(self, params):
        """Return a fresh integrator as the node builds it: no energy audit (none is reported)."""
        return HybridIntegrator(params, perturbation=self.perturbation, audit_energy=False)

    def _retime(self, event):
        """Change of tick_rate or real_time_factor: the tick grid starts again at its tau."""
        tau, dtau = float(event['tau']), event.get('dtau')
        self._flush(limit=tau)
        if tau > self.rig.tau:
            self.resim_events.extend(self.rig.advance(tau))
        self.anchor, self.dtau = tau, float(dtau) if dtau else None   # None: stamp windows
        self.resim_events.append({'kind': 'timing', 'tau': self.rig.tau})

    # ---------------------------------------------------------------- comparing

    def _compare_events(self):
        ev = self.report.events
        recorded = self.recorded_events
        simulated = [e if isinstance(e, dict) else e.as_dict() for e in self.resim_events]
        ev.recorded, ev.resimulated = len(recorded), len(simulated)
        for i, (r, s) in enumerate(zip(recorded, simulated)):
            same = r.get('kind') == s.get('kind') and r.get('type') == s.get('type')
            if not same:
                ev.first_mismatch = (f'event {i}: recorded {_describe(r)}, '
                                     f're-simulated {_describe(s)}')
                break
            ev.matched += 1
            ev.max_dtau = max(ev.max_dtau, abs(float(r['tau']) - float(s['tau'])))
            rs, ss = r.get('state') or {}, s.get('state') or {}
            for name in STATE_FIELDS:
                if rs.get(name) is not None and name in ss:
                    ev.max_dstate = max(ev.max_dstate, abs(rs[name] - ss[name]))
        if ev.first_mismatch is None and ev.recorded != ev.resimulated:
            longer, which = ((recorded, 'recorded') if ev.recorded > ev.resimulated
                             else (simulated, 're-simulated'))
            ev.first_mismatch = (f'only {which}: {_describe(longer[ev.matched])}'
                                 + (f' and {len(longer) - ev.matched - 1} more'
                                    if len(longer) - ev.matched > 1 else ''))

    def _match_inputs(self):
        """Match each input message to the disturbance event it caused."""
        report = self.report
        report.inputs_recorded = len(self.inputs)
        if not self.use_events:
            report.inputs_matched = len(self.inputs)     # they were the inputs fed
            return
        applied = [e for e in self.recorded_events
                   if e.get('kind') == 'disturbance' and e.get('type') in ACTIONS]
        used = set()
        for kind, ns, values in self.inputs:
            for j, e in enumerate(applied):
                if j in used or abs(self.units.stamp_ns(float(e['tau'])) - ns) > 1:
                    continue
                if _same_input(kind, values, e):
                    used.add(j)
                    report.inputs_matched += 1
                    break
            else:
                report.notes.append(f'input {kind} {values} stamped {ns} ns matches no '
                                    'applied disturbance')


def _same_input(kind, values, event):
    if kind == 'setpoint' and event.get('type') == 'parameters':
        changed = event.get('changed') or {}
        return 'setpoint' in changed and _close(changed['setpoint'], values['velocity'])
    if event.get('type') != kind:
        return False
    return all(event.get(name) is not None and _close(event[name], value)
               for name, value in values.items())


def _close(a, b):
    return abs(float(a) - float(b)) <= 1e-12 * max(1.0, abs(float(b)))


def _describe(event):
    kind = event.get('kind')
    if event.get('type'):
        kind = f'{kind}/{event["type"]}'
    return f'{kind} at tau={event.get("tau")!r}'


def resimulate(path, recover=False, tolerance=TOLERANCE):
    """
    Re-simulate a session file and return a :class:`ResimReport` (``str()``: a table).

    Raises SessionError (one line) for a file that cannot be read or holds no rig session.
    """
    with SessionReader(path, recover=recover) as reader:
        resim = _Resimulation(reader, tolerance)
        if reader.warning:
            resim.report.notes.append(reader.warning)
        return resim.run(reader)


def main(args=None):
    """Print the re-simulation report of a session: 0 within tolerance, 1 not, 2 bad file."""
    import argparse
    import warnings
    parser = argparse.ArgumentParser(prog='resim', description=__doc__.split('\n')[1])
    parser.add_argument('path', help='session file (.mcap)')
    parser.add_argument('--recover', action='store_true',
                        help='read the complete chunks of a file that was not finalized')
    parser.add_argument('--tolerance', type=float, default=TOLERANCE,
                        help='largest accepted deviation, dimensionless (default 1e-9)')
    options = parser.parse_args(args)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')      # the report carries the warning
            report = resimulate(options.path, recover=options.recover,
                                tolerance=options.tolerance)
    except SessionError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(report)
    return 0 if report.ok else 1


if __name__ == '__main__':
    sys.exit(main())

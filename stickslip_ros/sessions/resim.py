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
Re-simulation of a recorded session through the rig controller, compared message by message.

No ROS graph.  The rig is rebuilt as a :class:`stickslip_ros.rig.controller.RigController`
from the recorded parameters, and the inputs the live rig applied are fed to it again in the
same ticks: each tick's ``~/events`` say what was applied at its start (a disturbance with its
exact dimensionless values, a parameter change, a reset, a model change, a new tick grid, a
pause, a refusal), and its stamp says how far the tick grid advanced.  The controller then
produces the tick's messages with the live node's message builder, and every recorded output
topic is compared with them (:mod:`stickslip_ros.sessions.compare`).

Also checked: each recorded input message matches the event of its application (same topic,
stamp and values), each event of a topic input has its message, the /diagnostics sequence
numbers have no gap, and every tick is on the grid.  A recording started while the rig ran
has no state to start from before its first reset: its ticks there are skipped, and the inputs
applied there are checked against the recorded event of their application alone; every run
from a reset on is re-simulated, however many resets there are.  A file whose writer was
stopped before finishing it (read with ``recover``) may end inside a tick: that tick is compared
only when all its messages are there, else reported as cut off with the input messages of the
end, which is no failure; a chunk lost before the end is one.  A batch session (``stickslip
run``) is re-simulated the same way with its sample grid and disturbances at their exact tau.
"""

import json
import math
import sys
from typing import Optional

from stickslip_ros.core import Parameters, Perturbation, Scales
from stickslip_ros.rig import messages
from stickslip_ros.rig.controller import RigController
from stickslip_ros.rig.events import (DriveLimitsEvent, event_from_dict, event_records,
                                      FaultEvent, InstrumentEvent, ModelEvent, MotionEvent,
                                      RejectedEvent, ResetEvent)
from stickslip_ros.rig.hardware import Joints
from stickslip_ros.rig.measurement import Measurement
from stickslip_ros.rig.ticks import tick_dtau
from stickslip_ros.rig.units import Units
from stickslip_ros.sessions import SessionError, SessionReader
from stickslip_ros.sessions.compare import compare_events, CutOff, ResimReport, TickComparer
from stickslip_ros.sessions.resim_inputs import (describe_event, inputs_of, instrument_specs,
                                                 recorded_number, requested_disturbance)

TOLERANCE = 1e-12
# A batch file's samples lie on t0 + k dt; its metadata says so (sessions.batch_session).
SAMPLE_GRID = 'sample_grid'


class _Resimulation:
    """The rebuilt rig, fed tick by tick in file order; fills the report."""

    def __init__(self, reader: SessionReader, tolerance: float):
        path = reader.path
        recorded = reader.parameters
        if not recorded:
            raise SessionError(f'{path}: no recorded parameters (stickslip_ros/parameters '
                               'record): cannot rebuild the rig')
        session = reader.session
        self.report = report = ResimReport(str(path), tolerance)
        try:
            params = Parameters.from_dict(recorded).validate()
            scales = Scales(*(recorded_number(recorded[n], n, path) for n in ('m', 'k', 'R_S')))
            self.units = Units(scales, recorded.get('units', 'dimensionless'))
            perturbation = Perturbation.from_dict(
                {'size': recorded.get('perturbation_size', 0.0),
                 'seed': recorded.get('perturbation_seed', 0)})
        except (KeyError, TypeError, ValueError) as exc:
            raise SessionError(f'{path}: recorded parameters do not make a rig: {exc}') from None
        self.sample_grid = None
        if SAMPLE_GRID in session:
            grid = json.loads(session[SAMPLE_GRID])
            self.sample_grid = (float(grid['t0']), float(grid['dt']))
            dtau, rate = self.sample_grid[1], 1.0
        else:
            try:
                rate = recorded_number(recorded['tick_rate'], 'tick_rate', path)
                factor = recorded_number(recorded['real_time_factor'], 'real_time_factor', path)
                dtau = tick_dtau(scales.omega0, factor, rate)
            except (KeyError, ValueError) as exc:
                raise SessionError(f'{path}: no tick grid in the file ({exc})') from None
        try:
            instruments = Measurement(self.units, int(recorded.get('instruments_seed', 0)),
                                      instrument_specs(recorded))
        except (TypeError, ValueError) as exc:
            raise SessionError(f'{path}: recorded instruments do not make a rig: {exc}') from None
        # Inputs were judged when they were applied: no limit here.
        self.controller = RigController(params, dtau, rate, perturbation=perturbation,
                                        input_limit=math.inf,
                                        publish_clock=bool(recorded.get('publish_clock', True)),
                                        instruments=instruments,
                                        velocity_limit=recorded_number(
                                            recorded.get('drive_velocity_limit', 0.0),
                                            'drive_velocity_limit', path),
                                        acceleration_limit=recorded_number(
                                            recorded.get('drive_acceleration_limit', 0.0),
                                            'drive_acceleration_limit', path))
        joints = Joints(recorded.get('hw_drive_joint', 'drive'),
                        recorded.get('hw_slider_joint', 'slider'))
        self.builder = messages.MessageBuilder(self.units, joints)
        self.node = session.get('node', messages.NAMESPACE)
        self.comparer = TickComparer(report, self.units, self.node)
        self.names = {t.resolve(self.node): t for t in messages.OUTPUT_TOPICS}
        self.recorded_topics = {c.topic for c in reader.channels}
        self.events_topic = messages.EVENTS_TOPIC.resolve(self.node)
        self.diagnostics_topic = messages.DIAGNOSTICS_TOPIC.resolve(self.node)
        self.input_names = {spec.topic.resolve(self.node): spec
                            for spec in messages.input_topics(joints)}
        p, u = params, self.units
        report.description = (
            f'rig rebuilt from the recorded parameters: {p.model}, law {p.law} (rho={p.rho:g}, '
            f'D*={p.D_star:g}), mu={p.mu:g}, sigma={p.sigma:g}, D={p.D:g}, v={p.v:.6g}, '
            f'a={p.a:g}, u={p.u:g}, alpha={p.alpha:g}; units {u.system}, omega0={u.omega0:g} '
            f'rad/s, X0={u.x0:g} m; ' + ('sample grid' if self.sample_grid else 'tick')
            + f' dtau={dtau:g}')
        tau_start = float(session.get('tau_at_start', '0') or 0.0)
        self.active = tau_start == 0.0
        if not self.active:
            report.notes.append(f'recording started at tau={tau_start!r}, not at 0: the state '
                                'then is not in the file; compared from the first reset')
        self.recorded_events, self.resim_events = [], []
        self.input_messages = []      # (topic, publish_time, message)
        self.expected_inputs = []     # (topic, stamp ns, event)
        # the last /diagnostics sequence number seen (the one before the first recorded)
        first = session.get('diagnostics_sequence_at_start')
        self.diagnostic_sequence = int(first) - 1 if first is not None else None
        self.last_stamp = None
        self.stopped = False

    # ----------------------------------------------------------------- reading

    def run(self, reader: SessionReader) -> ResimReport:
        self._losses(reader)
        batch, key = {}, None
        # Input messages are recorded before the outputs of the tick that applied them: those
        # read after a tick's last output message belong to a later tick.
        batch_inputs = inputs_seen = 0
        for m in reader.messages():
            if self.stopped:
                break
            if m.topic in self.input_names:
                self.input_messages.append((m.topic, m.publish_time, m.message))
                continue
            if m.topic == self.diagnostics_topic:
                self._diagnostics(m.message)
                continue
            if m.topic not in self.names:
                continue
            if (m.log_time, m.publish_time) != key:
                self._tick(batch, key)
                batch, key = {}, (m.log_time, m.publish_time)
                batch_inputs = inputs_seen
            batch.setdefault(m.topic, []).append(m.message)
            inputs_seen = len(self.input_messages)
        if not self.stopped:
            if self.report.cut_off is None:
                self._tick(batch, key)
            else:
                self._last_tick(batch, key, batch_inputs, inputs_seen)
        compare_events(self.report.events, self.recorded_events, self.resim_events)
        self._match_inputs()
        return self.report

    def _losses(self, reader: SessionReader) -> None:
        """Fail on chunks lost inside the session; note where an unfinished file ends."""
        report = self.report
        for lost in reader.skipped:
            if reader.finalized or lost in reader.skipped_inside:
                report.complete = False
                report.notes.append(f'{lost.describe()}: the ticks in it are not in the file')
        if reader.recover and not reader.finalized:
            # The writer was stopped before the summary: the last tick may be cut off.
            report.cut_off = CutOff()

    def _last_tick(self, batch: dict, key, first_input: int, after_outputs: int) -> None:
        """Run the last tick of an unfinished file: compared if whole, else counted cut off."""
        cut = self.report.cut_off
        if batch and not self._tick(batch, key, last=first_input < after_outputs):
            cut.ticks += 1
            cut.messages += sum(len(v) for v in batch.values())
            after_outputs = first_input
        # Inputs recorded after the last whole tick: the rest of their tick is not in the file.
        cut.inputs = len(self.input_messages) - after_outputs
        del self.input_messages[after_outputs:]

    def _diagnostics(self, array):
        report = self.report
        report.diagnostics += 1
        for status in array.status:
            values = {kv.key: kv.value for kv in status.values}
            if 'sequence' not in values:
                continue
            sequence = int(values['sequence'])
            if self.diagnostic_sequence is not None and sequence > self.diagnostic_sequence + 1:
                report.diagnostics_missing += sequence - self.diagnostic_sequence - 1
            self.diagnostic_sequence = sequence

    def _tick(self, batch: dict, key, last: Optional[bool] = None) -> bool:
        """
        Feed one recorded tick's inputs, run the tick, compare its messages; return True.

        ``last``: not None for the last tick of an unfinished file, which may be cut off (True:
        input messages of it were read, so it has an events message).  That tick is compared
        only when it holds every message the re-simulation makes for it; else nothing of it
        is taken in and False is returned.
        """
        if not batch:
            return True
        batch = dict(batch)
        recorded_events = batch.pop(self.events_topic, [])
        events = []
        for msg in recorded_events:
            try:
                events.extend(event_from_dict(r) for r in event_records(msg.data))
            except ValueError as exc:
                self.report.notes.append(f'undecodable event at {key[1]} ns: {exc}')
                self.report.complete = False
        restarts = [isinstance(e, (ResetEvent, ModelEvent)) for e in events]
        activated, before_reset = False, []
        if not self.active:
            first = restarts.index(True) if any(restarts) else len(events)
            if last is not None and first == len(events):
                return False      # not re-simulated: whether it is whole cannot be told
            # No state to re-simulate from: the inputs are checked against their events.
            before_reset, events = events[:first], events[first:]
            if not events:
                self._recorded_inputs(before_reset)
                self.report.samples_skipped += 1
                return True
            activated = True
        stamp_ns = key[1]
        if self.last_stamp is not None and stamp_ns < self.last_stamp and not any(restarts):
            if last is not None:
                return False      # the reset event that explains it may be what is cut off
            self.report.notes.append(
                f'the rig restarted at tau=0 without a reset event at t={self.last_stamp / 1e9:g}'
                ' s (a model change?): not compared from there on')
            self.report.complete = False
            self.stopped = True
            return True
        controller = self.controller
        inputs, actions = [], []
        for event in events:
            items = inputs_of(event)
            if items:
                actions.append(event.info['type'] if isinstance(event, MotionEvent)
                               else event.kind)
            inputs.extend(items)
        with controller.lock:
            if self.sample_grid is None:
                for item in inputs:
                    controller.submit(item)
                result = controller.tick(while_paused=True,
                                         until=stamp_ns * 1e-9 * self.units.omega0)
                tau = controller.grid.tau(controller.index)
                on_grid = (self.units.stamp_ns(tau) == stamp_ns
                           or any(isinstance(e, FaultEvent) for e in events))
            else:
                result, on_grid = self._batch_tick(stamp_ns, events, inputs, bool(batch))
        if last is not None and not self._whole(batch, recorded_events, result, last):
            return False
        if activated:
            self.active = True
        self._recorded_inputs(before_reset)
        self.last_stamp = stamp_ns
        for name in actions:
            self.report.actions[name] = self.report.actions.get(name, 0) + 1
        recorded = [e.as_dict() for e in events]
        simulated = [e.as_dict() for e in result.events]
        if activated and simulated:
            # The state before the first reset of a late recording is not in the file.
            for name in ('tau_before', 'mode_before'):
                simulated[0][name] = recorded[0].get(name)
        self.recorded_events.extend(recorded)
        self.resim_events.extend(simulated)
        for event in result.events:
            topic = getattr(event, 'input_topic', None)
            if topic:
                self.expected_inputs.append((topic, self.units.stamp_ns(event.tau), event))
        if not batch:            # a batch file's event at its own tau: no sample
            return True
        self.report.samples += 1
        self.report.samples_on_grid += bool(on_grid)
        if result.snapshot is None:
            self.report.notes.append(f'no state re-simulated at {stamp_ns} ns (a fault)')
            return True
        simulated = self.builder.tick(result.snapshot, controller.params, (),
                                      clock=controller.publish_clock, measured=result.measured)
        self.comparer.compare(batch, simulated, result.tau)
        return True

    def _whole(self, batch, recorded_events, result, has_inputs) -> bool:
        """Return whether a tick's recorded messages are all that the rig published for it."""
        if has_inputs and not recorded_events:
            return False          # an applied input is always followed by its event
        if result.snapshot is None:
            return True           # a fault: no state, nothing more to expect
        made = {}
        for topic, _ in self.builder.tick(result.snapshot, self.controller.params,
                                          result.events, clock=self.controller.publish_clock,
                                          measured=result.measured):
            name = topic.resolve(self.node)
            made[name] = made.get(name, 0) + 1
        have = {name: len(msgs) for name, msgs in batch.items()}
        have[self.events_topic] = len(recorded_events)
        return all(have.get(name, 0) >= n for name, n in made.items()
                   if name in self.recorded_topics)

    def _batch_tick(self, stamp_ns, events, inputs, sample):
        """Run a batch file's tick: inputs at their events' exact tau, samples on t0 + k dt."""
        controller = self.controller
        results = []
        if inputs:
            results.append(controller.tick(to=min(e.tau for e in events)))
            for item in inputs:
                controller.submit(item)
            results.append(controller.tick(0))
        on_grid = True
        if sample:
            t0, dt = self.sample_grid
            tau = t0 + dt * round((stamp_ns * 1e-9 * self.units.omega0 - t0) / dt)
            results.append(controller.tick(to=tau))
            on_grid = self.units.stamp_ns(tau) == stamp_ns
        elif not inputs:
            results.append(controller.tick(to=max(e.tau for e in events)))
        result = results[-1]
        result.events = [e for r in results for e in r.events]
        return result, on_grid

    # ---------------------------------------------------------------- inputs

    def _recorded_inputs(self, events) -> None:
        """
        Take in the events before the first reset of a late recording, not re-simulated.

        Their input messages are expected; the instruments' and the drive limits' changes are
        put in force (the run from the reset measures and limits with them).
        """
        controller = self.controller
        for event in events:
            if isinstance(event, InstrumentEvent) and controller.instruments is not None:
                controller.instruments.configure(event.quantity, controller.tau, event.changed)
            elif isinstance(event, DriveLimitsEvent):
                controller.velocity_limit = event.velocity_limit
                controller.acceleration_limit = event.acceleration_limit
        for event in events:
            topic = getattr(event, 'input_topic', None)
            if topic:
                self.expected_inputs.append((topic, self.units.stamp_ns(event.tau), event))
                self.report.inputs_before_first_reset += 1

    def _match_inputs(self) -> None:
        """Match each recorded input message to the event of its application."""
        report = self.report
        report.inputs_recorded = len(self.input_messages) + (
            report.cut_off.inputs if report.cut_off else 0)
        unmatched = list(self.input_messages)
        for topic, stamp_ns, event in self.expected_inputs:
            full = messages.Topic(topic, None, '', '').resolve(self.node)
            for i, (name, ns, msg) in enumerate(unmatched):
                if name == full and abs(ns - stamp_ns) <= 1 and self._same(event, name, msg):
                    del unmatched[i]
                    report.inputs_matched += 1
                    break
            else:
                report.notes.append(f'{describe_event(event)} from {topic}: its input message is '
                                    'not in the file')
                report.complete = False
        for name, ns, msg in unmatched:
            report.notes.append(f'input message on {name} stamped {ns} ns matches no applied '
                                'or refused input')

    def _same(self, event, name, msg) -> bool:
        if isinstance(event, RejectedEvent):
            return True
        disturbance = self.input_names[name].convert(msg, self.units)
        if isinstance(disturbance, str):
            return False
        expected = requested_disturbance(event).info()
        return all(math.isclose(value, expected[k], rel_tol=1e-12, abs_tol=1e-15)
                   for k, value in disturbance.info().items())


def resimulate(path, recover: bool = False, tolerance: float = TOLERANCE) -> ResimReport:
    """
    Re-simulate a session file and return its :class:`ResimReport` (``str()``: a table).

    Raises SessionError (one line) for a file that cannot be read or holds no rig session.
    """
    # What a recovered file lacks is in the report's notes, not in a Python warning.
    with SessionReader(path, recover=recover, warn=False) as reader:
        resim = _Resimulation(reader, tolerance)
        if reader.warning:
            resim.report.notes.append(reader.warning)
        return resim.run(reader)


def main(args=None) -> int:
    """Print the re-simulation report of a session: 0 within tolerance, 1 not, 2 bad file."""
    import argparse
    parser = argparse.ArgumentParser(prog='resim', description=__doc__.split('\n')[1])
    parser.add_argument('path', help='session file (.mcap)')
    parser.add_argument('--recover', action='store_true',
                        help='read the complete chunks of a file that was not finalized')
    parser.add_argument('--tolerance', type=float, default=TOLERANCE,
                        help=f'largest accepted deviation, dimensionless (default {TOLERANCE:g})')
    options = parser.parse_args(args)
    try:
        report = resimulate(options.path, recover=options.recover, tolerance=options.tolerance)
    except SessionError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(report)
    return 0 if report.ok else 1


if __name__ == '__main__':
    sys.exit(main())

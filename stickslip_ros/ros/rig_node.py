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
The ROS 2 node ``rig``: the friction rig of the paper as a real-time virtual device.

ROS plumbing only.  What an input means, the tick grid and the node-level events live in
:class:`stickslip_ros.rig.controller.RigController`; the tick thread in
:class:`stickslip_ros.rig.realtime.TickLoop`; the messages in :mod:`stickslip_ros.rig.messages`.
This node declares the parameters, turns topics, services and parameter changes into the
controller's inputs, publishes and records each tick, and reports /diagnostics.

The executor thread never waits for the tick thread longer than ``SERVICE_WAIT_S``: the input
topics' messages are taken by a thread of their own (:mod:`stickslip_ros.ros.rig_inputs`) into
the controller's queue, and a service that must see its effect takes the controller's lock
with that timeout.
"""

import collections
import contextlib
import functools
import threading
import time

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.core import Parameters, Scales, warm_up
from stickslip_ros.rig import limits, messages
from stickslip_ros.rig.controller import realtime_reason, RigController
from stickslip_ros.rig.hardware import Joints
from stickslip_ros.rig.health import Health
from stickslip_ros.rig.inputs import (Pause, Reset, SetDriveLimits, SetParameters,
                                      SetPerturbation, SetPublishClock, SetTiming)
from stickslip_ros.rig.measurement import Measurement
from stickslip_ros.rig.messages import MessageBuilder, OutgoingMessage
from stickslip_ros.rig.narration import Narrator
from stickslip_ros.rig.outbox import Outbox
from stickslip_ros.rig.realtime import TickLoop
from stickslip_ros.rig.ticks import tick_dtau
from stickslip_ros.rig.units import Units
from stickslip_ros.ros import fast_rcl, rig_instruments, rig_parameters as rp
from stickslip_ros.ros.rig_diagnostics import diagnostics
from stickslip_ros.ros.rig_inputs import InputTopics
from stickslip_ros.ros.rig_recording import default_record_path, SessionRecording
from stickslip_ros.sessions import check_record_path, serialize

DIAGNOSTICS_PERIOD_S = 1.0
SERVICE_WAIT_S = 0.5       # longest a service waits for the tick thread
COMPILE_NOTICE_S = 2.0     # a core not ready by then is compiling: say so
SERVICE_DEPTH = 1000       # requests a service queues (as rclpy's parameter services do)
INPUT_SHARE = 0.3          # share of a tick's period for applying inputs
OUTPUTS = frozenset(messages.OUTPUT_TOPICS)


def qos_profile(kind):
    """
    Return a new rclpy QoS profile for a topic class (``stickslip_ros.rig.messages.QOS``).

    A new profile per endpoint: QoS overrides modify it.
    """
    qos = messages.QOS[kind]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
                      reliability=ReliabilityPolicy.get_from_short_key(qos.reliability),
                      durability=DurabilityPolicy.get_from_short_key(qos.durability))


class StartupError(Exception):
    """A parameter the rig cannot start with (one line: the parameter and the reason)."""


class RigNode(Node):
    """The virtual friction rig: publishes its state every tick, takes drive and disturbances."""

    def __init__(self, **kwargs):
        super().__init__('rig', **kwargs)
        for name, default, descriptor in rp.descriptors():
            self.declare_parameter(name, default, descriptor)
        value = self._value
        try:
            self._params = Parameters.from_dict(
                {n: value(n) for n in rp.MODEL_FIELDS}).validate()
            self._scales = Scales(*(value(n) for n in rp.SCALE_FIELDS))
            self._units = Units(self._scales, value('units'))
            dtau = tick_dtau(self._scales.omega0, value('real_time_factor'), value('tick_rate'))
            instruments = Measurement(self._units, value(rig_instruments.SEED),
                                      rig_instruments.specs(value))
        except (TypeError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        reason = (Joints(value('hw_drive_joint'), value('hw_slider_joint')).refusal()
                  or limits.reason({}, self._params, value))
        if reason:
            raise StartupError(reason)
        reason = realtime_reason(self._params, dtau * value('tick_rate'))
        if reason:
            raise StartupError(reason)
        # the compiled core ready (compiled, or loaded from its disk cache) before the rig's
        # first integrator and its first tick: no tick compiles.  Loading takes well under
        # COMPILE_NOTICE_S; past it, the core is being compiled and the log says so.
        notice = threading.Timer(COMPILE_NOTICE_S, lambda: self.get_logger().info(
            'compiling the core with numba: once per install, about half a minute; later '
            'starts load it from disk'))
        notice.daemon = True
        notice.start()
        try:
            ready = warm_up()
        finally:
            notice.cancel()
        self.controller = RigController(
            self._params, dtau, value('tick_rate'),
            perturbation=rp.perturbation_of(value('perturbation_size'),
                                            value('perturbation_seed')),
            paused=value('start_paused'), input_limit=value('input_limit'),
            input_share=INPUT_SHARE, publish_clock=value('publish_clock'),
            instruments=instruments, velocity_limit=value(limits.VELOCITY_LIMIT),
            acceleration_limit=value(limits.ACCELERATION_LIMIT))
        self._joints = Joints(value('hw_drive_joint'), value('hw_slider_joint'))
        self._builder = MessageBuilder(self._units, self._joints)
        self._narrator = Narrator(self._units)
        self._health = Health(DIAGNOSTICS_PERIOD_S)
        self._counts = collections.Counter()    # the node's own: parameters, lost, malformed
        self._request = None                    # (Candidate, reason) of the set in progress
        self._internal = False                  # a set of the node's own (mirrors)
        # Lines of every thread are written by a thread of their own (and go to rosout).
        self._log_writer = fast_rcl.LogWriter(self._live_logger)
        self._recording = SessionRecording(self._holding_rig, self._log)
        self._last_snapshot = None
        self._diagnostics_count = 0
        self._named = 1                         # nodes of this name on the graph, last seen
        self._setpoint_to_mirror = None         # the last setpoint queued, for the parameter
        self._setpoint_guard = self.create_guard_condition(self._mirror_setpoint)

        self.add_pre_set_parameters_callback(self._complete_request)
        self.add_on_set_parameters_callback(self._validate_request)
        self.add_post_set_parameters_callback(self._apply_request)
        self._create_interfaces()
        self._outbox = Outbox(self._publish, on_error=lambda exc: self._log(
            'error', f'publishing failed: {exc!r}'), priority=value('realtime_priority'))
        # Foxglove: the same topics, inputs, parameters and services over a WebSocket.
        self.foxglove = None
        if value('foxglove'):
            from stickslip_ros.ros.foxglove_bridge import FoxgloveBridge   # the SDK when on
            self.foxglove = FoxgloveBridge.start(self, self._units, self._log)
            self._flush_log()       # where it serves, or why not, before 'rig running'
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=steady)
        if value('record'):
            self._start_recording()
        self._loop = TickLoop(self.controller, value('tick_rate'), self._on_tick, self._log,
                              priority=value('realtime_priority'))
        self._loop.start()
        self._inputs.start()
        p, s = self._params, self._scales
        self.get_logger().info(
            f'rig running: law {p.law} (rho={p.rho}, D*={p.D_star}), mu={p.mu}, sigma={p.sigma}, '
            f'D={p.D}, v={p.v:.6g}, a={p.a}, u={p.u}, alpha={p.alpha}; omega0={s.omega0:.6g} '
            f'rad/s, X0={s.X0:.6g} m; {value("tick_rate"):g} Hz ticks, real_time_factor '
            f'{value("real_time_factor"):g}, units {self._units.system}'
            + (', paused' if self.controller.paused else '')
            + (f'; compiled core ready in {ready:.2f} s' if ready is not None
               else '; numpy core (numba not available)'))

    def _value(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------ setup

    def _create_interfaces(self):
        options = QoSOverridingOptions.with_default_policies
        # A topic no subscription reads is neither built nor handed to DDS: its messages
        # would go nowhere (volatile: a later subscriber gets none of them).  DDS's matched
        # events keep the set; diagnostics (1 Hz) always go out.
        lazy = (messages.STATE, messages.EVENTS, messages.SENSOR_DATA)
        self._unread = {t for t in messages.OUTPUT_TOPICS if t.qos in lazy}
        self._pubs = {}
        for t in messages.OUTPUT_TOPICS:
            # No default (incompatible QoS / type) handlers: the subscriber's side reports
            # those, and each handler is an entity every executor wake-up walks in Python.
            events = PublisherEventCallbacks(
                matched=(functools.partial(self._on_matched, t) if t.qos in lazy else None),
                use_default_callbacks=False)
            self._pubs[t] = self.create_publisher(t.type, t.name, qos_profile(t.qos),
                                                  event_callbacks=events,
                                                  qos_overriding_options=options())
        # Writes with the interpreter lock released: a dead or slow reader's cost in DDS is
        # not taken from the tick thread.
        self._senders = {t: fast_rcl.serialized_sender(p) for t, p in self._pubs.items()}
        self._inputs = InputTopics(self, self.controller, self._units, self._counts,
                                   functools.partial(qos_profile, messages.INPUT), options,
                                   self._setpoint_queued,
                                   priority=self._value('realtime_priority'),
                                   specs=messages.input_topics(self._joints))
        # Deep request queues: a burst of calls is answered, not dropped by DDS.
        services = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_DEPTH,
                              reliability=ReliabilityPolicy.RELIABLE)
        self.create_service(Trigger, '~/reset', self._on_reset, qos_profile=services)
        self.create_service(SetBool, '~/pause', self._on_pause, qos_profile=services)
        self.create_service(Trigger, '~/step', self._on_step, qos_profile=services)
        self.create_service(SetBool, '~/record', self._on_record, qos_profile=services)

    def _log(self, level, text):
        """Log a line from any thread (the log thread writes it)."""
        self._log_writer.put(((level, text),))

    def _live_logger(self):
        """Return the node's logger; once the context is shut down, one without rosout."""
        if self.context.ok():
            return self.get_logger()
        # After SIGINT the rosout publisher is gone and rcl would report every line.
        return rclpy.logging.get_logger(f'{self.get_name()}_shutdown')

    def _flush_log(self):
        self._log_writer.flush()

    # -------------------------------------------------------------- parameters

    def _refused(self, reason):
        self._counts['parameters_rejected'] += 1
        self.get_logger().warning(f'parameter change refused: {reason}')

    def _complete_request(self, parameters):
        """Pre-set: complete the request and build its one candidate (or its refusal)."""
        if self._internal:
            return parameters
        out = rp.complete(parameters, self._params)
        self._request = None
        for p in out:
            # rclpy refuses these itself before on-set (an undeclared name, a descriptor's
            # type, read-only or range): counted here, once
            reason = (rp.descriptor_reason(p) if self.has_parameter(p.name)
                      else f'{p.name} is not a parameter of the rig')
            if reason:
                self._refused(reason)
                return out
        try:
            request = rp.candidate(out, self._params, self._value)
            reason = self._candidate_reason(request)
        except ValueError as exc:
            request, reason = None, str(exc)
        self._request = (request, reason)
        return out

    def _candidate_reason(self, request):
        """Return why the rig cannot take a (valid) candidate now: real time, record path."""
        settings = request.settings
        reason = (rig_instruments.reason(settings, self._value)
                  or limits.reason(settings, request.params, self._value))
        if reason:
            return reason
        if request.model_changed or 'real_time_factor' in settings:
            factor = settings.get('real_time_factor', self._value('real_time_factor'))
            reason = realtime_reason(request.params, self._scales.omega0 * factor)
            if reason:
                return reason
        path = settings.get('record_path')
        if settings.get('record') and not self._recording.active:
            path = path or self._value('record_path') or default_record_path()
        if path == self._recording.path and self._recording.active:
            return None     # the file being recorded
        why = check_record_path(path) if path else None
        return f'cannot record to {path}: {why}' if why else None

    def _validate_request(self, parameters):
        """On-set: accept or refuse the request's candidate; nothing changes if refused."""
        if self._internal or self._request is None:
            return SetParametersResult(successful=True)
        request, reason = self._request
        if reason is not None:
            self._refused(reason)
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_request(self, parameters):
        """Post-set: hand the candidate to the rig (applied at the next tick)."""
        if self._internal or self._request is None:
            return
        request, _ = self._request
        self._request = None
        settings = request.settings
        if request.params != self._params:
            if request.params.v != self._params.v:
                self.get_logger().info('v is the drive velocity at tau=0: takes effect at '
                                       '~/reset')
            self._params = request.params
            self.controller.submit(SetParameters(request.params))
        if 'tick_rate' in settings or 'real_time_factor' in settings:
            rate, factor = self._value('tick_rate'), self._value('real_time_factor')
            self.controller.submit(SetTiming(tick_dtau(self._scales.omega0, factor, rate),
                                             rate, factor))
        if request.perturbation_changed:
            self.controller.submit(SetPerturbation(request.perturbation))
            self.get_logger().info('perturbation changed: takes effect at the next ~/reset')
        if 'publish_clock' in settings:
            self.controller.submit(SetPublishClock(settings['publish_clock']))
        if 'input_limit' in settings:
            self.controller.input_limit = settings['input_limit']
        for item in rig_instruments.inputs(settings):
            self.controller.submit(item)
        if limits.VELOCITY_LIMIT in settings or limits.ACCELERATION_LIMIT in settings:
            self.controller.submit(SetDriveLimits(self._value(limits.VELOCITY_LIMIT),
                                                  self._value(limits.ACCELERATION_LIMIT)))
        if 'record' in settings:
            if settings['record']:
                self._start_recording()
            else:
                self._stop_recording()

    def _mirror(self, name, value):
        """Set a parameter to what the rig already does (no input of its own)."""
        self._internal = True
        try:
            self.set_parameters([Parameter(name, value=value)])
        finally:
            self._internal = False

    # ------------------------------------------------------------------ inputs

    def _setpoint_queued(self, velocity):
        """Have the executor show the setpoint in the parameter (any thread)."""
        velocity = limits.limited(velocity, self.controller.velocity_limit)
        if self._setpoint_to_mirror is None and velocity == self._params.setpoint:
            return      # ros2_control sends the same command every cycle: nothing to show
        self._setpoint_to_mirror = velocity
        self._setpoint_guard.trigger()

    def _mirror_setpoint(self):
        """`setpoint` shows what the drive heads for once the queued input is applied."""
        velocity, self._setpoint_to_mirror = self._setpoint_to_mirror, None
        if velocity is not None:
            self._params = self._params.replace(setpoint=velocity)
            self._mirror('setpoint', velocity)

    # ---------------------------------------------------------------- services

    def _with_rig(self, response, action):
        """
        Run ``action()`` holding the rig, or answer busy after SERVICE_WAIT_S.

        The answer comes after the tick's messages are published, so that a lockstep client
        has the state of its step when the step returns.
        """
        if not self.controller.lock.acquire(timeout=SERVICE_WAIT_S):
            response.success = False
            response.message = (f'rig busy: a tick has held it for over {SERVICE_WAIT_S} '
                                'seconds; try again')
            return response
        try:
            self._inputs.take()     # what was sent before the call applies before it
            response = action()
        finally:
            self.controller.lock.release()
        self._outbox.flush(SERVICE_WAIT_S)
        return response

    @contextlib.contextmanager
    def _holding_rig(self):
        """
        Hold the rig between two ticks, so that a tick is recorded whole or not at all.

        If a tick holds it for over SERVICE_WAIT_S, go on without: a shutdown or a stop of
        the recording must not wait for a tick that may never end.
        """
        held = self.controller.lock.acquire(timeout=SERVICE_WAIT_S)
        try:
            yield
        finally:
            if held:
                self.controller.lock.release()

    def _answer(self, response, success, tau):
        response.success = success
        response.message = f'tau={tau:.12g}'
        return response

    def _on_reset(self, request, response):
        runs = self.controller.runs

        def reset():
            self.controller.submit(Reset())
            self._on_tick(self.controller.tick(0, all_queued=True))
            response.success = self.controller.runs > runs
            response.message = f'reset to tau=0; now tau={self.controller.tau:.12g}'
            return response
        response = self._with_rig(response, reset)
        if response.success:
            self._params = self._params.replace(setpoint=self.controller.start_setpoint)
            self._mirror('setpoint', self.controller.start_setpoint)
        return response

    def _on_pause(self, request, response):
        def pause():
            self.controller.submit(Pause(bool(request.data)))
            self._on_tick(self.controller.tick(0, all_queued=True))
            return self._answer(response, self.controller.paused == request.data,
                                self.controller.tau)
        return self._with_rig(response, pause)

    def _on_step(self, request, response):
        def step():
            if not self.controller.paused:
                response.success = False
                response.message = 'not paused: ~/step advances one tick only while paused'
                return response
            result = self.controller.tick(1, while_paused=True, all_queued=True)
            self._on_tick(result)
            return self._answer(response, result.snapshot is not None, result.tau)
        return self._with_rig(response, step)

    def _on_record(self, request, response):
        # Through the parameter so that `record` shows the state.
        result = self.set_parameters([Parameter('record', value=bool(request.data))])[0]
        response.success = result.successful and self._recording.active == request.data
        if response.success:
            response.message = self._recording.path
        elif not result.successful:
            response.message = result.reason
        else:       # the recorder could not open its file (the parameter reads false again)
            response.message = self._recording.last_error or 'the recording did not start'
        return response

    # ------------------------------------------------------------------- ticks

    def _on_tick(self, result):
        """Publish and record one tick (called under the controller's lock)."""
        if result.timing is not None:
            self._loop.retime(result.timing.tick_rate)
        if (result.events and messages.EVENTS_TOPIC in self._unread
                and self._pubs[messages.EVENTS_TOPIC].get_subscription_count()):
            # DDS has matched a reader the executor has not told of yet: a client that
            # subscribes and at once sends an input still gets that input's event.
            self._unread.discard(messages.EVENTS_TOPIC)
        if result.snapshot is None:
            out = ([(messages.EVENTS_TOPIC, self._builder.events(result.events))]
                   if result.events else [])
        else:
            self._last_snapshot = result.snapshot
            out = self._builder.tick(result.snapshot, self.controller.params, result.events,
                                     clock=self.controller.publish_clock, only=self._read(),
                                     measured=result.measured)
        # Serialized once: DDS, the recording and Foxglove take the same bytes.
        wire = [OutgoingMessage(topic, msg, serialize(msg)) for topic, msg in out]
        # DDS publishing on a thread of its own: a dead or slow subscriber costs the tick
        # nothing (a tick's state may be dropped there when far behind; events never are).
        # A tick with nothing anyone reads on DDS does not wake that thread.
        unread = self._unread
        dds = [w for w in wire if w.topic not in unread]
        if dds:
            self._outbox.put(dds, keep=bool(result.events))
        if self.foxglove is not None and (wire or result.applied or result.events):
            self.foxglove.tick(result, wire)
        self._recording.record_tick(result.applied, wire, time.time_ns(),
                                    self._units.stamp_ns(result.tau), self._name_and_type,
                                    self._units.stamp_ns)
        lines = self._narrator.lines(result.events)
        if lines:
            self._log_writer.put(lines)

    def _read(self):
        """Return the topics someone reads (DDS, Foxglove), or None: all (a recording)."""
        if self._recording.active:
            return None
        read = OUTPUTS - self._unread
        if self.foxglove is not None:
            read |= self.foxglove.read()
        return read

    def _publish(self, wire):
        senders = self._senders
        for w in wire:
            senders[w.topic](w.data)

    def _on_matched(self, topic, info):
        if info.current_count > 0:
            self._unread.discard(topic)
        else:
            self._unread.add(topic)

    # ------------------------------------------------------------- diagnostics

    def _publish_diagnostics(self):
        loop = self._loop
        window, total = loop.stats.window(), loop.stats.total()
        assessment = self._health.assess(window, time.monotonic_ns(), loop.last_tick_ns,
                                         self.controller.tau_advanced, self._scales.omega0,
                                         self.controller.paused, self.controller.tick_rate)
        if assessment.message:
            self._log(*assessment.message)
        self._check_recorder()
        counts = {**self.controller.counts, **self._counts,
                  'ticks_unpublished': self._outbox.dropped,
                  'foxglove_ticks_unpublished': (self.foxglove.dropped
                                                 if self.foxglove is not None else 0),
                  'publish_backlog': self._outbox.backlog}
        sim_ns = self._units.stamp_ns(self.controller.tau)
        array = diagnostics(self.get_name(), self._diagnostics_count, sim_ns, window, total,
                            assessment, self.controller, self._last_snapshot, counts,
                            self._recording.diagnostics(), self._value('tick_rate'),
                            self._value('real_time_factor'))
        wire = [OutgoingMessage(messages.DIAGNOSTICS_TOPIC, array, serialize(array))]
        self._publish(wire)
        if self.foxglove is not None:
            self.foxglove.publish(wire, self.controller.tau)
        self._recording.record_tick((), wire, time.time_ns(), sim_ns, self._name_and_type,
                                    self._units.stamp_ns)
        self._diagnostics_count += 1
        if self._diagnostics_count >= 2:   # discovery has had a second
            self._warn_if_named_twice()
        self._flush_log()

    def _warn_if_named_twice(self):
        """Warn when more nodes share this rig's name than at the last look (a later twin)."""
        me = (self.get_name(), self.get_namespace())
        count = sum(1 for n in self.get_node_names_and_namespaces() if n == me)
        warned, self._named = self._named, count
        if count > max(1, warned):
            self.get_logger().warning(
                f'{count} nodes named {self.get_fully_qualified_name()} on this graph: their '
                'topics, services and parameters mix; give this rig another name '
                '(--ros-args -r __node:=NAME) or namespace')

    # --------------------------------------------------------------- recording

    def _check_recorder(self):
        """Stop a recorder that failed while recording (disk full); `record` reads false."""
        if self._recording.failed:
            self._stop_recording()

    def _start_recording(self):
        path = self._value('record_path') or default_record_path()
        channels = [(pub.topic_name, topic.type, pub.qos_profile)
                    for topic, pub in self._pubs.items()]
        channels += [(sub.topic_name, sub.msg_type, sub.qos_profile)
                     for sub in self._inputs.subscriptions.values()]
        if not self._recording.start(path, self._session_metadata(), channels,
                                     self._value('record_queue_size')):
            self._mirror('record', False)
        self._flush_log()

    def _stop_recording(self, between_ticks=True):
        self._recording.stop(between_ticks)
        self._flush_log()
        if self.context.ok() and self._value('record'):
            self._mirror('record', False)

    def _session_metadata(self):
        return messages.session_metadata(
            {name: self._value(name) for name in rp.PARAMETERS}, self._params, self._scales,
            self._units, self.get_fully_qualified_name(), self.controller.tau,
            'log time = wall time of publish/receipt; publish time = simulation time',
            diagnostics_sequence=self._diagnostics_count)

    def _name_and_type(self, topic):
        """Return the full name and type of a Topic, or of an input's Source topic."""
        if isinstance(topic, str):
            sub = self._inputs.by_topic[topic]
            return sub.topic_name, sub.msg_type
        return self._pubs[topic].topic_name, topic.type

    # ----------------------------------------------------------------- teardown

    def destroy_node(self):
        """Stop the tick thread and finalize the recording, then destroy the node."""
        if not self._inputs.stop(timeout=1.0):
            self.get_logger().error('the input thread did not stop within 1 s')
        # A stuck tick (it holds the rig) costs the shutdown SERVICE_WAIT_S once, not again
        # for the recording, which is then finalized without it.
        ticks_stopped = self._loop.stop(timeout=SERVICE_WAIT_S)
        if not ticks_stopped:
            self.get_logger().error(f'the tick thread did not stop within {SERVICE_WAIT_S} s')
        self._outbox.close(timeout=1.0)
        if self.foxglove is not None:
            self.foxglove.close()
        self._stop_recording(between_ticks=ticks_stopped)
        self._log_writer.close()
        return super().destroy_node()

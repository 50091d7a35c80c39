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
The rig node as the driver of the rig's device process (``rig -- --device``; a first version).

The device (:mod:`stickslip_ros.rig.device` running :mod:`stickslip_ros.ros.rig_firmware`)
ticks the controller and serializes each tick's messages in an interpreter of its own.  This
node is plain public rclpy: it starts the device, publishes the bytes each tick sends
(``Publisher.publish`` takes serialized bytes), hands the input topics' messages (raw
subscriptions, decoded strictly here) to the device, answers ``~/reset``, ``~/pause`` and
``~/step`` through it, reports /diagnostics from the device's figures, stops the device on
shutdown and says so when it dies (one log line; /diagnostics an error from then on).

With ``foxglove`` on, the node serves Foxglove
(:class:`stickslip_ros.ros.foxglove_bridge.FoxgloveBridge`) from the same bytes.

With ``record`` on at the start (``-- --record [PATH]``), the node records the session
(:class:`stickslip_ros.ros.rig_recording.RecordingSink`) from the same bytes, each tick whole,
and finalizes it at shutdown.

The device builds only the topics someone reads: those a DDS subscription matches (the
publishers' matched events), ``~/events`` and /diagnostics always, every topic while Foxglove
serves or a recording runs.

Parameter changes take the in-process node's pipeline
(:class:`stickslip_ros.ros.rig_parameter_handler.ParameterHandler`) with the device behind a
:class:`DeviceController`; ``~/record`` switches the recording through ``record``.

Not here yet (the in-process :class:`stickslip_ros.ros.rig_node.RigNode` has it): the inputs
a service call finds waiting in DDS taken before it (rclpy has no public take: a service
request the executor runs first is answered before an input sent just before it).
"""

import collections
import contextlib
import functools
import threading
import time
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.core import Setpoint
from stickslip_ros.rig import link, messages
from stickslip_ros.rig.device import DeviceError, DeviceProcess
from stickslip_ros.rig.health import Health
from stickslip_ros.rig.inputs import Disturb, SetDriveLimits
from stickslip_ros.rig.messages import OutgoingMessage
from stickslip_ros.ros import rig_parameters as rp
from stickslip_ros.ros.rig_diagnostics import diagnostics
from stickslip_ros.ros.rig_input_items import input_item
from stickslip_ros.ros.rig_parameter_handler import ParameterHandler
from stickslip_ros.ros.rig_recording import RecordingSink
from stickslip_ros.ros.rig_services import answer_record, SERVICE_DEPTH
from stickslip_ros.ros.rig_startup import configure, qos_profile, running_line, StartupError
from stickslip_ros.sessions import serialize

FIRMWARE = 'stickslip_ros.ros.rig_firmware:firmware'
START_S = 120.0             # longest the device may take to start (it may compile the core)
SERVICE_WAIT_S = 0.5        # longest /diagnostics waits for the device
CALL_S = 30.0               # longest a service waits (the device answers busy after 0.5 s)
DIAGNOSTICS_PERIOD_S = 1.0
# Built and published only while read (``~/events`` always: a client that subscribes and at
# once sends an input gets that input's event).
LAZY = (messages.STATE, messages.SENSOR_DATA)


class DeviceController:
    """What the parameter pipeline asks of a controller, for the device's."""

    def __init__(self, device, setup):
        self._device = device
        controller = setup.controller
        self.velocity_limit = controller.velocity_limit
        self._input_limit = controller.input_limit

    def submit(self, item) -> None:
        """Hand an input to the device (its drive limits known here at once)."""
        if isinstance(item, SetDriveLimits):
            self.velocity_limit = item.velocity_limit
        self._device.submit([item])

    @property
    def input_limit(self) -> float:
        """Return the input limit the device was last told."""
        return self._input_limit

    @input_limit.setter
    def input_limit(self, limit: float) -> None:
        self._input_limit = limit
        self._device.call('set_input_limit', limit)


class RigDriver(Node):
    """The rig node whose device runs in a process of its own."""

    def __init__(self, **kwargs):
        super().__init__('rig', **kwargs)
        for name, default, descriptor in rp.descriptors():
            self.declare_parameter(name, default, descriptor)
        self.setup = setup = configure(self._value, self.get_logger().info)
        self._counts = collections.Counter()
        self._death = None
        self._health = Health(DIAGNOSTICS_PERIOD_S)
        self._sequence = 0
        self._unread = {t for t in messages.OUTPUT_TOPICS if t.qos in LAZY}
        options = QoSOverridingOptions.with_default_policies
        self._pubs = {t: self.create_publisher(
            t.type, t.name, qos_profile(t.qos), event_callbacks=PublisherEventCallbacks(
                matched=functools.partial(self._on_matched, t) if t in self._unread else None),
            qos_overriding_options=options()) for t in messages.OUTPUT_TOPICS}
        self._by_name = {t.name: pub for t, pub in self._pubs.items()}
        self._topics = {t.name: t for t in messages.OUTPUT_TOPICS}
        self.foxglove = None
        self._tick_lock = threading.Lock()      # held while a tick is handed on: whole ticks
        self._tau = 0.0                         # of the last tick handed on
        self._subs = {}
        self._recording = RecordingSink(
            self._holding_ticks, self._log, self._value, self._channels,
            self._session_metadata, self._name_and_type, setup.units.stamp_ns,
            lambda: self._parameter_handler.unset_record(), self._tell_read)
        self.device = DeviceProcess(FIRMWARE, setup.config, self._on_item, self._on_death)
        try:
            self.device.wait_ready(START_S)
            self.device.call('read', self._read()).result(START_S)
        except (DeviceError, TimeoutError) as exc:
            self.device.stop()
            raise StartupError(f'the rig device did not start: {exc}') from None
        try:
            self._wire(setup)
        except BaseException:
            self.device.stop()     # no device outlives a node that did not start
            raise
        self.get_logger().info(running_line(setup, self._value)
                               + f'; device process pid {self.device.pid}')

    def _value(self, name):
        return self.get_parameter(name).value

    def _wire(self, setup):
        """Create the inputs, services, parameter pipeline, Foxglove, diagnostics, recording."""
        for spec in messages.input_topics(setup.joints):
            events = SubscriptionEventCallbacks(
                message_lost=functools.partial(self._on_lost, spec))
            self._subs[spec.topic.name] = self.create_subscription(
                spec.topic.type, spec.topic.name, functools.partial(self._input, spec),
                qos_profile(messages.INPUT), raw=True, event_callbacks=events,
                qos_overriding_options=QoSOverridingOptions.with_default_policies())
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE)     # a burst is answered
        self.create_service(Trigger, '~/reset', functools.partial(self._on_call, 'reset'),
                            qos_profile=qos)
        self.create_service(SetBool, '~/pause', functools.partial(self._on_call, 'pause'),
                            qos_profile=qos)
        self.create_service(Trigger, '~/step', functools.partial(self._on_call, 'step'),
                            qos_profile=qos)
        self.create_service(SetBool, '~/record', self._on_record, qos_profile=qos)
        self._parameter_handler = ParameterHandler(
            self, SimpleNamespace(controller=DeviceController(self.device, setup),
                                  scales=setup.scales, params=setup.params),
            self._counts, self._recording)
        if self._value('foxglove'):
            from stickslip_ros.ros.foxglove_bridge import FoxgloveBridge   # the SDK when on
            self.foxglove = FoxgloveBridge.start(self, setup.units, self._log)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics,
                          clock=RclpyClock(clock_type=ClockType.STEADY_TIME))
        if self._value('record'):
            self._recording.switch_on()
        self._tell_read()

    def _log(self, level, text):
        # one call site per severity: rclpy refuses another severity from the same line
        logger = self.get_logger()
        if level == 'error':
            logger.error(text)
        elif level == 'warning':
            logger.warning(text)
        else:
            logger.info(text)

    # ------------------------------------------------------------ the device's side

    def _on_item(self, kind, body):
        """Publish a tick's bytes, or log the device's line (the link's reader thread)."""
        if kind == link.TICK:
            _, tau, out, applied, kinds = body
            by_name = self._by_name
            for name, data in out:
                by_name[name].publish(data)
            with self._tick_lock:
                self._tau = tau
                if self.foxglove is not None:
                    self._to_foxglove(tau, out, applied, kinds)
                if self._recording.active:
                    topics = self._topics
                    self._recording.tick(SimpleNamespace(tau=tau, applied=applied),
                                         [OutgoingMessage(topics[n], None, d) for n, d in out])
        elif kind == link.LOG:
            self._log(*body)

    def _to_foxglove(self, tau, out, applied, kinds):
        """Queue a tick for the Foxglove server, as the in-process node hands it one."""
        events = messages.EVENTS_TOPIC
        wire = [OutgoingMessage(self._topics[name], deserialize_message(data, String)
                                if self._topics[name] is events else None, data)
                for name, data in out]
        result = SimpleNamespace(tau=tau, applied=applied,
                                 events=[SimpleNamespace(kind=k) for k in kinds])
        self.foxglove.tick(result, wire)

    def _on_death(self, reason):
        self._death = reason
        self.get_logger().error(f'{reason}; the rig is stopped (restart the node)')

    @contextlib.contextmanager
    def _holding_ticks(self):
        """Hold the ticks' hand-over between two ticks (a recording starts or ends there)."""
        with self._tick_lock:
            yield

    def _channels(self) -> list:
        """Return (topic name, type, QoS) of every publisher and input subscription."""
        return ([(pub.topic_name, topic.type, pub.qos_profile)
                 for topic, pub in self._pubs.items()]
                + [(sub.topic_name, sub.msg_type, sub.qos_profile)
                   for sub in self._subs.values()])

    def _session_metadata(self) -> dict:
        return messages.session_metadata(
            {name: self._value(name) for name in rp.PARAMETERS}, self.setup.params,
            self.setup.scales, self.setup.units, self.get_fully_qualified_name(), self._tau,
            'log time = wall time of publish/receipt; publish time = simulation time',
            diagnostics_sequence=self._sequence)

    def _name_and_type(self, topic):
        """Return the full name and type of a Topic, or of an input's Source topic."""
        if isinstance(topic, str):
            sub = self._subs[topic]
            return sub.topic_name, sub.msg_type
        return self._pubs[topic].topic_name, topic.type

    def _read(self):
        """Return the names of the topics someone reads (None: every topic)."""
        if self.foxglove is not None or self._recording.active:
            return None
        return sorted(t.name for t in messages.OUTPUT_TOPICS if t not in self._unread)

    def _tell_read(self):
        self.device.call('read', self._read())    # answered or failed: nothing to wait for

    def _on_matched(self, topic, info):
        if info.current_count > 0:
            self._unread.discard(topic)
        else:
            self._unread.add(topic)
        self._tell_read()

    # ------------------------------------------------------------------- inputs

    def _input(self, spec, data):
        item, malformed = input_item(spec, data, self.setup.units, time.time_ns())
        self._counts['inputs_malformed'] += malformed
        self._submit(item)
        if isinstance(item, Disturb) and isinstance(item.disturbance, Setpoint):
            self._parameter_handler.setpoint_queued(item.disturbance.velocity)

    def _submit(self, item):
        try:
            self.device.submit([item])
        except DeviceError:
            self._counts['inputs_lost'] += 1     # the device has gone (reported once)

    def _on_lost(self, spec, info):
        self._counts['inputs_lost'] += info.total_count_change

    # ----------------------------------------------------------------- services

    def _on_call(self, name, request, response):
        args = (bool(request.data),) if name == 'pause' else ()
        try:
            ok, value = self.device.call(name, *args).result(CALL_S)
        except TimeoutError:
            response.success = False
            response.message = f'the rig device has not answered for {CALL_S} seconds'
            return response
        except DeviceError as exc:     # the device's RigBusy among them
            response.success = False
            response.message = str(exc).replace('RigBusy: ', '')
            return response
        response.success = ok
        if name == 'reset':
            tau, setpoint = value
            response.message = f'reset to tau=0; now tau={tau:.12g}'
            if ok:
                self._parameter_handler.show_setpoint(setpoint)
        else:
            response.message = f'tau={value:.12g}' if isinstance(value, float) else str(value)
        return response

    def _on_record(self, request, response):
        """Start or stop recording, through the ``record`` parameter (it shows the state)."""
        return answer_record(self, self._recording, request, response)

    # -------------------------------------------------------------- diagnostics

    def _publish_diagnostics(self):
        """Publish the device's figures of the period, or its death."""
        self._recording.check()     # a recorder that failed (disk full) stops, saying why
        if self._death is None:
            try:
                d = self.device.call('diagnostics').result(SERVICE_WAIT_S)
            except (TimeoutError, DeviceError) as exc:
                d, reason = None, f'the rig device did not answer: {exc!r}'
        else:
            d, reason = None, self._death
        if d is None:
            status = DiagnosticStatus(name=f'{self.get_name()}: real-time loop',
                                      hardware_id='stickslip_ros virtual friction rig',
                                      level=DiagnosticStatus.ERROR, message=reason)
            array = DiagnosticArray(status=[status])
        else:
            array = self._diagnostics_of(d)
        self._pubs[messages.DIAGNOSTICS_TOPIC].publish(array)
        wire = [OutgoingMessage(messages.DIAGNOSTICS_TOPIC, array, serialize(array))]
        with self._tick_lock:
            if self.foxglove is not None:
                self.foxglove.publish(wire, self._tau)
            self._recording.publish(wire, self._tau)
        self._sequence += 1

    def _diagnostics_of(self, d):
        units, omega0 = self.setup.units, self.setup.scales.omega0
        assessment = self._health.assess(d['window'], time.monotonic_ns(), d['last_tick_ns'],
                                         d['tau_advanced'], omega0, d['paused'],
                                         d['tick_rate'])
        names = ('paused', 'tau', 'stick_count', 'queued', 'fault')
        controller = SimpleNamespace(**{k: d[k] for k in names})
        snapshot = SimpleNamespace(mode=d['mode']) if d['mode'] is not None else None
        counts = {**d['counts'], **self._counts,
                  'ticks_unpublished': self.device.items.lost + d['items_dropped'],
                  'driver_errors': self.device.item_errors}
        array = diagnostics(self.get_name(), self._sequence, units.stamp_ns(d['tau']),
                            d['window'], d['total'], assessment, controller, snapshot,
                            counts, self._recording.diagnostics(), self._value('tick_rate'),
                            self._value('real_time_factor'))
        return array

    # ------------------------------------------------------------ what tests look at

    @property
    def _diagnostics_count(self) -> int:
        return self._sequence

    @property
    def _units(self):
        return self.setup.units

    @property
    def _params(self):
        return self._parameter_handler.params

    # ----------------------------------------------------------------- teardown

    def destroy_node(self):
        """Stop the device (it finishes its tick and says bye), then destroy the node."""
        foxglove, self.foxglove = self.foxglove, None
        if foxglove is not None:
            foxglove.close()
        if not self.device.stop():
            self.get_logger().error('the rig device did not stop when told: it was killed')
        self._recording.stop()      # after the device's last tick
        return super().destroy_node()

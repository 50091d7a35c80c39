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

Wiring only.  What an input means, the tick grid and the node-level events live in
:class:`stickslip_ros.rig.controller.RigController`; the tick thread in
:class:`stickslip_ros.rig.realtime.TickLoop`; the messages in :mod:`stickslip_ros.rig.messages`.
The node's parts, a module each: the start (:mod:`~stickslip_ros.ros.rig_startup`), the
parameter pipeline (:mod:`~stickslip_ros.ros.rig_parameter_handler`), the services
(:mod:`~stickslip_ros.ros.rig_services`), the input topics (:mod:`~stickslip_ros.ros.rig_inputs`),
where each tick goes (:mod:`~stickslip_ros.ros.rig_sinks`: DDS, Foxglove, the recording, the
log) and /diagnostics (:mod:`~stickslip_ros.ros.rig_diagnostics`).

The executor thread never waits for the tick thread longer than ``SERVICE_WAIT_S``: the input
topics' messages are taken by a thread of their own into the controller's queue, and a service
that must see its effect takes the controller's lock with that timeout.
"""

import collections
import functools

import rclpy
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions

from stickslip_ros.rig import messages
from stickslip_ros.rig.health import Health
from stickslip_ros.rig.messages import MessageBuilder
from stickslip_ros.rig.realtime import TickLoop
from stickslip_ros.ros import fast_rcl, rig_parameters as rp
from stickslip_ros.ros.rig_diagnostics import RigDiagnostics
from stickslip_ros.ros.rig_fanout import LogSink, TickFanout
from stickslip_ros.ros.rig_inputs import InputTopics
from stickslip_ros.ros.rig_parameter_handler import ParameterHandler
from stickslip_ros.ros.rig_recording import RecordingSink
from stickslip_ros.ros.rig_services import holding, RigServices, SERVICE_WAIT_S
from stickslip_ros.ros.rig_sinks import DdsSink, FoxgloveSink
from stickslip_ros.ros.rig_startup import configure, qos_profile, running_line, \
    StartupError

__all__ = ['RigNode', 'StartupError', 'DIAGNOSTICS_PERIOD_S', 'SERVICE_WAIT_S']

DIAGNOSTICS_PERIOD_S = 1.0


class RigNode(Node):
    """The virtual friction rig: publishes its state every tick, takes drive and disturbances."""

    def __init__(self, **kwargs):
        super().__init__('rig', **kwargs)
        for name, default, descriptor in rp.descriptors():
            self.declare_parameter(name, default, descriptor)
        value = self._value
        self.setup = setup = configure(value, self.get_logger().info)
        self.controller = setup.controller
        self._counts = collections.Counter()    # the node's own: parameters, lost, malformed
        # Lines of every thread are written by a thread of their own (and go to rosout).
        self._log_writer = fast_rcl.LogWriter(self._live_logger)
        priority = value('realtime_priority')
        self._dds = DdsSink(self, self._log, priority)
        self._recording = RecordingSink(
            functools.partial(holding, self.controller.lock), self._log, value,
            self._channels, self._session_metadata, self._name_and_type,
            setup.units.stamp_ns, lambda: self.parameter_handler.unset_record(),
            self._log_writer.flush)
        self.parameter_handler = ParameterHandler(self, setup, self._counts, self._recording)
        self._inputs = InputTopics(self, self.controller, setup.units, self._counts,
                                   functools.partial(qos_profile, messages.INPUT),
                                   QoSOverridingOptions.with_default_policies,
                                   self.parameter_handler.setpoint_queued, priority=priority,
                                   specs=messages.input_topics(setup.joints))
        self._loop = TickLoop(self.controller, value('tick_rate'), self._on_tick, self._log,
                              priority=priority)
        self.rig_services = RigServices(
            self, self.controller, self._inputs.take, self._on_tick, self._dds.flush,
            self.parameter_handler, self._recording)
        # Foxglove serves the topics, inputs, parameters and services made above.
        sinks = [self._dds] + self._foxglove_sink() + [
            self._recording, LogSink(setup.units, self._log_writer.put)]
        self._fanout = TickFanout(self.controller, MessageBuilder(setup.units, setup.joints),
                                  sinks, self._loop.retime)
        self._diagnostics = RigDiagnostics(
            self, setup, Health(DIAGNOSTICS_PERIOD_S), self._loop, self._counts, self._fanout,
            self._dds, self._foxglove, self._recording, self._log, self._log_writer.flush)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._diagnostics.update,
                          clock=RclpyClock(clock_type=ClockType.STEADY_TIME))
        if value('record'):
            self._recording.switch_on()
        self._loop.start()
        self._inputs.start()
        self.get_logger().info(running_line(setup, value))

    def _value(self, name):
        return self.get_parameter(name).value

    def _foxglove_sink(self) -> list:
        """Start the Foxglove server when ``foxglove`` is on: [its sink], or []."""
        self._foxglove = self.foxglove = None
        if not self._value('foxglove'):
            return []
        from stickslip_ros.ros.foxglove_bridge import FoxgloveBridge   # the SDK when on
        self.foxglove = FoxgloveBridge.start(self, self.setup.units, self._log)
        self._log_writer.flush()       # where it serves, or why not, before 'rig running'
        if self.foxglove is None:
            return []
        self._foxglove = FoxgloveSink(self.foxglove)
        return [self._foxglove]

    def _on_tick(self, result):
        """Hand one tick to the sinks (called under the controller's lock)."""
        self._fanout.on_tick(result)

    def _log(self, level, text):
        """Log a line from any thread (the log thread writes it)."""
        self._log_writer.put(((level, text),))

    def _live_logger(self):
        """Return the node's logger; once the context is shut down, one without rosout."""
        if self.context.ok():
            return self.get_logger()
        # After SIGINT the rosout publisher is gone and rcl would report every line.
        return rclpy.logging.get_logger(f'{self.get_name()}_shutdown')

    # ------------------------------------------------------- what the recording names

    def _channels(self) -> list:
        """Return (topic name, type, QoS) of every publisher and input subscription."""
        channels = [(pub.topic_name, topic.type, pub.qos_profile)
                    for topic, pub in self._dds.publishers.items()]
        return channels + [(sub.topic_name, sub.msg_type, sub.qos_profile)
                           for sub in self._inputs.subscriptions.values()]

    def _session_metadata(self) -> dict:
        return messages.session_metadata(
            {name: self._value(name) for name in rp.PARAMETERS}, self.parameter_handler.params,
            self.setup.scales, self.setup.units, self.get_fully_qualified_name(),
            self.controller.tau,
            'log time = wall time of publish/receipt; publish time = simulation time',
            diagnostics_sequence=self._diagnostics.sequence)

    def _name_and_type(self, topic):
        """Return the full name and type of a Topic, or of an input's Source topic."""
        if isinstance(topic, str):
            sub = self._inputs.by_topic[topic]
            return sub.topic_name, sub.msg_type
        return self._dds.publishers[topic].topic_name, topic.type

    # ------------------------------------------------------------ what tests look at

    @property
    def _pubs(self) -> dict:
        return self._dds.publishers

    @property
    def _unread(self) -> set:
        return self._dds.unread

    @property
    def _params(self):
        return self.parameter_handler.params

    @property
    def _units(self):
        return self.setup.units

    @property
    def _diagnostics_count(self) -> int:
        return self._diagnostics.sequence

    # ----------------------------------------------------------------- teardown

    def destroy_node(self):
        """Stop the input and tick threads, close every sink (the recording last), destroy."""
        if not self._inputs.stop(timeout=1.0):
            self.get_logger().error('the input thread did not stop within 1 s')
        # A stuck tick (it holds the rig) costs the shutdown SERVICE_WAIT_S once, not again
        # for the recording, which is then finalized without it.
        ticks_stopped = self._loop.stop(timeout=SERVICE_WAIT_S)
        if not ticks_stopped:
            self.get_logger().error(f'the tick thread did not stop within {SERVICE_WAIT_S} s')
        self._fanout.close(between_ticks=ticks_stopped)
        self._log_writer.close()
        return super().destroy_node()

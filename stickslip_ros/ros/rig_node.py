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

The rig's real-time part is a device in a process of its own
(:mod:`stickslip_ros.rig.device` running :mod:`stickslip_ros.ros.rig_firmware`, no rclpy): it
ticks the controller and serializes each tick's messages.  This node is its driver, wiring
only, in plain public rclpy.  It starts the device, publishes the bytes each tick sends, hands
the input topics' messages to it, and answers services and parameters through it; it stops the
device on shutdown and says so, once, if it dies (/diagnostics an error from then on).

The node's parts, a module each: the start (:mod:`~stickslip_ros.ros.rig_startup`), the
parameter pipeline (:mod:`~stickslip_ros.ros.rig_parameter_handler`), the services
(:mod:`~stickslip_ros.ros.rig_services`), the input topics (:mod:`~stickslip_ros.ros.rig_inputs`,
a process of their own that hands each input to the device), where each tick goes
(:mod:`~stickslip_ros.ros.rig_sinks`: DDS, Foxglove, the recording) and /diagnostics
(:mod:`~stickslip_ros.ros.rig_diagnostics`).
"""

import collections
from types import SimpleNamespace

from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.node import Node

from stickslip_ros.rig import link, messages
from stickslip_ros.rig.device import DeviceError, DeviceProcess
from stickslip_ros.rig.health import Health
from stickslip_ros.ros import rig_parameters as rp
from stickslip_ros.ros.rig_diagnostics import RigDiagnostics
from stickslip_ros.ros.rig_inputs import InputHandler, InputProcess
from stickslip_ros.ros.rig_parameter_handler import ParameterHandler
from stickslip_ros.ros.rig_recording import RecordingSink
from stickslip_ros.ros.rig_services import DeviceController, RigServices
from stickslip_ros.ros.rig_sinks import TickSinks
from stickslip_ros.ros.rig_startup import configure, running_line, saying_so, StartupError

__all__ = ['RigNode', 'StartupError', 'DIAGNOSTICS_PERIOD_S']

FIRMWARE = 'stickslip_ros.ros.rig_firmware:firmware'
START_S = 120.0             # longest the device may take to start (it may compile the core)
DIAGNOSTICS_PERIOD_S = 1.0


class RigNode(Node):
    """The virtual friction rig: publishes its state every tick, takes drive and disturbances."""

    def __init__(self, **kwargs):
        super().__init__('rig', **kwargs)
        for name, default, descriptor in rp.descriptors():
            self.declare_parameter(name, default, descriptor)
        self.setup = setup = configure(self._value, self.get_logger().info)
        self._counts = collections.Counter()    # the node's own: parameters, lost, malformed
        self._death = None
        self._sinks = TickSinks(self, self._tell_read)
        self._recording = self._sinks.recording = RecordingSink(
            self._sinks.holding, self._log, self._value, self._channels,
            self._session_metadata, self._name_and_type, setup.units.stamp_ns,
            lambda: self.parameter_handler.unset_record(), self._tell_read)
        self.device = DeviceProcess(FIRMWARE, setup.config, self._on_item, self._on_death)
        try:
            ready = saying_so(lambda: self.device.wait_ready(START_S), self.get_logger().info)
            self._wire(setup)
            self.device.call('start').result(START_S)
        except (DeviceError, TimeoutError) as exc:
            self.device.stop()
            raise StartupError(f'the rig device did not start: {exc}') from None
        except BaseException:
            self.device.stop()     # no device outlives a node that did not start
            raise
        self.get_logger().info(running_line(setup, self._value, ready['core_ready_s'])
                               + f'; device process pid {self.device.pid}, input process pid '
                               f'{self.inputs.pid}')

    def _wire(self, setup):
        """
        Create the parameter pipeline, inputs, services, Foxglove, diagnostics, recording.

        Last, the device is told which topics to build; it ticks once told to start.
        """
        options = setup.config.options
        controller = DeviceController(self.device, options['velocity_limit'],
                                      options['input_limit'])
        self.parameter_handler = ParameterHandler(
            self, SimpleNamespace(controller=controller, scales=setup.scales,
                                  params=setup.params),
            self._counts, self._recording)
        handler = InputHandler(setup.units, self._submit, self._count,
                               self.parameter_handler.setpoint_queued,
                               lambda text: self._log('warning', text))
        self.inputs = InputProcess(self, self.device.inputs_socket, setup.units, setup.joints,
                                   handler)
        self.inputs.wait_ready()
        self.rig_services = RigServices(self, self.device, self.parameter_handler,
                                        self._recording)
        if self._value('foxglove'):
            from stickslip_ros.ros.foxglove_bridge import FoxgloveBridge   # the SDK when on
            self._sinks.foxglove = self.foxglove = FoxgloveBridge.start(
                self, setup.units, self._log, self.inputs.subscriptions.values())
        else:
            self.foxglove = None
        self._diagnostics = RigDiagnostics(
            self, setup, self.device, Health(DIAGNOSTICS_PERIOD_S), self._counts, self._sinks,
            self._recording, lambda: self._death, self._log)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._diagnostics.update,
                          clock=RclpyClock(clock_type=ClockType.STEADY_TIME))
        if self._value('record'):
            self._recording.switch_on()
        self._tell_read()

    def _value(self, name):
        return self.get_parameter(name).value

    def _log(self, level, text):
        """Log a line from any thread, the device's lines among them."""
        logger = self.get_logger()
        # one call site per severity: rclpy refuses another severity from the same line
        if level == 'error':
            logger.error(text)
        elif level == 'warning':
            logger.warning(text)
        else:
            logger.info(text)

    # ------------------------------------------------------------ the device's side

    def _on_item(self, kind, body):
        """Hand a tick on to the sinks, or log the device's line (the link's reader thread)."""
        if kind == link.TICK:
            self._sinks.tick(*body[1:], behind=self.device.ticks_behind)
        elif kind == link.LOG:
            self._log(*body)
        elif kind == link.SETPOINT:     # from the input process: shown in `setpoint`
            self.parameter_handler.setpoint_queued(body)

    def _on_death(self, reason):
        self._death = reason
        self.get_logger().error(f'{reason}; the rig is stopped (restart the node)')

    def _count(self, name, increment):
        self._counts[name] += increment

    def _submit(self, item):
        try:
            self.device.submit([item])
        except DeviceError:
            self._counts['inputs_lost'] += 1     # the device has gone (said once)

    def _tell_read(self):
        """Tell the device which topics to build (answered or failed: nothing to wait for)."""
        self.device.call('read', self._sinks.read())

    # ------------------------------------------------------- what the recording names

    def _channels(self) -> list:
        """Return (topic name, type, QoS) of every publisher and input subscription."""
        return ([(pub.topic_name, topic.type, pub.qos_profile)
                 for topic, pub in self._sinks.publishers.items()]
                + [(sub.topic_name, sub.msg_type, sub.qos_profile)
                   for sub in self.inputs.subscriptions.values()])

    def _session_metadata(self) -> dict:
        return messages.session_metadata(
            {name: self._value(name) for name in rp.PARAMETERS}, self.parameter_handler.params,
            self.setup.scales, self.setup.units, self.get_fully_qualified_name(),
            self._sinks.tau,
            'log time = wall time of publish/receipt; publish time = simulation time',
            diagnostics_sequence=self._diagnostics.sequence)

    def _name_and_type(self, topic):
        """Return the full name and type of a Topic, or of an input's Source topic."""
        if isinstance(topic, str):
            sub = self.inputs.subscriptions[topic]
            return sub.topic_name, sub.msg_type
        return self._sinks.publishers[topic].topic_name, topic.type

    # ------------------------------------------------------------ what tests look at

    @property
    def _pubs(self) -> dict:
        return self._sinks.publishers

    @property
    def _unread(self) -> set:
        return self._sinks.unread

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
        """Stop Foxglove, the device (its last tick handed on) and the inputs, then destroy."""
        foxglove, self._sinks.foxglove = self.foxglove, None
        if foxglove is not None:
            foxglove.close()
        if not self.device.stop():
            self.get_logger().error('the rig device did not stop when told: it was killed')
        elif not (self.device.final or {}).get('ticks_stopped', True):
            self.get_logger().error('the tick thread did not stop (a tick holds the rig): '
                                    'the recording ends without its last tick')
        if not self.inputs.stop():      # its link to the device closed: it ends
            self.get_logger().error('the input process did not stop when told: it was killed')
        self._recording.stop()      # after the device's last tick
        return super().destroy_node()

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
The rig's input topics, read by a node of their own on a thread of their own.

Each message is decoded strictly and converted (:func:`~stickslip_ros.ros.rig_input_items.
input_item`) and handed to the device in the order it was received; the device's tick
boundary applies it.  The inputs' node (``<rig>_inputs``, no parameters, no rosout) spins its
own executor, so an input is taken at once whatever the rig's executor is doing (a service
call waiting for the device, a parameter change, Foxglove), and its wait set holds the input
subscriptions alone.  It subscribes to the rig node's resolved names: the rig's remappings
and namespace apply.

An input and a service call travel on topics of their own, which DDS does not order: a client
that needs an input applied before a call waits for the input's report on ``~/events``.
"""

import functools
import threading
import time
from typing import Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from stickslip_ros.core import Setpoint
from stickslip_ros.rig import messages
from stickslip_ros.rig.inputs import Disturb
from stickslip_ros.ros.rig_input_items import input_item
from stickslip_ros.ros.rig_startup import qos_profile

LOST_WARN_PERIOD_S = 5.0


class InputNode:
    """
    The input topics of ``rig`` (a node), each message handed to ``submit(item)``.

    ``counts`` receives ``inputs_malformed`` and ``inputs_lost`` (DDS's message-lost events);
    ``on_setpoint(velocity)`` is told of every setpoint handed on; ``units`` convert.
    """

    def __init__(self, rig, units, joints, counts, submit: Callable,
                 on_setpoint: Callable[[float], None]):
        self._units, self._counts = units, counts
        self._submit, self._on_setpoint = submit, on_setpoint
        self._warn = rig.get_logger().warning
        self._lost_warned = 0.0
        self._lock = threading.Lock()   # DDS's thread and Foxglove's (the rig's executor)
        self.node = Node(f'{rig.get_name()}_inputs', namespace=rig.get_namespace(),
                         context=rig.context, use_global_arguments=False,
                         start_parameter_services=False, enable_rosout=False)
        self.subscriptions = {}     # input topic's name in messages -> Subscription
        for spec in messages.input_topics(joints):
            events = SubscriptionEventCallbacks(
                message_lost=functools.partial(self._on_lost, spec), use_default_callbacks=False)
            self.subscriptions[spec.topic.name] = self.node.create_subscription(
                spec.topic.type, rig.resolve_topic_name(spec.topic.name),
                functools.partial(self._input, spec), qos_profile(messages.INPUT), raw=True,
                event_callbacks=events)
        self._executor = SingleThreadedExecutor(context=rig.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name='rig_inputs', daemon=True)

    def start(self) -> None:
        """Start taking the inputs."""
        self._thread.start()

    def stop(self, timeout: float = 1.0) -> bool:
        """Stop taking inputs and destroy the node; return whether the thread ended in time."""
        self._executor.shutdown(timeout)
        if self._thread.is_alive():
            self._thread.join(timeout)
        stopped = not self._thread.is_alive()
        self.node.destroy_node()
        return stopped

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass    # the context was shut down (a signal): the rig's own shutdown follows

    def _input(self, spec, data: bytes) -> None:
        """Hand one message on (DDS's, or another transport's: Foxglove)."""
        with self._lock:
            item, malformed = input_item(spec, data, self._units, time.time_ns())
            self._counts['inputs_malformed'] += malformed
            self._submit(item)
            if isinstance(item, Disturb) and isinstance(item.disturbance, Setpoint):
                self._on_setpoint(item.disturbance.velocity)

    def _on_lost(self, spec, info) -> None:
        with self._lock:
            self._counts['inputs_lost'] += info.total_count_change
        now = time.monotonic()
        if now - self._lost_warned > LOST_WARN_PERIOD_S:
            self._lost_warned = now
            self._warn(f'{info.total_count_change} {spec.kind} inputs lost in transport '
                       f'({self._counts["inputs_lost"]} in all): the sender outpaces the rig')

"""
The rig node's input topics: strict decoding, conversion, the controller's queue, counts.

One subscription per row of :data:`stickslip_ros.rig.messages.INPUT_TOPICS`, raw (the node
decodes the CDR itself, so that malformed input is refused and counted instead of dropped
inside rclpy), reliable with a deep history, and with DDS's message-lost events counted.  A
callback takes every message waiting on its topic, so that a burst drains in one wake-up.
Nothing here waits for the tick: each input is one deque append to the controller's queue.
"""

import functools
import time
from typing import Callable

from rclpy.event_handler import SubscriptionEventCallbacks

from stickslip_ros.rig import messages
from stickslip_ros.rig.inputs import Disturb, Reject, Source
from stickslip_ros.sessions import CdrError, decode_strict

LOST_WARN_PERIOD_S = 5.0


class InputTopics:
    """
    Subscribe ``node`` to the rig's inputs and hand them to ``controller``.

    ``counts`` receives ``inputs_malformed`` and ``inputs_lost``; ``on_setpoint(velocity)`` is
    told of every setpoint queued (the node mirrors its parameter); ``qos`` is the profile.
    """

    def __init__(self, node, controller, units, counts, qos: Callable, options: Callable,
                 on_setpoint: Callable[[float], None]):
        self._node = node
        self._controller = controller
        self._units = units
        self._counts = counts
        self._on_setpoint = on_setpoint
        self._lost_warned = 0.0
        self.subscriptions = {}
        for spec in messages.INPUT_TOPICS:
            events = SubscriptionEventCallbacks(
                message_lost=functools.partial(self._on_lost, spec))
            self.subscriptions[spec.kind] = node.create_subscription(
                spec.topic.type, spec.topic.name, functools.partial(self._on_message, spec),
                qos(), raw=True, event_callbacks=events, qos_overriding_options=options())
        # by the relative name an input's Source carries
        self.by_topic = {spec.topic.name: self.subscriptions[spec.kind]
                         for spec in messages.INPUT_TOPICS}

    def _on_message(self, spec, data):
        """Take this message and every other one waiting on the topic (bursts drain fast)."""
        self._input(spec, data)
        sub = self.subscriptions[spec.kind]
        with sub.handle:
            while True:
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                self._input(spec, taken[0])

    def _input(self, spec, data):
        receipt_ns = time.time_ns()
        try:
            msg = decode_strict(data, spec.topic.type)
        except CdrError as exc:
            self._counts['inputs_malformed'] += 1
            self._controller.submit(Reject(spec.kind, f'malformed message: {exc}'))
            return
        source = Source(spec.topic.name, data, receipt_ns)
        disturbance = spec.convert(msg, self._units)
        if isinstance(disturbance, str):
            self._controller.submit(Reject(spec.kind, disturbance, source))
            return
        self._controller.submit(Disturb(disturbance, source))
        if spec.kind == 'setpoint':
            self._on_setpoint(disturbance.velocity)

    def _on_lost(self, spec, info):
        self._counts['inputs_lost'] += info.total_count_change
        now = time.monotonic()
        if now - self._lost_warned > LOST_WARN_PERIOD_S:
            self._lost_warned = now
            self._node.get_logger().warning(
                f'{info.total_count_change} {spec.kind} inputs lost in transport '
                f'({self._counts["inputs_lost"]} in all): the sender outpaces the rig')

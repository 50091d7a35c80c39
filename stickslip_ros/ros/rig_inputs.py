"""
The rig node's input topics: strict decoding, conversion, the controller's queue, counts.

One subscription per row of :data:`stickslip_ros.rig.messages.INPUT_TOPICS`, raw (the node
decodes the CDR itself, so that malformed input is refused and counted instead of dropped
inside rclpy), reliable with a deep history, and with DDS's message-lost events counted.

The executor never takes these messages: their callback group (:class:`TakenByIntake`) keeps
the subscriptions and their message-lost events out of its wait set, and a thread of their
own (``rig_inputs``) waits on them alone, counts the losses and takes what arrived, at most
once a tick period and a bounded number of rounds a time, with the interpreter lock released
in DDS (:mod:`stickslip_ros.ros.fast_rcl`).  A burst costs no executor wake-ups (each builds
a wait set over every entity of the node in Python), and inputs wait in the controller's
queue, in the order they were received, for the tick boundary that applies them.  A service
that must see the inputs sent before it calls :meth:`InputTopics.take` itself.  The subscription's
callback handles one message handed over by other transports (Foxglove).
"""

import contextlib
import functools
import heapq
import threading
import time
from typing import Callable

from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
# The wait set rclpy's executors are built on: one over the input subscriptions alone.
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from stickslip_ros.core import Setpoint
from stickslip_ros.rig import messages
from stickslip_ros.rig.inputs import Disturb
from stickslip_ros.rig.realtime import request_fifo
from stickslip_ros.ros.fast_rcl import SerializedTaker
from stickslip_ros.ros.rig_input_items import input_item

LOST_WARN_PERIOD_S = 5.0
TAKE_ROUND = 16          # messages taken from one topic before the next topic's turn
WAKE_ROUNDS = 8          # rounds the input thread takes a wake-up at most
WAIT_NS = 50_000_000     # longest wait: a stop is seen within it
# Inputs the controller may hold before the intake leaves the rest in DDS's history (whose
# overflow is counted as lost): bounds the node's memory under an endless flood.
QUEUE_LIMIT = 100_000


class TakenByIntake(CallbackGroup):
    """
    A callback group the intake thread waits on and takes from, never an executor.

    The executor leaves its entities out of its wait set (``can_execute`` is False): the input
    subscriptions and their message-lost event handlers.  (An event handler in a wait set
    wakes it at every message of its subscription, as DDS's listener signals one condition
    for both, and rclpy's executor then builds its wait set again in Python, finding nothing
    to do.)
    """

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return self.can_execute(entity)

    def ending_execution(self, entity):
        pass


def handle_events(handlers, wait_set) -> None:
    """Run the callback of each event handler ``wait_set`` found ready, with its event."""
    for handler in handlers:
        if handler.is_ready(wait_set):
            info = handler.take_data()
            if info:
                handler.callback(info)


class InputTopics:
    """
    Subscribe ``node`` to the rig's inputs and hand them to ``controller``.

    ``counts`` receives ``inputs_malformed`` and ``inputs_lost``; ``on_setpoint(velocity)`` is
    told of every setpoint queued (from the thread that queued it); ``qos`` is the profile;
    ``specs``: the input topics (:func:`stickslip_ros.rig.messages.input_topics`).
    """

    def __init__(self, node, controller, units, counts, qos: Callable, options: Callable,
                 on_setpoint: Callable[[float], None], priority: int = 0,
                 specs=messages.INPUT_TOPICS):
        self._node = node
        self._priority = priority
        self._controller = controller
        self._units = units
        self._counts = counts
        self._on_setpoint = on_setpoint
        self._lost_warned = 0.0
        self.subscriptions = {}
        group = TakenByIntake()
        for spec in specs:
            # (as the publishers: no default handlers, the sender's side reports QoS misfits)
            events = SubscriptionEventCallbacks(
                message_lost=functools.partial(self._on_lost, spec), use_default_callbacks=False)
            self.subscriptions[spec.kind] = node.create_subscription(
                spec.topic.type, spec.topic.name, functools.partial(self._input, spec),
                qos(), callback_group=group, raw=True, event_callbacks=events,
                qos_overriding_options=options())
        # taken with the interpreter lock released (a take from a backlog is slow)
        self._taking = [(spec, self.subscriptions[spec.kind],
                         SerializedTaker(self.subscriptions[spec.kind]))
                        for spec in specs]
        # by the relative name an input's Source carries
        self.by_topic = {spec.topic.name: self.subscriptions[spec.kind]
                         for spec in specs}
        self._taking_lock = threading.Lock()
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name='rig_inputs', daemon=True)

    def start(self) -> None:
        """Start the input thread."""
        self._thread.start()

    def stop(self, timeout: float = 1.0) -> bool:
        """Stop the intake thread; return whether it ended within ``timeout`` seconds."""
        self._stopping.set()
        if self._thread.ident is not None:
            self._thread.join(timeout)
        stopped = not self._thread.is_alive()
        if stopped:
            with self._taking_lock:
                for _, _, taker in self._taking:
                    taker.close()
        return stopped

    def _run(self) -> None:
        if self._priority:
            # as the tick thread: DDS's history drained as data arrives keeps each take cheap
            # (the tick thread reports what scheduling it got)
            request_fifo(self._priority)
        try:
            self._wait_and_take()
        except Exception as exc:   # noqa: B902 - the thread must not end silently
            if not self._stopping.is_set() and self._node.context.ok():
                self._node.get_logger().error(f'input thread failed: {exc!r}; inputs are '
                                              'taken only when a service is called')

    def _wait_and_take(self) -> None:
        context = self._node.context
        subs = [sub for _, sub, _ in self._taking]
        events = [handler for sub in subs for handler in sub.event_handlers]
        with contextlib.ExitStack() as handles:
            for sub in subs:
                handles.enter_context(sub.handle)
            for handler in events:
                handles.enter_context(handler)
            handles.enter_context(context.handle)
            wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, len(events), context.handle)
            taken_at = 0.0
            while not self._stopping.is_set() and context.ok():
                if self._controller.queued >= QUEUE_LIMIT:
                    time.sleep(0.001)
                    continue
                wait_set.clear_entities()
                for sub in subs:
                    wait_set.add_subscription(sub.handle)
                for handler in events:
                    handler.add_to_wait_set(wait_set)
                wait_set.wait(WAIT_NS)     # without the interpreter lock
                handle_events(events, wait_set)
                ready = set(wait_set.get_ready_entities('subscription'))
                # At most one take a tick period: a stream is taken a tick's worth at a time,
                # one wake-up and hold of the interpreter lock instead of one per message (a
                # message after a quiet spell is taken at once).
                gather = taken_at + 1.0 / self._controller.tick_rate - time.monotonic()
                if gather > 0:
                    time.sleep(gather)
                taken_at = time.monotonic()
                # (a topic that had nothing: not asked, each take is a call into DDS).  At most
                # WAKE_ROUNDS rounds a wake-up: under an endless flood the loop still comes
                # back to its stop and QUEUE_LIMIT checks, and the rest waits in DDS.
                self.take([t for t in self._taking if t[1].handle.pointer in ready],
                          rounds=WAKE_ROUNDS)

    def take(self, topics=None, rounds=None) -> None:
        """
        Queue the messages waiting on the input topics, in the order they were received.

        Takes in rounds of TAKE_ROUND per topic until none waits, or ``rounds`` rounds;
        ``topics``: only those of ``self._taking`` (default: all).
        """
        with self._taking_lock:
            per_topic = []
            busy = self._taking if topics is None else topics
            done = 0
            while busy and (rounds is None or done < rounds):
                done += 1
                still = []
                for spec, sub, taker in busy:
                    taken = []
                    for _ in range(TAKE_ROUND):
                        message = taker.take()
                        if message is None:
                            break
                        data, received_ns = message
                        taken.append((received_ns or time.time_ns(), spec, data))
                    else:
                        still.append((spec, sub, taker))
                    if taken:
                        per_topic.append(taken)
                busy = still
            # each round's messages of a topic come in order of receipt: merge the rounds
            for receipt_ns, spec, data in heapq.merge(*per_topic, key=lambda m: m[0]):
                self._input(spec, data, receipt_ns)

    def _input(self, spec, data, receipt_ns=None):
        item, malformed = input_item(spec, data, self._units,
                                     time.time_ns() if receipt_ns is None else receipt_ns)
        self._counts['inputs_malformed'] += malformed
        self._controller.submit(item)
        if isinstance(item, Disturb) and isinstance(item.disturbance, Setpoint):
            self._on_setpoint(item.disturbance.velocity)

    def _on_lost(self, spec, info):
        self._counts['inputs_lost'] += info.total_count_change
        now = time.monotonic()
        if now - self._lost_warned > LOST_WARN_PERIOD_S:
            self._lost_warned = now
            self._node.get_logger().warning(
                f'{info.total_count_change} {spec.kind} inputs lost in transport '
                f'({self._counts["inputs_lost"]} in all): the sender outpaces the rig')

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
The rig's input topics, read by a process of their own that hands each input to the device.

The input process (``python -m stickslip_ros.ros.rig_inputs``, started by the rig node,
:class:`InputProcess`) is a node of its own, ``<rig>_inputs`` (no parameters, no rosout), on
its own interpreter: an input is taken the moment DDS delivers it, whatever the rig node is
doing (publishing a tick, answering a service, a parameter change), and goes to the device
over a link of its own (:mod:`stickslip_ros.rig.link`), past the node.  It subscribes to the
rig node's resolved names: the rig's remappings and namespace apply.

Each message is decoded strictly and converted by :class:`InputHandler`
(:func:`~stickslip_ros.ros.rig_input_items.input_item`) and handed on in the order received;
the device's tick boundary applies it.  The node hands the inputs of other transports
(Foxglove) to an InputHandler of its own.

An input and a service call travel on topics of their own, which DDS does not order: a client
that needs an input applied before a call waits for the input's report on ``~/events``.
"""

from dataclasses import dataclass
import functools
from multiprocessing.connection import Connection, wait
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from types import SimpleNamespace
from typing import Callable

from stickslip_ros.core import Setpoint
from stickslip_ros.rig import link as wire, messages
from stickslip_ros.rig.hardware import Joints
from stickslip_ros.rig.inputs import Disturb
from stickslip_ros.rig.link import LinkClosed, LinkEnd
from stickslip_ros.rig.units import Units
from stickslip_ros.ros.rig_input_items import input_item
from stickslip_ros.ros.rig_startup import qos_profile, StartupError

LOST_WARN_PERIOD_S = 5.0
START_S = 60.0          # longest the input process may take to subscribe
STOP_S = 5.0            # longest it may take to end when told
READY = 'ready'         # the input process's one line to the node, once subscribed


class InputHandler:
    """
    Input messages made into the rig's items, each handed to ``submit(item)``.

    ``count(name, increment)`` takes ``inputs_malformed`` and ``inputs_lost`` (DDS's
    message-lost events); ``on_setpoint(velocity)`` is told of every setpoint handed on;
    ``warn(text)`` says that inputs were lost (at most once a LOST_WARN_PERIOD_S).
    """

    def __init__(self, units: Units, submit: Callable, count: Callable[[str, int], None],
                 on_setpoint: Callable[[float], None], warn: Callable[[str], None]):
        self._units, self._submit, self._count = units, submit, count
        self._on_setpoint, self._warn = on_setpoint, warn
        self._lost, self._lost_warned = 0, 0.0
        self._lock = threading.Lock()       # one message at a time, in order

    def take(self, spec, data: bytes) -> None:
        """Hand one message of the input topic ``spec`` on."""
        with self._lock:
            item, malformed = input_item(spec, data, self._units, time.time_ns())
            if malformed:
                self._count('inputs_malformed', 1)
            self._submit(item)
            if isinstance(item, Disturb) and isinstance(item.disturbance, Setpoint):
                self._on_setpoint(item.disturbance.velocity)

    def lost(self, spec, info) -> None:
        """Count the inputs DDS lost, as rclpy's message-lost event ``info`` says; warn."""
        with self._lock:
            self._lost += info.total_count_change
            self._count('inputs_lost', info.total_count_change)
            now = time.monotonic()
            if now - self._lost_warned > LOST_WARN_PERIOD_S:
                self._lost_warned = now
                self._warn(f'{info.total_count_change} {spec.kind} inputs lost in transport '
                           f'({self._lost} in all): the sender outpaces the rig')


def subscribe(node, handler: InputHandler, names: dict, joints: Joints) -> dict:
    """
    Subscribe ``node`` to the input topics, raw, by ``names`` (topic -> resolved name).

    Return the subscriptions by topic.  Each asks DDS's message-lost event alone (no default
    handlers: the sender's side reports a QoS or type mismatch).
    """
    from rclpy.event_handler import SubscriptionEventCallbacks
    subscriptions = {}
    for spec in messages.input_topics(joints):
        events = SubscriptionEventCallbacks(
            message_lost=functools.partial(handler.lost, spec), use_default_callbacks=False)
        subscriptions[spec.topic.name] = node.create_subscription(
            spec.topic.type, names[spec.topic.name], functools.partial(handler.take, spec),
            qos_profile(messages.INPUT), raw=True, event_callbacks=events)
    return subscriptions


@dataclass
class InputConfig:
    """What the input process subscribes to, and how it converts: picklable."""

    node_name: str
    namespace: str
    names: dict             # input topic name (messages) -> resolved name
    units: Units
    joints: Joints


class InputProcess:
    """
    The rig node's handle on its input process.

    ``rig``: the rig node (its name, namespace and resolved names); ``device_socket``: the
    socket of the device's input link (the device process's ``inputs_socket``), handed to the
    input process and closed here.  :attr:`subscriptions` describe the input topics as the
    node's would be (name, type, QoS) for the recording, and take other transports' messages
    (``callback``) through ``handler``.
    """

    def __init__(self, rig, device_socket, units: Units, joints: Joints,
                 handler: InputHandler):
        specs = messages.input_topics(joints)
        names = {s.topic.name: rig.resolve_topic_name(s.topic.name) for s in specs}
        self.subscriptions = {s.topic.name: SimpleNamespace(
            topic_name=names[s.topic.name], msg_type=s.topic.type,
            qos_profile=qos_profile(messages.INPUT),
            callback=functools.partial(handler.take, s)) for s in specs}
        config = InputConfig(f'{rig.get_name()}_inputs', rig.get_namespace(), names, units,
                             joints)
        fd = device_socket.fileno()
        self._ready, ready = os.pipe()     # the child says it has subscribed here
        self.process = subprocess.Popen(
            [sys.executable, '-m', 'stickslip_ros.ros.rig_inputs', str(fd), str(ready)],
            pass_fds=(fd, ready), stdin=subprocess.PIPE)
        device_socket.close()       # the input process's and the device's alone
        os.close(ready)
        self.process.stdin.write(pickle.dumps((config, list(sys.path))))
        self.process.stdin.close()

    @property
    def pid(self) -> int:
        """Return the input process's id."""
        return self.process.pid

    def wait_ready(self, timeout: float = START_S) -> None:
        """Return once the input process has subscribed; StartupError if it did not."""
        said = b''
        with os.fdopen(self._ready, 'rb') as ready:
            if wait([ready], timeout):
                said = ready.readline()     # b'' if it ended first
        if said.strip() != READY.encode():
            code = self.process.poll()
            raise StartupError('the input process did not start'
                               + (f' (exit code {code})' if code is not None else ''))

    def stop(self, timeout: float = STOP_S) -> bool:
        """End the input process (SIGTERM, then SIGKILL); return whether it ended when told."""
        if self.process.poll() is None:
            self.process.terminate()
        try:
            self.process.wait(timeout)
            clean = True
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            clean = False
        return clean


def main(argv=None) -> int:
    """
    Run the input process on the device's input link (its descriptor the first argument).

    The second argument is the descriptor it says ``ready`` on once subscribed.
    """
    argv = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the rig node stops it, in its order
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    config, path = pickle.load(sys.stdin.buffer)
    sys.path[:0] = [p for p in path if p not in sys.path]
    link = LinkEnd(Connection(int(argv[0])))
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda number, frame: stopping.set())
    woken, wake = os.pipe()     # a SIGTERM is written here at once, whatever Python does
    os.set_blocking(wake, False)
    signal.set_wakeup_fd(wake)
    return _serve(config, link, stopping, woken, int(argv[1]))


def _serve(config: InputConfig, link: LinkEnd, stopping: threading.Event, woken: int,
           ready: int) -> int:
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    context = Context()
    rclpy.init(args=[], context=context)
    node = Node(config.node_name, namespace=config.namespace, context=context,
                use_global_arguments=False, start_parameter_services=False,
                enable_rosout=False)

    def send(kind, body):
        try:
            link.send(kind, body)
        except LinkClosed:
            stopping.set()      # the device has gone: nothing to hand inputs to

    handler = InputHandler(config.units, lambda item: send(wire.INPUTS, [item]),
                           lambda name, n: send(wire.COUNTS, {name: n}), lambda v: None,
                           lambda text: send(wire.LOG, ('warning', text)))
    subscribe(node, handler, config.names, config.joints)
    # rclpy's events executor: each message's callback straight from the middleware's event,
    # no wait set built again in Python for each (a burst is taken at DDS's pace)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=_watch, args=(link, woken, stopping, executor.wake),
                     daemon=True).start()
    with os.fdopen(ready, 'w') as said:
        said.write(READY + '\n')
    try:
        while not stopping.is_set():
            executor.spin_once(timeout_sec=1.0)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    return 0


def _watch(link: LinkEnd, woken: int, stopping: threading.Event, wake: Callable) -> None:
    """Wake the executor to end on a SIGTERM, or once the device's end of the link closed."""
    while not stopping.is_set():
        ready = wait([link.connection, woken])
        if woken in ready:
            break
        try:
            link.recv()
        except LinkClosed:
            break
    stopping.set()
    wake()


if __name__ == '__main__':
    sys.exit(main())

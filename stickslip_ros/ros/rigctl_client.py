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
The rig as ``rigctl`` reaches it: a client node for its parameters, services and topics.

Every wait is bounded by the timeout and ends early on Ctrl-C or SIGTERM; every failure is a
:class:`RigctlError` with a one-line message and the exit code ``rigctl`` returns.
"""

import os
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from stickslip_ros.rig.events import event_lines
from stickslip_ros.rig.units import Units
from stickslip_ros.ros.rigctl_view import WatchState

EXIT_REFUSED = 1       # the rig refused a value or an input, or a service failed
EXIT_USAGE = 2         # a bad command line (argparse's code)
EXIT_NO_RIG = 3        # no rig found on this ROS_DOMAIN_ID and discovery range
EXIT_TIMEOUT = 4       # the rig was found but did not answer or confirm in time
EXIT_INTERRUPTED = 130
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
STATUS_LEVELS = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN',
                 DiagnosticStatus.ERROR: 'ERROR', DiagnosticStatus.STALE: 'STALE'}
TRUE, FALSE = ('true', 'yes', 'on', '1'), ('false', 'no', 'off', '0')


class RigctlError(Exception):
    """A failure told to the user in one line; ``code`` is the exit code."""

    def __init__(self, message: str, code: int = EXIT_REFUSED):
        super().__init__(message)
        self.code = code


class Interrupted(Exception):
    """Ctrl-C (SIGINT) or SIGTERM arrived while waiting for the rig."""


def discovery() -> str:
    """Return where this process looks for the rig: its domain id and discovery range."""
    where = (f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID") or "0 (unset)"}, '
             'ROS_AUTOMATIC_DISCOVERY_RANGE='
             f'{os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "SUBNET (unset)"}')
    peers = os.environ.get('ROS_STATIC_PEERS')
    return where + (f', ROS_STATIC_PEERS={peers}' if peers else '')


def _bool(text: str) -> bool:
    if text.lower() not in TRUE + FALSE:
        raise ValueError(text)
    return text.lower() in TRUE


# rcl_interfaces type -> (parser of a command line value, what the value must be)
PARSERS = {
    ParameterType.PARAMETER_DOUBLE: (float, 'a floating-point parameter: {!r} is not a number'),
    ParameterType.PARAMETER_INTEGER: (int, 'an integer parameter: {!r} is not an integer'),
    ParameterType.PARAMETER_BOOL: (_bool, 'a boolean parameter: {!r} is not true or false'),
    ParameterType.PARAMETER_STRING: (str, ''),
}


def parse_value(name: str, text: str, type_: int):
    """Return ``text`` as a value of the parameter type ``type_`` (rcl_interfaces)."""
    if type_ not in PARSERS:
        raise RigctlError(f'{name} is a {Parameter.Type(type_).name} parameter, which rigctl '
                          'cannot set', EXIT_USAGE)
    parse, refusal = PARSERS[type_]
    try:
        return parse(text)
    except ValueError:
        raise RigctlError(f'{name} is {refusal.format(text)}', EXIT_USAGE) from None


class RigControl(Node):
    """A client of one rig: its parameters, services and topics, with one-line failures."""

    def __init__(self, rig: str, timeout: float, stop, **kwargs):
        super().__init__(f'rigctl_{os.getpid()}', start_parameter_services=False, **kwargs)
        self.rig = rig
        self.timeout = timeout
        self._stop = stop
        self._rig_parameters = AsyncParameterClient(self, rig)
        self._rig_services = {}
        self._samplers = []

    def stopping(self) -> bool:
        """Whether Ctrl-C or SIGTERM asked this program to end."""
        return self._stop.is_set()

    def spin_for(self, seconds: float):
        """Handle the rig's messages for a while (or until a signal arrives)."""
        end = time.monotonic() + seconds
        while not self.stopping():
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=left)

    def spin_until(self, done, failure: str, code: int = EXIT_TIMEOUT):
        """Spin until ``done()``; after the timeout fail with the message ``failure``."""
        end = time.monotonic() + self.timeout
        while not done():
            if self.stopping():
                raise Interrupted
            if time.monotonic() >= end:
                raise RigctlError(failure, code)
            self.executor.spin_once(timeout_sec=0.02)

    def _answer(self, future, what: str):
        self.spin_until(future.done, f'{self.rig} did not answer {what} within '
                                     f'{self.timeout:g} s')
        return future.result()

    # ------------------------------------------------------------- parameters

    def find_rig(self):
        """Wait for the rig's parameter services: the sign that the rig is there."""
        self.spin_until(self._rig_parameters.services_are_ready,
                        f'no rig {self.rig} found within {self.timeout:g} s on {discovery()}',
                        EXIT_NO_RIG)

    def rig_values(self, names: list) -> dict:
        """Return the named parameters' values; a name the rig does not have is an error."""
        response = self._answer(self._rig_parameters.get_parameters(list(names)), 'get_parameters')
        if len(response.values) != len(names):
            missing = [n for n in names if n not in self.rig_names()]
            raise RigctlError(f'{self.rig} has no parameter {", ".join(missing)}')
        return {n: parameter_value_to_python(v) for n, v in zip(names, response.values)}

    def rig_names(self) -> list:
        """Return the names of the rig's parameters, in the rig's order."""
        return list(self._answer(self._rig_parameters.list_parameters(), 'list_parameters')
                    .result.names)

    def rig_descriptions(self, names: list) -> dict:
        """Return the named parameters' descriptions."""
        response = self._answer(self._rig_parameters.describe_parameters(list(names)),
                                'describe_parameters')
        return {d.name: d.description for d in response.descriptors}

    def rig_set(self, name: str, text: str):
        """Set a parameter from text parsed to its declared type; return the value sent."""
        response = self._answer(self._rig_parameters.get_parameter_types([name]),
                                'get_parameter_types')
        if not response.types or response.types[0] == ParameterType.PARAMETER_NOT_SET:
            raise RigctlError(f'{self.rig} has no parameter {name}')
        type_ = response.types[0]
        value = parse_value(name, text, type_)
        parameter = Parameter(name, Parameter.Type(type_), value)
        future = self._rig_parameters.set_parameters([parameter])
        result = self._answer(future, 'set_parameters').results[0]
        if not result.successful:
            raise RigctlError(f'{self.rig} refused {name} = {value!r}: {result.reason}')
        return value

    def units(self) -> Units:
        """Return the units of the rig's inputs and outputs (its ``units``, m, k, R_S)."""
        # Imported here: the core brings numpy and scipy, which most verbs do without.
        from stickslip_ros.core import Scales
        p = self.rig_values(['units', 'm', 'k', 'R_S'])
        return Units(Scales(p['m'], p['k'], p['R_S']), p['units'])

    # --------------------------------------------------------------- services

    def call(self, srv_type, service: str, request):
        """Call one of the rig's services (``~/reset`` ...); return its response."""
        name = f'{self.rig}/{service}'
        if name not in self._rig_services:
            self._rig_services[name] = self.create_client(srv_type, name)
        client = self._rig_services[name]
        self.spin_until(client.service_is_ready,
                        f'{self.rig} offers no service {name} ({discovery()})', EXIT_NO_RIG)
        return self._answer(client.call_async(request), name)

    # ----------------------------------------------------------------- inputs

    def send_input(self, topic: str, msg, disturbance: str) -> dict:
        """
        Publish an input on ``~/<topic>`` and return the rig's event for applying it.

        The rig applies an input at its next tick and reports a ``disturbance`` event whose
        ``type`` is ``disturbance``, or refuses it with a ``rejected`` event and the reason.
        """
        answers = []

        def on_event(message):
            for event in _decode(message.data):
                if (event.get('kind'), event.get('type')) == ('disturbance', disturbance) or \
                        (event.get('kind'), event.get('input')) == ('rejected', disturbance):
                    answers.append(event)

        events = self.create_subscription(String, f'{self.rig}/events', on_event, RELIABLE)
        publisher = self.create_publisher(type(msg), f'{self.rig}/{topic}', RELIABLE)
        self.spin_until(lambda: publisher.get_subscription_count() > 0
                        and events.get_publisher_count() > 0,
                        f'{self.rig} does not subscribe to {publisher.topic_name} '
                        f'({discovery()})', EXIT_NO_RIG)
        self._rig_has_matched_our_readers()
        del answers[:]      # what came before this input is not about it
        publisher.publish(msg)
        self.spin_until(lambda: answers, f'{self.rig} did not report applying the {disturbance} '
                                         f'within {self.timeout:g} s')
        if answers[0]['kind'] == 'rejected':
            raise RigctlError(f'{self.rig} rejected the {disturbance}: '
                              f'{answers[0].get("reason")}')
        return answers[0]

    def _rig_has_matched_our_readers(self):
        """
        Wait until the rig has matched the readers this node created so far (its events).

        Our side seeing the rig's writer does not mean the rig has seen our reader: an event
        sent before that is lost to us (the topic is volatile). The rig learns our readers in
        the order we create them, and its service answers only once it has matched the
        client's reply reader; so an answer to a client created now proves it.
        """
        probe = self.create_client(GetParameters, f'{self.rig}/get_parameters')
        try:
            self.spin_until(probe.service_is_ready,
                            f'no rig {self.rig} found within {self.timeout:g} s on {discovery()}',
                            EXIT_NO_RIG)
            self._answer(probe.call_async(GetParameters.Request(names=[])), 'get_parameters')
        finally:
            self.destroy_client(probe)

    # -------------------------------------------------------------- following

    def follow_events(self, callback):
        """Call ``callback(event)`` with each event of the ``~/events`` messages, decoded."""
        def on_events(message):
            for event in _decode(message.data):
                callback(event)
        self.create_subscription(String, f'{self.rig}/events', on_events, RELIABLE)

    def follow(self, state: WatchState):
        """
        Keep ``state`` up to date from the rig's topics; return ``sample()``, to call per frame.

        Events and diagnostics arrive through this node's executor.  The per-tick topics are
        subscribed keep-last 1, best effort, by a second node that only ``sample()`` spins:
        between frames DDS keeps the latest message of each and drops the rest, so this
        program handles ten messages a topic a second rather than every tick of the rig.
        """
        def on_joints(msg):
            if len(msg.velocity) > 1 and len(msg.effort) > 1:
                stamp = msg.header.stamp
                state.on_state(stamp.sec + stamp.nanosec * 1e-9, msg.velocity[1],
                               msg.effort[1], time.monotonic())

        def on_diagnostics(msg):
            for status in msg.status:
                if status.name.startswith(f'{self.rig.rsplit("/", 1)[-1]}:'):
                    state.on_diagnostics({kv.key: kv.value for kv in status.values},
                                         f'{STATUS_LEVELS.get(status.level, status.level)} '
                                         f'{status.message}')

        self.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, RELIABLE)
        self.follow_events(state.on_event)
        sampler = Node(f'{self.get_name()}_sampler', context=self.context,
                       start_parameter_services=False)
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        subscriptions = (
            sampler.create_subscription(JointState, f'{self.rig}/joint_states', on_joints,
                                        latest),
            sampler.create_subscription(Float64, f'{self.rig}/drive_velocity',
                                        lambda m: setattr(state, 'drive_velocity', m.data),
                                        latest),
            sampler.create_subscription(String, f'{self.rig}/phase',
                                        lambda m: setattr(state, 'phase', m.data), latest))
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(sampler)
        self._samplers.append((executor, sampler))

        def sample():
            for _ in subscriptions:    # each spin handles at most one ready subscription
                executor.spin_once(timeout_sec=0.0)
        return sample

    def destroy_node(self):
        """Destroy the sampling node of ``follow`` too."""
        for executor, sampler in self._samplers:
            executor.shutdown()
            sampler.destroy_node()
        self._samplers = []
        return super().destroy_node()


def _decode(data: str) -> list:
    """Return the events of an ``~/events`` message (one JSON object per line)."""
    return [record if record is not None else {'kind': 'undecodable', 'data': line}
            for line, record in event_lines(data)]

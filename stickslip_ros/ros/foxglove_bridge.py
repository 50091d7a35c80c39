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
The rig node on Foxglove: its topics, inputs, parameters and services over a WebSocket.

:class:`FoxgloveBridge` serves what the node serves on DDS, through the node's own code:

* every topic, from each tick's messages (:class:`stickslip_ros.ros.foxglove_stream.TickStream`);
* the input topics, advertised for client publishing: a client's CDR bytes go to the node's
  subscription callback, the path a DDS message takes (the same decoding, validation, queue,
  counts and ``~/events``);
* the parameters: a set is the node's own ``set_parameters_atomically``, one parameter at a
  time as ``ros2 param set`` does (the same pre-, on- and post-set callbacks); a refusal comes
  back to the clients as a warning status with its reason, and the value in force;
* the node's own services (``~/reset``, ``~/pause``, ...): their callbacks, answered in CDR.

What a client asks runs on the node's executor thread (:class:`ExecutorCalls`), where the DDS
callbacks run, so the node never has two callers at once.  A service call waits for its answer
at most ``CALL_TIMEOUT_S``.
"""

import collections
from concurrent.futures import Future
import functools
from typing import Callable, Optional

from foxglove import (Context, MessageSchema, Parameter as FoxgloveParameter, ParameterType,
                      Schema, Service, ServiceRequest, ServiceSchema, StatusLevel)
from foxglove.websocket import Capability, ServerListener
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from stickslip_ros.rig import messages
from stickslip_ros.ros.foxglove_stream import Logger, start_server, TickStream
from stickslip_ros.sessions import CdrError, decode_strict, service_definitions

CALL_TIMEOUT_S = 5.0     # longest a client's request waits for the executor thread
FLUSH_S = 0.5            # longest a service answer waits for its tick's messages
# Services of these packages are rclpy's own (parameters, type descriptions): Foxglove has the
# parameters through its own capability.
ROS_SERVICE_PACKAGES = ('rcl_interfaces', 'type_description_interfaces')


class ExecutorCalls:
    """Run callables on a node's executor thread (through a guard condition), from any thread."""

    def __init__(self, node):
        self._node = node
        self._queue = collections.deque()
        self._closed = False
        self._guard = node.create_guard_condition(self._run)

    def post(self, fn: Callable[[], object]) -> None:
        """Run ``fn()`` on the executor thread; do not wait."""
        self._submit(fn, None)

    def call(self, fn: Callable[[], object], timeout: float = CALL_TIMEOUT_S):
        """Run ``fn()`` on the executor thread and return its result (or raise its error)."""
        future = Future()
        self._submit(fn, future)
        return future.result(timeout)      # TimeoutError after ``timeout`` seconds

    def close(self) -> None:
        """Refuse new calls, fail the waiting ones, and destroy the guard condition."""
        self._closed = True
        while self._queue:
            _, future = self._queue.popleft()
            if future is not None:
                future.set_exception(RuntimeError('the rig node is shutting down'))
        self._node.destroy_guard_condition(self._guard)

    def _submit(self, fn, future):
        if self._closed:
            raise RuntimeError('the rig node is shutting down')
        self._queue.append((fn, future))
        self._guard.trigger()

    def _run(self):
        while self._queue:
            fn, future = self._queue.popleft()
            try:
                result = fn()
            except Exception as exc:  # noqa: B902 - the caller gets it; the executor goes on
                if future is None:
                    self._node.get_logger().error(f'foxglove: {exc!r}')
                else:
                    future.set_exception(exc)
            else:
                if future is not None:
                    future.set_result(result)


def to_foxglove(parameter: Parameter) -> FoxgloveParameter:
    """Return a ROS parameter as Foxglove's (doubles typed, so 2.0 stays a double)."""
    value = parameter.value
    if isinstance(value, float):
        return FoxgloveParameter(parameter.name, value=value, type=ParameterType.Float64)
    if value is not None and not isinstance(value, (bool, int, str)):
        value = list(value)
        if value and all(isinstance(v, float) for v in value):
            return FoxgloveParameter(parameter.name, value=value,
                                     type=ParameterType.Float64Array)
    return FoxgloveParameter(parameter.name, value=value)


def to_ros(parameter: FoxgloveParameter, current: Parameter) -> Parameter:
    """
    Return the ROS parameter a Foxglove set asks for; ValueError with the reason if none.

    JSON does not tell 3 from 3.0: a whole number for an integer parameter is an integer
    (doubles are completed by the node's pre-set callback).
    """
    value = parameter.get_value()
    if value is None:
        raise ValueError('a parameter of the rig cannot be unset')
    if (current.type_ == Parameter.Type.INTEGER and isinstance(value, float)
            and value.is_integer()):
        value = int(value)
    try:
        return Parameter(parameter.name, value=value)
    except TypeError as exc:
        raise ValueError(str(exc)) from None


def _schema(name: str, definition: str) -> MessageSchema:
    return MessageSchema(encoding='cdr', schema=Schema(name=name, encoding='ros2msg',
                                                       data=definition.encode('utf-8')))


class FoxgloveBridge(ServerListener):
    """
    The node's Foxglove server (:meth:`start` reads the parameters foxglove, foxglove_*).

    The node hands it each tick (:meth:`tick`) and its diagnostics (:meth:`publish`), and
    :meth:`close` at teardown; ``log(level, text)`` takes its log lines (the node's queue, as
    the sender thread logs too).  ``port`` is the bound port (a free one for port 0).
    """

    @classmethod
    def start(cls, node, units, log: Logger, inputs=None) -> Optional['FoxgloveBridge']:
        """
        Return the bridge of ``node`` as its parameters ask, or None (off, or no port).

        ``inputs``: the subscriptions of the input topics (None: the node's own).
        """
        def value(name):
            return node.get_parameter(name).value
        if not value('foxglove'):
            return None
        bridge = cls(node, units, log, value('foxglove_host'), value('foxglove_port'),
                     priority=value('realtime_priority'), inputs=inputs)
        if bridge.server is None:
            bridge.close()
            return None
        return bridge

    def __init__(self, node, units, log: Logger, host: str, port: int, priority: int = 0,
                 inputs=None):
        self._node = node
        self._log = log
        self._calls = ExecutorCalls(node)
        names = {node.resolve_topic_name(s.topic.name) for s in messages.INPUT_TOPICS}
        self._inputs = {s.topic_name: s for s in (node.subscriptions if inputs is None
                                                  else inputs) if s.topic_name in names}
        self._advertised = {}       # (client id, client channel id) -> subscription
        self._stream = None
        self._context = context = Context()     # the channels live as long as it does
        self.server = start_server(
            host, port, self._log, name=node.get_fully_qualified_name(), context=context,
            capabilities=[Capability.ClientPublish, Capability.Parameters, Capability.Services,
                          Capability.Time],
            supported_encodings=['cdr'], server_listener=self, services=self._services())
        if self.server is None:
            return
        topics = messages.OUTPUT_TOPICS + tuple(s.topic for s in messages.INPUT_TOPICS)
        self._stream = TickStream(
            self.server, context, {t: node.resolve_topic_name(t.name) for t in topics},
            units.stamp_ns, on_error=lambda exc: self._log(
                'error', f'foxglove: publishing failed: {exc!r}'), priority=priority)
        node.add_post_set_parameters_callback(self._on_parameters_set)

    @property
    def port(self) -> int:
        """Return the port the server listens on."""
        return self.server.port

    # ------------------------------------------------------------- the node's side

    def tick(self, result, out: list) -> None:
        """Queue a tick's messages (never blocks; called on the tick thread)."""
        self._stream.tick(result, out)

    def publish(self, out: list, tau: float) -> None:
        """Queue messages made between ticks (diagnostics), stamped at ``tau``."""
        self._stream.publish(out, tau)

    def read(self) -> set:
        """Return the output topics a Foxglove client subscribes to now."""
        return self._stream.read() if self._stream is not None else set()

    @property
    def dropped(self) -> int:
        """Return the ticks not sent to Foxglove because its sender was behind."""
        return self._stream.dropped if self._stream is not None else 0

    def close(self) -> None:
        """Fail the waiting requests, send what is queued, then stop the server."""
        self._calls.close()
        if self.server is None:
            return
        self._node.remove_post_set_parameters_callback(self._on_parameters_set)
        self._stream.close(timeout=1.0)     # the sender uses the server: it stops first
        self.server.stop()

    def _on_parameters_set(self, parameters):
        self.server.publish_parameter_values([to_foxglove(p) for p in parameters])

    # ---------------------------------------------------------------- services

    def _services(self) -> list:
        services = []
        for service in self._node.services:
            if service.srv_type.__module__.split('.')[0] in ROS_SERVICE_PACKAGES:
                continue
            name, request, response = service_definitions(service.srv_type)
            services.append(Service(
                service.service_name, handler=functools.partial(self._call, service),
                schema=ServiceSchema(name, request=_schema(name + '_Request', request),
                                     response=_schema(name + '_Response', response))))
        return services

    def _call(self, service, request: ServiceRequest) -> bytes:
        """Answer a call with the service's own callback (an exception: a failed call)."""
        if request.encoding != 'cdr':
            raise ValueError(f'{service.service_name} takes cdr requests, not '
                             f'{request.encoding!r}')
        try:
            message = decode_strict(request.payload, service.srv_type.Request)
        except CdrError as exc:
            raise ValueError(f'malformed {service.service_name} request: {exc}') from None
        response = self._calls.call(
            lambda: service.callback(message, service.srv_type.Response()))
        if self._stream is not None:     # the answer after its tick's messages, as on DDS
            self._stream.flush(FLUSH_S)
        return serialize_message(response)

    # ---------------------------------------------------------------- inputs

    def on_client_advertise(self, client, channel) -> None:
        """Take a client's channel on an input topic (CDR); say why any other is refused."""
        subscription = self._inputs.get(channel.topic)
        if subscription is None:
            self._refuse(f'{channel.topic} is not an input of the rig (inputs: '
                         f'{", ".join(sorted(self._inputs))}); its messages are ignored')
        elif channel.encoding != 'cdr':
            self._refuse(f'{channel.topic}: publish in cdr, not {channel.encoding!r}; its '
                         'messages are ignored')
        else:
            self._advertised[(client.id, channel.id)] = subscription

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        """Forget a client's channel."""
        self._advertised.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        """Hand a client's message to the input's subscription callback, as DDS does."""
        subscription = self._advertised.get((client.id, client_channel_id))
        if subscription is not None:
            self._calls.post(functools.partial(subscription.callback, bytes(data)))

    def _refuse(self, reason):
        self.server.publish_status(f'foxglove: {reason}', StatusLevel.Warning)

    # -------------------------------------------------------------- parameters

    def on_get_parameters(self, client, param_names: list, request_id=None) -> list:
        """Return the named parameters (all for none)."""
        node = self._node
        names = param_names or node.list_parameters([], 0).names
        return [to_foxglove(p) for p in node.get_parameters(
            [n for n in names if node.has_parameter(n)])]

    def on_set_parameters(self, client, parameters: list, request_id=None) -> list:
        """Set each parameter as ``ros2 param set`` does; return the values in force."""
        names = [p.name for p in parameters]
        try:
            reasons = self._calls.call(functools.partial(self._set, parameters))
        except (TimeoutError, RuntimeError) as exc:
            reasons = {name: str(exc) or 'the rig node did not answer' for name in names}
        for name, reason in reasons.items():
            self._refuse(f'{name} not set: {reason}')
        return self.on_get_parameters(client, names)

    def _set(self, parameters) -> dict:
        """Set on the executor thread; return the reason of each refusal by name."""
        node, reasons = self._node, {}
        for parameter in parameters:
            try:
                if not node.has_parameter(parameter.name):
                    raise ValueError('no such parameter')
                ros = to_ros(parameter, node.get_parameter(parameter.name))
                result = node.set_parameters_atomically([ros])
            except (ValueError, ParameterException) as exc:
                reasons[parameter.name] = str(exc)
                continue
            if not result.successful:
                reasons[parameter.name] = result.reason
        return reasons

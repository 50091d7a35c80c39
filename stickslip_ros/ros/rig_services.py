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
The rig node's services: ``~/reset``, ``~/pause``, ``~/step`` and ``~/record``.

The executor thread never waits for the tick thread longer than ``SERVICE_WAIT_S``: a service
that must see its effect takes the controller's lock with that timeout, or answers busy.  It
answers after its tick's messages are published, so that a lockstep client has the state of
its step when the step returns.
"""

import contextlib
from typing import Callable

from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.rig.inputs import Pause, Reset

SERVICE_WAIT_S = 0.5       # longest a service waits for the tick thread
SERVICE_DEPTH = 1000       # requests a service queues (as rclpy's parameter services do)


@contextlib.contextmanager
def holding(lock, timeout: float = SERVICE_WAIT_S):
    """
    Hold the rig between two ticks, so that a tick is recorded whole or not at all.

    If a tick holds it for over ``timeout``, go on without: a shutdown or a stop of the
    recording must not wait for a tick that may never end.
    """
    held = lock.acquire(timeout=timeout)
    try:
        yield
    finally:
        if held:
            lock.release()


class RigServices:
    """
    The services of ``node`` over its ``controller``.

    ``take()`` queues the inputs waiting in DDS; ``on_tick(result)`` hands a tick on;
    ``flush(timeout)`` waits for the ticks handed on to be published; ``parameters`` is the
    node's ParameterHandler, ``recording`` its RecordingSink.
    """

    def __init__(self, node, controller, take: Callable[[], None], on_tick: Callable,
                 flush: Callable[[float], bool], parameters, recording):
        self._node = node
        self._controller = controller
        self._take, self._on_tick, self._flush = take, on_tick, flush
        self._parameters = parameters
        self._recording = recording
        # Deep request queues: a burst of calls is answered, not dropped by DDS.
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE)
        node.create_service(Trigger, '~/reset', self.reset, qos_profile=qos)
        node.create_service(SetBool, '~/pause', self.pause, qos_profile=qos)
        node.create_service(Trigger, '~/step', self.step, qos_profile=qos)
        node.create_service(SetBool, '~/record', self.record, qos_profile=qos)

    def _with_rig(self, response, action):
        """Run ``action()`` holding the rig, or answer busy after SERVICE_WAIT_S."""
        lock = self._controller.lock
        if not lock.acquire(timeout=SERVICE_WAIT_S):
            response.success = False
            response.message = (f'rig busy: a tick has held it for over {SERVICE_WAIT_S} '
                                'seconds; try again')
            return response
        try:
            self._take()     # what was sent before the call applies before it
            response = action()
        finally:
            lock.release()
        self._flush(SERVICE_WAIT_S)
        return response

    @staticmethod
    def _answer(response, success, tau):
        response.success = success
        response.message = f'tau={tau:.12g}'
        return response

    def reset(self, request, response):
        """Restart at tau = 0; ``setpoint`` shows the start setpoint."""
        controller = self._controller
        runs = controller.runs

        def reset():
            controller.submit(Reset())
            self._on_tick(controller.tick(0, all_queued=True))
            response.success = controller.runs > runs
            response.message = f'reset to tau=0; now tau={controller.tau:.12g}'
            return response
        response = self._with_rig(response, reset)
        if response.success:
            self._parameters.show_setpoint(controller.start_setpoint)
        return response

    def pause(self, request, response):
        """Pause (tau held, the state still published) or resume."""
        controller = self._controller

        def pause():
            controller.submit(Pause(bool(request.data)))
            self._on_tick(controller.tick(0, all_queued=True))
            return self._answer(response, controller.paused == request.data, controller.tau)
        return self._with_rig(response, pause)

    def step(self, request, response):
        """Advance one tick while paused."""
        controller = self._controller

        def step():
            if not controller.paused:
                response.success = False
                response.message = 'not paused: ~/step advances one tick only while paused'
                return response
            result = controller.tick(1, while_paused=True, all_queued=True)
            self._on_tick(result)
            return self._answer(response, result.snapshot is not None, result.tau)
        return self._with_rig(response, step)

    def record(self, request, response):
        """Start or stop recording, through the ``record`` parameter (it shows the state)."""
        return answer_record(self._node, self._recording, request, response)


def answer_record(node, recording, request, response):
    """Set ``record`` as ~/record asks and answer with the file, or why it did not start."""
    result = node.set_parameters([Parameter('record', value=bool(request.data))])[0]
    response.success = result.successful and recording.active == request.data
    if response.success:
        response.message = recording.path
    elif not result.successful:
        response.message = result.reason
    else:       # the recorder could not open its file (the parameter reads false again)
        response.message = recording.last_error or 'the recording did not start'
    return response

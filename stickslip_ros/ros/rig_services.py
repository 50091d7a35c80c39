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

:class:`DeviceController` is what the parameter pipeline asks of the rig, for the device.

``~/reset``, ``~/pause`` and ``~/step`` are calls of the device (its firmware,
:mod:`stickslip_ros.ros.rig_firmware`), which answers each after its tick's items: a lockstep
client has the state of its step when the step returns.  The device answers busy when a tick
has held the rig for over its ``BUSY_S``; the node gives up on a device silent for ``CALL_S``.
"""

from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.rig.device import DeviceError
from stickslip_ros.rig.inputs import SetDriveLimits

SERVICE_DEPTH = 1000       # requests a service queues (as rclpy's parameter services do)
CALL_S = 30.0              # longest a service waits for the device's answer


class DeviceController:
    """What the parameter pipeline asks of a controller, for the device's."""

    def __init__(self, device, velocity_limit: float, input_limit: float):
        self._device = device
        self.velocity_limit = velocity_limit
        self._input_limit = input_limit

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


class RigServices:
    """
    The services of ``node`` over its ``device``.

    ``parameters`` is the node's ParameterHandler (a reset shows the start setpoint),
    ``recording`` its RecordingSink.
    """

    def __init__(self, node, device, parameters, recording):
        self._device, self._parameters = device, parameters
        self._node, self._recording = node, recording
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE)     # a burst is answered
        node.create_service(Trigger, '~/reset', self.reset, qos_profile=qos)
        node.create_service(SetBool, '~/pause', self.pause, qos_profile=qos)
        node.create_service(Trigger, '~/step', self.step, qos_profile=qos)
        node.create_service(SetBool, '~/record', self.record, qos_profile=qos)

    def reset(self, request, response):
        """Start the run again from the trivial solution (section 4)."""
        value = self._call(response, 'reset')
        if value is not None:
            tau, setpoint = value
            response.message = f'reset to tau=0; now tau={tau:.12g}'
            if response.success:
                self._parameters.show_setpoint(setpoint)
        return response

    def pause(self, request, response):
        """Pause (data true) or resume the ticks."""
        self._call(response, 'pause', bool(request.data))
        return response

    def step(self, request, response):
        """Advance one tick while paused."""
        self._call(response, 'step')
        return response

    def record(self, request, response):
        """Start or stop recording, through the ``record`` parameter (it shows the state)."""
        return answer_record(self._node, self._recording, request, response)

    def _call(self, response, name, *args):
        """Call the device; fill ``response`` with its answer, return the call's value."""
        try:
            ok, value = self._device.call(name, *args).result(CALL_S)
        except TimeoutError:
            response.success = False
            response.message = f'the rig device has not answered for {CALL_S} seconds'
            return None
        except DeviceError as exc:     # the device's RigBusy among them
            response.success = False
            response.message = str(exc).replace('RigBusy: ', '')
            return None
        response.success = ok
        if name != 'reset':
            response.message = f'tau={value:.12g}' if isinstance(value, float) else str(value)
        return value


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

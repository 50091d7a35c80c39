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
The rig node's parameter pipeline: a request completed, checked, applied; mirrors of state.

rclpy's three callbacks, in its order: pre-set completes the request (doubles for integers,
the rho and D* a named law implies) and builds its one
:class:`stickslip_ros.ros.rig_parameters.Candidate`, or its refusal (the refusals of rclpy's
own descriptor check are counted too); on-set accepts or refuses that candidate (nothing
changes if refused); post-set hands it to the controller, applied at the next tick.  A
parameter that shows what the rig does (``setpoint`` after a setpoint input or a reset,
``record`` after a recorder failed) is set by :meth:`ParameterHandler.mirror`, which passes
through the callbacks untouched.
"""

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from stickslip_ros.rig import limits
from stickslip_ros.rig.controller import realtime_reason
from stickslip_ros.rig.inputs import SetDriveLimits, SetParameters, SetPerturbation, \
    SetPublishClock, SetTiming
from stickslip_ros.rig.ticks import tick_dtau
from stickslip_ros.ros import rig_instruments, rig_parameters as rp
from stickslip_ros.ros.rig_recording import default_record_path
from stickslip_ros.sessions import check_record_path


class ParameterHandler:
    """
    The parameter callbacks of ``node`` for the rig ``setup`` (a RigSetup).

    ``counts`` receives ``parameters_rejected``; ``recording`` is the node's RecordingSink.
    ``params`` are the model parameters the node has handed the controller.
    """

    def __init__(self, node, setup, counts, recording):
        self._node = node
        self._controller = setup.controller
        self._scales = setup.scales
        self._counts = counts
        self._recording = recording
        self.params = setup.params
        self._request = None                    # (Candidate, reason) of the set in progress
        self._internal = False                  # a set of the node's own (mirrors)
        self._setpoint_to_mirror = None         # the last setpoint queued, for the parameter
        self._setpoint_guard = node.create_guard_condition(self._mirror_setpoint)
        node.add_pre_set_parameters_callback(self._complete_request)
        node.add_on_set_parameters_callback(self._validate_request)
        node.add_post_set_parameters_callback(self._apply_request)

    def _value(self, name):
        return self._node.get_parameter(name).value

    def _refused(self, reason):
        self._counts['parameters_rejected'] += 1
        self._node.get_logger().warning(f'parameter change refused: {reason}')

    def _complete_request(self, parameters):
        """Pre-set: complete the request and build its one candidate (or its refusal)."""
        if self._internal:
            return parameters
        out = rp.complete(parameters, self.params)
        self._request = None
        for p in out:
            # rclpy refuses these itself before on-set (an undeclared name, a descriptor's
            # type, read-only or range): counted here, once
            reason = (rp.descriptor_reason(p) if self._node.has_parameter(p.name)
                      else f'{p.name} is not a parameter of the rig')
            if reason:
                self._refused(reason)
                return out
        try:
            request = rp.candidate(out, self.params, self._value)
            reason = self._candidate_reason(request)
        except ValueError as exc:
            request, reason = None, str(exc)
        self._request = (request, reason)
        return out

    def _candidate_reason(self, request):
        """Return why the rig cannot take a (valid) candidate now: real time, record path."""
        settings = request.settings
        reason = (rig_instruments.reason(settings, self._value)
                  or limits.reason(settings, request.params, self._value))
        if reason:
            return reason
        if request.model_changed or 'real_time_factor' in settings:
            factor = settings.get('real_time_factor', self._value('real_time_factor'))
            reason = realtime_reason(request.params, self._scales.omega0 * factor)
            if reason:
                return reason
        return self._record_path_reason(settings)

    def _record_path_reason(self, settings):
        """Return why the recording a request asks for cannot write its file, or None."""
        path = settings.get('record_path')
        recording = self._recording
        if settings.get('record') and not recording.active:
            path = path or self._value('record_path') or default_record_path()
        if path == recording.path and recording.active:
            return None     # the file being recorded
        why = check_record_path(path) if path else None
        return f'cannot record to {path}: {why}' if why else None

    def _validate_request(self, parameters):
        """On-set: accept or refuse the request's candidate; nothing changes if refused."""
        if self._internal or self._request is None:
            return SetParametersResult(successful=True)
        request, reason = self._request
        if reason is not None:
            self._refused(reason)
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_request(self, parameters):
        """Post-set: hand the candidate to the rig (applied at the next tick)."""
        if self._internal or self._request is None:
            return
        request, _ = self._request
        self._request = None
        settings = request.settings
        for item in self._inputs_of(request):
            self._controller.submit(item)
        if 'input_limit' in settings:
            self._controller.input_limit = settings['input_limit']
        if 'record' in settings:
            if settings['record']:
                self._recording.switch_on()
            else:
                self._recording.switch_off()

    def _inputs_of(self, request) -> list:
        """Return the controller's inputs of an accepted candidate, in the order applied."""
        settings, log = request.settings, self._node.get_logger()
        out = []
        if request.params != self.params:
            if request.params.v != self.params.v:
                log.info('v is the drive velocity at tau=0: takes effect at ~/reset')
            self.params = request.params
            out.append(SetParameters(request.params))
        if 'tick_rate' in settings or 'real_time_factor' in settings:
            rate, factor = self._value('tick_rate'), self._value('real_time_factor')
            out.append(SetTiming(tick_dtau(self._scales.omega0, factor, rate), rate, factor))
        if request.perturbation_changed:
            out.append(SetPerturbation(request.perturbation))
            log.info('perturbation changed: takes effect at the next ~/reset')
        if 'publish_clock' in settings:
            out.append(SetPublishClock(settings['publish_clock']))
        out += rig_instruments.inputs(settings)
        if limits.VELOCITY_LIMIT in settings or limits.ACCELERATION_LIMIT in settings:
            out.append(SetDriveLimits(self._value(limits.VELOCITY_LIMIT),
                                      self._value(limits.ACCELERATION_LIMIT)))
        return out

    def mirror(self, name, value) -> None:
        """Set a parameter to what the rig already does (no input of its own)."""
        self._internal = True
        try:
            self._node.set_parameters([Parameter(name, value=value)])
        finally:
            self._internal = False

    def setpoint_queued(self, velocity) -> None:
        """Have the executor show the setpoint in the parameter (any thread)."""
        velocity = limits.limited(velocity, self._controller.velocity_limit)
        if self._setpoint_to_mirror is None and velocity == self.params.setpoint:
            return      # ros2_control sends the same command every cycle: nothing to show
        self._setpoint_to_mirror = velocity
        self._setpoint_guard.trigger()

    def _mirror_setpoint(self) -> None:
        """`setpoint` shows what the drive heads for once the queued input is applied."""
        velocity, self._setpoint_to_mirror = self._setpoint_to_mirror, None
        if velocity is not None:
            self.show_setpoint(velocity)

    def show_setpoint(self, velocity) -> None:
        """Take ``velocity`` as the setpoint in force and show it in the parameter."""
        self.params = self.params.replace(setpoint=velocity)
        self.mirror('setpoint', velocity)

    def unset_record(self) -> None:
        """Turn ``record`` false (the recording stopped) while the node runs."""
        if self._node.context.ok() and self._value('record'):
            self.mirror('record', False)

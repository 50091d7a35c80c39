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

A thin adapter over the ROS-free core: every physics call goes to
:class:`stickslip_ros.core.integrator.HybridIntegrator`.  The dimensionless time
tau advances at omega0 = sqrt(k/m) rad per wall second times
``real_time_factor``; a dedicated tick thread keeps absolute deadlines on the
steady clock (:mod:`stickslip_ros.rig.pacing`) and advances the integrator to the
tau of each due tick, so the trajectory does not depend on ``tick_rate``.
Inputs (topics, services, parameter changes) are queued by the executor
thread and applied at the next tick boundary, in order of arrival.
"""

import argparse
import collections
import datetime
import gc
import json
import math
import os
import sys
import threading
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3, WrenchStamped
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.core import (DIRECTIONS, HybridIntegrator, LAW_NAMES, MODE_NAMES, MODELS,
                                Parameters, Perturbation, PhysicalParameters, Scales)
from stickslip_ros.rig.pacing import Pacer, TickStats
from stickslip_ros.rig.topics import FLOAT_TOPICS, JOINT_NAMES, json_safe
from stickslip_ros.rig.units import check_values, SYSTEMS, Units
from stickslip_ros.ros import shutdown


def qos():
    """Reliable, keep-last 10; a new profile per endpoint, as QoS overrides modify it."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)


MODEL_FIELDS = tuple(Parameters().as_dict())
SCALE_FIELDS = ('m', 'k', 'R_S')
DIAGNOSTICS_PERIOD_NS = 1_000_000_000
SIGNAL_POLL_S = 0.05  # longest wait before the main thread sees SIGINT/SIGTERM


def _range(lo, hi):
    return {'floating_point_range': [FloatingPointRange(from_value=float(lo),
                                                        to_value=float(hi), step=0.0)]}


def _irange(lo, hi):
    return {'integer_range': [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]}


def _choice(options):
    return {'additional_constraints': 'one of: ' + ', '.join(options)}


_PAPER = Parameters.paper(law='II').as_dict()
# name: (default, description, descriptor extras).  Defaults are the paper's (section 4);
# config/rig.yaml states them again with units.
PARAMETERS = {
    # Scales of the dimensionless groups (section 3).  Read-only: they fix the meaning of
    # every published number and of the stamps, which must not change under a subscriber.
    'm': (1.0, 'mass m of the frictional device [kg]; omega0 = sqrt(k/m)',
          {**_range(1e-9, 1e9), 'read_only': True}),
    'k': (1e4, 'coupling spring stiffness k [N/m]; omega0 = sqrt(k/m), X0 = R_S/k',
          {**_range(1e-9, 1e12), 'read_only': True}),
    'R_S': (10.0, 'static friction threshold R_S [N]; forces are published in units of it '
                  'when units=dimensionless', {**_range(1e-12, 1e9), 'read_only': True}),
    # Model: system, drive, friction (Parameters of stickslip_ros.core.model).
    'model': (_PAPER['model'], "'two_mass' (Fig. 2) or 'one_mass' (Fig. 12, M -> 0, "
                               'K -> inf); changing it resets the state', _choice(MODELS)),
    'mu': (_PAPER['mu'], 'mass ratio mu = M/m [1]', _range(1e-6, 1e6)),
    'sigma': (_PAPER['sigma'], 'stiffness ratio sigma = K/k [1]', _range(1e-6, 1e6)),
    'D': (_PAPER['D'], 'internal damping D = d/(2 m omega0) [1]', _range(0.0, 100.0)),
    'v': (_PAPER['v'], 'initial drive velocity v = V/(X0 omega0) [1]; used at reset',
          _range(-1e4, 1e4)),
    'a': (_PAPER['a'], 'drive deceleration a = A/(X0 omega0^2) [1]; the drive velocity ramps '
                       'towards the setpoint at |a|', _range(-1e3, 0.0)),
    'u': (_PAPER['u'], 'harmonic permanent disturbance amplitude u = U/X0 [1], eq. (7)',
          _range(0.0, 1e4)),
    'alpha': (_PAPER['alpha'], 'harmonic frequency ratio alpha = Omega/omega0 [1], eq. (7)',
              _range(0.0, 1e3)),
    'setpoint': (_PAPER['setpoint'], 'target drive velocity [1, dimensionless]; also set by '
                                     'the ~/drive_setpoint topic (in the published units)',
                 _range(-1e4, 1e4)),
    'law': (_PAPER['law'], "friction law: 'I'..'IV' set rho and D_star (section 2); 'custom' "
                           'takes them as given', _choice(LAW_NAMES)),
    'rho': (_PAPER['rho'], 'rho = R_D/R_S [1], dynamic friction at the origin (<= 1); '
                           "setting it makes the law 'custom'", _range(0.0, 1.0)),
    'D_star': (_PAPER['D_star'], 'friction slope D* = C/(2 m omega0) [1]; setting it makes the '
                                 "law 'custom'", _range(-100.0, 100.0)),
    'direction': (_PAPER['direction'], "'forward_only' (the paper's restriction, eqs. 8-9) or "
                                       "'bidirectional' (the sgn law of eq. 1)",
                  _choice(DIRECTIONS)),
    'perturbation_size': (0.0, 'size of the seeded tiny kick of all four state components '
                               'at reset (law III, Fig. 4); 0 for none; takes effect at reset',
                          _range(0.0, 1.0)),
    'perturbation_seed': (0, 'seed of that kick; takes effect at reset', _irange(0, 2**31 - 1)),
    # Real time and interfaces.
    'units': ('si', "units of the published values and of the inputs: 'si' (m, m/s, N) or "
                    "'dimensionless' (the paper's xi, xi', F); stamps are seconds either way",
              {**_choice(SYSTEMS), 'read_only': True}),
    'tick_rate': (1000.0, 'integration and publishing tick [Hz]', _range(1.0, 5000.0)),
    'real_time_factor': (1.0, 'simulated seconds per wall second', _range(1e-3, 1e3)),
    'publish_clock': (True, 'publish the simulation time on /clock (for use_sim_time nodes)',
                      {}),
    'start_paused': (False, 'start paused (lockstep use through ~/step)', {'read_only': True}),
    'realtime_priority': (0, 'SCHED_FIFO priority of the tick thread (1-99, needs the '
                             'privilege); 0 keeps normal scheduling',
                          {**_irange(0, 99), 'read_only': True}),
    'input_limit': (1e4, 'largest accepted magnitude of a topic input, dimensionless; larger '
                         'ones are rejected as absurd', _range(1e-6, 1e12)),
    'record': (False, 'record the session to MCAP (also the ~/record service)', {}),
    'record_path': ('', "MCAP file of the next recording; '' for sessions/<UTC timestamp>.mcap",
                    {}),
    'record_queue_size': (100000, 'messages the recorder may hold before it drops',
                          {**_irange(16, 10_000_000), 'read_only': True}),
}


def _stamp(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def default_record_path(now=None):
    """sessions/<UTC timestamp>.mcap, relative to the working directory."""
    now = now or datetime.datetime.now(datetime.timezone.utc)
    return f'sessions/{now.strftime("%Y%m%dT%H%M%S.%fZ")}.mcap'


class RigNode(Node):
    """The virtual friction rig: publishes its state every tick, takes drive and disturbances."""

    def __init__(self, **kwargs):
        super().__init__('rig', **kwargs)
        self._lock = threading.RLock()
        self._declare_parameters()
        self._params = Parameters.from_dict(
            {name: self.get_parameter(name).value for name in MODEL_FIELDS}).validate()
        self._scales = Scales(*(self.get_parameter(n).value for n in SCALE_FIELDS))
        self._units = Units(self._scales, self.get_parameter('units').value)
        self._tick_rate = self.get_parameter('tick_rate').value
        self._real_time_factor = self.get_parameter('real_time_factor').value
        self._publish_clock = self.get_parameter('publish_clock').value
        self._input_limit = self.get_parameter('input_limit').value
        # Events of the initial state (a perturbation) come out of the first advance().
        self._rig = self._new_integrator(self._params)
        self._pending_events = []

        self._inputs = collections.deque()   # filled by the executor thread, drained per tick
        self._paused = self.get_parameter('start_paused').value
        self._step_anchor = (self._rig.tau, 0)
        self._rebase = False                  # tau or rates changed outside the schedule
        self._stats = TickStats()
        self._counts = collections.Counter()  # inputs applied/rejected, parameter rejections
        self._recorder = None
        self._recorder_path = ''
        self._recorder_error = ''
        self._last_snapshot = None
        self._diag_prev = None

        self.add_pre_set_parameters_callback(self._complete_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._create_interfaces()
        # rclpy's logger costs ~0.7 ms a line (it inspects the caller's frame): the tick
        # thread queues its lines and the executor thread writes them.
        self._log_lines = collections.deque()
        self._log_timer = self.create_timer(0.05, self._flush_log,
                                            clock=RclpyClock(clock_type=ClockType.STEADY_TIME))
        if self.get_parameter('record').value:
            self._start_recording()

        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='rig_ticks', daemon=True)
        self._thread.start()
        p, s = self._params, self._scales
        self.get_logger().info(
            f'rig running: law {p.law} (rho={p.rho}, D*={p.D_star}), mu={p.mu}, sigma={p.sigma}, '
            f'D={p.D}, v={p.v:.6g}, a={p.a}, u={p.u}, alpha={p.alpha}; omega0={s.omega0:.6g} '
            f'rad/s, X0={s.X0:.6g} m; {self._tick_rate:g} Hz ticks, real_time_factor '
            f'{self._real_time_factor:g}, units {self._units.system}'
            + (', paused' if self._paused else ''))

    # ------------------------------------------------------------------ setup

    def _declare_parameters(self):
        for name, (default, description, extras) in PARAMETERS.items():
            descriptor = ParameterDescriptor(name=name, description=description, **extras)
            self.declare_parameter(name, default, descriptor)

    def _create_interfaces(self):
        qos_options = QoSOverridingOptions.with_default_policies
        self._float_pubs = [
            (self.create_publisher(Float64, '~/' + topic, qos(),
                                   qos_overriding_options=qos_options()), field, kind)
            for topic, field, kind in FLOAT_TOPICS]
        self._joint_pub = self.create_publisher(JointState, '~/joint_states', qos(),
                                                qos_overriding_options=qos_options())
        self._wrench_pub = self.create_publisher(WrenchStamped, '~/contact_wrench', qos(),
                                                 qos_overriding_options=qos_options())
        self._phase_pub = self.create_publisher(String, '~/phase', qos(),
                                                qos_overriding_options=qos_options())
        self._events_pub = self.create_publisher(String, '~/events', qos(),
                                                 qos_overriding_options=qos_options())
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos(),
                                               qos_overriding_options=qos_options())
        self._clock_pub = self.create_publisher(Clock, '/clock', qos(),
                                                qos_overriding_options=qos_options())

        self._subs = [
            self.create_subscription(Float64, '~/drive_setpoint', self._on_setpoint, qos(),
                                     qos_overriding_options=qos_options()),
            self.create_subscription(Empty, '~/disturbance/stop', self._on_stop, qos(),
                                     qos_overriding_options=qos_options()),
            self.create_subscription(Vector3, '~/disturbance/impulse', self._on_impulse, qos(),
                                     qos_overriding_options=qos_options()),
            self.create_subscription(Vector3, '~/disturbance/displacement',
                                     self._on_displacement, qos(),
                                     qos_overriding_options=qos_options()),
        ]
        self._srvs = [
            self.create_service(Trigger, '~/reset', self._on_reset),
            self.create_service(SetBool, '~/pause', self._on_pause),
            self.create_service(Trigger, '~/step', self._on_step),
            self.create_service(SetBool, '~/record', self._on_record),
        ]

    def _new_integrator(self, params):
        """Return a rig in the trivial solution with the perturbation now in force."""
        # No energy audit: the node never reports it, and its batched integration would
        # cost one tick ~3 ms every 1024 ticks.
        return HybridIntegrator(params, perturbation=self._perturbation(), audit_energy=False)

    def _perturbation(self):
        size = self.get_parameter('perturbation_size').value
        if size == 0.0:
            return None
        return Perturbation(size=size, seed=self.get_parameter('perturbation_seed').value)

    def _perturbation_record(self):
        """Return the perturbation a new rig starts with, for the session (resim needs it)."""
        perturbation = self._rig.perturbation
        return None if perturbation is None else {'size': perturbation.size,
                                                  'seed': perturbation.seed}

    def _log(self, level, text):
        self._log_lines.append((level, text))

    def _live_logger(self):
        """Return the node's logger; once the context is shut down, one without rosout."""
        if self.context.ok():
            return self.get_logger()
        # After SIGINT the node's rosout publisher is gone and rcl would report every line
        # as "Failed to publish log message to rosout".
        return rclpy.logging.get_logger(f'{self.get_name()}_shutdown')

    def _flush_log(self):
        logger = self._live_logger()
        while self._log_lines:
            level, text = self._log_lines.popleft()
            # One call site per severity: rclpy ties a call site to one severity.
            if level == 'error':
                logger.error(text)
            elif level == 'warning':
                logger.warning(text)
            else:
                logger.info(text)

    # ------------------------------------------------------------- parameters

    def _complete_parameters(self, parameters):
        """
        Pre-set: accept integers for floating-point parameters; keep law, rho, D* consistent.

        Naming a law I-IV sets rho and D* from its preset; naming rho or D* makes the law
        'custom' (stickslip_ros.core.model.Parameters.replace).  The implied changes are added to
        the request so that the ROS parameters always show what the rig uses.
        """
        out = []
        for p in parameters:
            declared = PARAMETERS.get(p.name)
            if (declared is not None and isinstance(declared[0], float)
                    and p.type_ == Parameter.Type.INTEGER):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        changes = {p.name: p.value for p in out if p.name in MODEL_FIELDS}
        if changes:
            try:
                candidate = self._params.replace(**changes)
            except (TypeError, ValueError):
                return out   # the validation step rejects it with the reason
            for name in ('law', 'rho', 'D_star'):
                value = getattr(candidate, name)
                if name not in changes and value != getattr(self._params, name):
                    out.append(Parameter(name, value=value))
        return out

    def _candidate(self, parameters):
        """Parameters and node settings after a change; ValueError with the reason if invalid."""
        model_changes = {}
        for p in parameters:
            if p.name not in PARAMETERS:
                continue   # qos_overrides.*, use_sim_time: rclpy's own
            value = p.value
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f'{p.name} must be finite, got {value!r}')
            if p.name in MODEL_FIELDS:
                model_changes[p.name] = value
            elif p.name == 'record_path' and not isinstance(value, str):
                raise ValueError('record_path must be a string')
        if not model_changes:
            return self._params
        try:
            return self._params.replace(**model_changes).validate()
        except TypeError as exc:
            raise ValueError(str(exc)) from exc

    def _validate_parameters(self, parameters):
        """On-set: the one place where a change is checked; nothing changes if it is refused."""
        try:
            self._candidate(parameters)
        except ValueError as exc:
            self._counts['parameters_rejected'] += 1
            self.get_logger().warning(f'parameter change rejected: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters):
        """Post-set: queue model changes for the next tick; apply node settings."""
        names = {p.name for p in parameters}
        candidate = self._candidate(parameters)
        with self._lock:
            if candidate != self._params:
                changed = tuple(n for n in MODEL_FIELDS
                                if getattr(candidate, n) != getattr(self._params, n))
                self._params = candidate
                self._inputs.append(('parameters', candidate, changed, None))
            if names & {'tick_rate', 'real_time_factor'}:
                self._tick_rate = self.get_parameter('tick_rate').value
                self._real_time_factor = self.get_parameter('real_time_factor').value
                self._step_anchor = (self._rig.tau, 0)
                self._rebase = True
                # Node-level, published with the next tick: where the new tick grid starts.
                self._pending_events.append({
                    'tau': self._rig.tau, 'kind': 'timing', 'tick_rate': self._tick_rate,
                    'real_time_factor': self._real_time_factor, 'dtau': self._tau_per_tick()})
            self._publish_clock = self.get_parameter('publish_clock').value
            self._input_limit = self.get_parameter('input_limit').value
        if names & {'perturbation_size', 'perturbation_seed'}:
            self.get_logger().info('perturbation changed: takes effect at the next ~/reset')
        if 'record' in names:
            if self.get_parameter('record').value:
                self._start_recording()
            else:
                self._stop_recording()

    # ------------------------------------------------------------------ inputs

    def _reject(self, what, reason):
        self._counts['inputs_rejected'] += 1
        self._log('warning', f'{what} rejected: {reason}')

    def _on_setpoint(self, msg):
        velocity = self._units.to_velocity(msg.data)
        reason = check_values(self._input_limit, setpoint=velocity)
        if reason is None:
            # Through the parameter, so that `setpoint` shows what the drive heads for.
            result = self.set_parameters([Parameter('setpoint', Parameter.Type.DOUBLE,
                                                    float(velocity))])[0]
            reason = None if result.successful else result.reason
        if reason is not None:
            self._reject('drive setpoint', reason)
            return
        self._record_input_later('~/drive_setpoint', msg)

    def _on_stop(self, msg):
        self._inputs.append(('stop', {}, None, ('~/disturbance/stop', msg, time.time_ns())))

    def _on_impulse(self, msg):
        values = {'d_xi1_dot': self._units.to_velocity(msg.x),
                  'd_xi2_dot': self._units.to_velocity(msg.y)}
        self._queue_kick('impulse', '~/disturbance/impulse', msg, values)

    def _on_displacement(self, msg):
        values = {'d_xi1': self._units.to_position(msg.x),
                  'd_xi2': self._units.to_position(msg.y)}
        self._queue_kick('displacement', '~/disturbance/displacement', msg, values)

    def _queue_kick(self, kind, topic, msg, values):
        reason = check_values(self._input_limit, **values) or check_values(math.inf, z=msg.z)
        if reason is None and self._params.model == 'one_mass' and any(
                values[n] for n in values if n.startswith('d_xi1')):
            reason = 'the one-mass model (Fig. 12) has no xi1 degree of freedom'
        if reason is not None:
            self._reject(kind, reason)
            return
        self._inputs.append((kind, values, None, (topic, msg, time.time_ns())))

    def _record_input_later(self, topic, msg):
        # The setpoint's parameter change is already queued; attach the message to it.
        with self._lock:
            for i in range(len(self._inputs) - 1, -1, -1):
                kind, a, b, record = self._inputs[i]
                if kind == 'parameters' and record is None:
                    self._inputs[i] = (kind, a, b, (topic, msg, time.time_ns()))
                    break

    # ---------------------------------------------------------------- services

    def _on_reset(self, request, response):
        with self._lock:
            events = self._apply_inputs_locked()
            before = self._rig.snapshot()
            self._rig = self._new_integrator(self._params)
            self._step_anchor = (0.0, 0)
            self._rebase = True
            after = self._rig.snapshot()
            # Not a core event: a node-level one, so that a session shows where tau restarts.
            events.append({'tau': 0.0, 'kind': 'reset', 'mode_before': before.mode_name,
                           'mode_after': after.mode_name, 'tau_before': before.tau,
                           'perturbation': self._perturbation_record(),
                           'state': after.as_dict()})
            self._publish_locked(after, events)
        self.get_logger().info('reset: back to the trivial solution at tau=0')
        response.success = True
        response.message = 'tau=0.0'
        return response

    def _on_pause(self, request, response):
        with self._lock:
            changed = self._paused != request.data
            self._paused = request.data
            self._step_anchor = (self._rig.tau, 0)
            self._rebase = True
            tau = self._rig.tau
        if changed:
            self.get_logger().info(f'{"paused" if request.data else "resumed"} at tau={tau!r}')
        response.success = True
        response.message = f'tau={tau!r}'
        return response

    def _on_step(self, request, response):
        with self._lock:
            if not self._paused:
                response.success = False
                response.message = 'not paused: ~/step advances one tick only while paused'
                return response
            tau0, n = self._step_anchor
            self._step_anchor = (tau0, n + 1)
            target = tau0 + (n + 1) * self._tau_per_tick()
            ok = self._tick_locked(target)
            tau = self._rig.tau
        response.success = ok
        response.message = f'tau={tau!r}'
        return response

    def _on_record(self, request, response):
        # Through the parameter so that `record` shows the state.
        result = self.set_parameters([Parameter('record', value=bool(request.data))])[0]
        response.success = result.successful and (self._recorder is not None) == request.data
        response.message = self._recorder_path if response.success else (
            result.reason or self._recorder_error)
        return response

    # --------------------------------------------------------------- recording

    def _start_recording(self):
        if self._recorder is not None:
            return
        from stickslip_ros.sessions.recorder import Recorder   # mcap only when recording
        path = self.get_parameter('record_path').value or default_record_path()
        recorder = Recorder(path, self._session_metadata(),
                            queue_size=self.get_parameter('record_queue_size').value)
        if recorder.state == 'error':   # unwritable path: say so, keep running
            self._recorder_error = recorder.last_error or f'cannot record to {path}'
            self.get_logger().error(self._recorder_error)
            return
        # Channels first, with the QoS each endpoint offers (rosbag2 keeps it per channel).
        for pub, _, _ in self._float_pubs:
            recorder.add_channel(pub.topic_name, Float64, pub.qos_profile)
        for pub, msg_type in ((self._joint_pub, JointState), (self._wrench_pub, WrenchStamped),
                              (self._phase_pub, String), (self._events_pub, String),
                              (self._clock_pub, Clock), (self._diag_pub, DiagnosticArray)):
            recorder.add_channel(pub.topic_name, msg_type, pub.qos_profile)
        for sub in self._subs:
            recorder.add_channel(sub.topic_name, sub.msg_type, sub.qos_profile)
        with self._lock:
            self._recorder, self._recorder_path, self._recorder_error = recorder, path, ''
        self.get_logger().info(f'recording to {path}')

    def _stop_recording(self):
        with self._lock:
            recorder, self._recorder = self._recorder, None
        if recorder is None:
            return
        stats = recorder.close()
        if stats.get('state') == 'error':
            self._recorder_error = stats.get('last_error') or 'recording failed'
            self._live_logger().error(self._recorder_error)
        else:
            self._live_logger().info(
                f'recording finished: {self._recorder_path} ({stats.get("written")} messages, '
                f'{stats.get("dropped")} dropped)')

    def _session_metadata(self):
        metadata = {'parameters': {name: self.get_parameter(name).value
                                   for name in PARAMETERS}}
        physical = PhysicalParameters.from_dimensionless(self._params, self._scales)
        metadata.update({
            'node': self.get_fully_qualified_name(),
            'units': self._units.system,
            'omega0': repr(self._scales.omega0),
            'X0': repr(self._scales.X0),
            'tau_at_start': repr(self._rig.tau),
            'physical_parameters': json.dumps(json_safe(vars(physical))),
            'time': 'log time = wall time of publish/receipt; publish time = simulation time',
        })
        return metadata

    def _record(self, topic, msg, log_ns, sim_ns):
        recorder = self._recorder
        if recorder is not None:
            recorder.record(topic, msg, log_ns, sim_ns)

    # ------------------------------------------------------------------- ticks

    def _tau_rate(self):
        return self._scales.omega0 * self._real_time_factor

    def _tau_per_tick(self):
        return self._tau_rate() / self._tick_rate

    def _run(self):
        """Tick thread: sleep to each absolute deadline, then tick."""
        self._set_realtime_priority(self.get_parameter('realtime_priority').value)
        with self._lock:
            pacer = Pacer(self._tick_rate, self._tau_rate(), time.monotonic_ns(),
                          tau=self._rig.tau)
        next_diag = time.monotonic_ns() + DIAGNOSTICS_PERIOD_NS
        while not self._stop.is_set():
            with self._lock:
                if self._rebase:
                    pacer.rebase(self._rig.tau, self._tick_rate, self._tau_rate())
                    self._rebase = False
                deadline = pacer.next_deadline_ns
            now = time.monotonic_ns()
            if deadline > now:
                time.sleep(min(deadline - now, 100_000_000) / 1e9)
                now = time.monotonic_ns()
                if now < deadline:
                    continue
            try:
                with self._lock:
                    if self._rebase:
                        continue   # a change arrived while sleeping: plan again
                    tick = pacer.catch_up(now)
                    self._stats.record(now, tick.lateness_ns, tick.missed, pacer.period_ns)
                    self._tick_locked(None if self._paused else tick.tau)
                    if self._paused:
                        pacer.rebase(self._rig.tau)
                if now >= next_diag:
                    next_diag = max(next_diag + DIAGNOSTICS_PERIOD_NS, now)
                    self._publish_diagnostics()
            except Exception as exc:  # never let the tick thread die silently
                if not self.context.ok():
                    break
                self._log('error', f'tick failed: {exc!r}')
                time.sleep(0.1)

    def _set_realtime_priority(self, priority):
        if not priority:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            self._log('info', f'tick thread runs SCHED_FIFO priority {priority}')
        except (AttributeError, OSError) as exc:
            self._log('warning', f'realtime_priority {priority} not available: {exc}; '
                      'normal scheduling')

    def _tick_locked(self, target):
        """Apply queued inputs, advance to ``target`` (None: hold), publish; False on failure."""
        try:
            rig = self._rig
            events = self._apply_inputs_locked()
            # After a model change the tick holds at tau=0: its target was on the old grid.
            if target is not None and self._rig is rig and target > rig.tau:
                events.extend(self._rig.advance(target))
            snapshot = self._rig.snapshot()
        except (ValueError, RuntimeError, ArithmeticError) as exc:
            self._paused = True
            self._counts['integrator_errors'] += 1
            self._log('error', f'integrator failed at tau={self._rig.tau!r}: {exc}; '
                      'paused (call ~/reset)')
            return False
        return self._publish_locked(snapshot, events)

    def _apply_inputs_locked(self):
        """Apply the queued inputs in arrival order at the current tau (a tick boundary)."""
        events, self._pending_events = self._pending_events, []
        while self._inputs:
            kind, values, changed, record = self._inputs.popleft()
            tau = self._rig.tau
            try:
                if kind == 'stop':
                    events.extend(self._rig.stop_mass())
                elif kind == 'impulse':
                    events.extend(self._rig.kick(**values))
                elif kind == 'displacement':
                    events.extend(self._rig.displace(**values))
                elif kind == 'parameters':
                    events.extend(self._set_rig_parameters(values, changed))
            except ValueError as exc:
                self._reject(kind, f'{exc} (at tau={tau!r})')
                continue
            self._counts['inputs_applied'] += 1
            detail = f' {values}' if kind in ('impulse', 'displacement') else ''
            if kind == 'parameters':
                detail = ' ' + ', '.join(f'{n}={getattr(values, n)!r}' for n in changed)
            self._log('info', f'{kind}{detail} applied at tau={tau!r}')
            if record is not None:
                topic, msg, receipt_ns = record
                self._record(self.resolve_topic_name(topic), msg, receipt_ns,
                             self._units.stamp_ns(tau))
        return events

    def _set_rig_parameters(self, params, changed):
        if 'model' in changed:
            tau_before = self._rig.tau
            self._rig = self._new_integrator(params)
            self._step_anchor = (0.0, 0)
            self._rebase = True
            self._log('warning', f'model changed to {params.model}: the state was reset to '
                      'the trivial solution at tau=0')
            # Node-level, like 'reset': a session shows where tau restarts and with what.
            return [{'tau': 0.0, 'kind': 'model', 'tau_before': tau_before,
                     'parameters': params.as_dict(), 'perturbation': self._perturbation_record(),
                     'state': self._rig.snapshot().as_dict()}]
        if changed == ('setpoint',):
            return self._rig.set_setpoint(params.setpoint)
        if 'v' in changed:
            self._log('info', 'v is the drive velocity at tau=0: takes effect at ~/reset')
        return self._rig.set_parameters(params)

    def _publish_locked(self, s, events):
        """Publish one snapshot (and the events up to it); never a non-finite value."""
        u = self._units
        values = [s.xi1, s.xi2, s.xi1_dot, s.xi2_dot, s.contact_force, s.eta, s.eta_dot]
        if not all(math.isfinite(x) for x in values):
            self._paused = True
            self._counts['integrator_errors'] += 1
            self._log('error', f'non-finite state at tau={s.tau!r}: {s}; not published, '
                      'paused (call ~/reset)')
            return False
        wall_ns = time.time_ns()
        sim_ns = u.stamp_ns(s.tau)
        stamp = _stamp(sim_ns)
        out = []
        convert = {'position': u.position, 'velocity': u.velocity, 'force': u.force}
        for pub, field, kind in self._float_pubs:
            out.append((pub, Float64(data=float(convert[kind](getattr(s, field))))))
        joints = JointState()
        joints.header.stamp = stamp
        joints.header.frame_id = 'rig'
        joints.name = list(JOINT_NAMES)
        joints.position = [u.position(s.xi1), u.position(s.xi2)]
        joints.velocity = [u.velocity(s.xi1_dot), u.velocity(s.xi2_dot)]
        if self._params.model == 'two_mass':
            drive_force = self._params.sigma * (s.eta - s.xi1)   # K (y - x1) on M
        else:
            drive_force = s.xi1 - s.xi2   # one-mass: xi1 is the drive, k (y - x2) on m
        joints.effort = [u.force(drive_force), u.force(s.contact_force)]
        out.append((self._joint_pub, joints))
        wrench = WrenchStamped()
        wrench.header.stamp = stamp
        wrench.header.frame_id = 'contact'
        wrench.wrench.force.x = u.force(s.contact_force)
        out.append((self._wrench_pub, wrench))
        out.append((self._phase_pub, String(data=MODE_NAMES[s.mode])))
        for event in events:
            out.append((self._events_pub, String(data=self._event_json(event))))
        if self._publish_clock:
            out.append((self._clock_pub, Clock(clock=stamp)))
        for pub, msg in out:
            pub.publish(msg)
        recorder = self._recorder
        if recorder is not None:   # after publishing: a tick is recorded whole or not at all
            for pub, msg in out:
                recorder.record(pub.topic_name, msg, wall_ns, sim_ns)
        self._last_snapshot = s
        return True

    def _event_json(self, event):
        record = dict(event) if isinstance(event, dict) else event.as_dict()
        record['t'] = self._units.seconds(record['tau'])
        record['stick_count'] = self._rig.stick_count
        return json.dumps(json_safe(record), allow_nan=False)

    # ------------------------------------------------------------- diagnostics

    def _publish_diagnostics(self):
        with self._lock:
            window = self._stats.window()
            total = self._stats.total()
            s = self._last_snapshot
            tau = self._rig.tau
            now = time.monotonic_ns()
            prev, self._diag_prev = self._diag_prev, (now, tau)
            counts = dict(self._counts)
            recorder = self._recorder
            stick_count = self._rig.stick_count
            paused = self._paused
            tick_rate, rtf = self._tick_rate, self._real_time_factor
        achieved_rtf = math.nan
        if prev is not None and now > prev[0] and tau >= prev[1]:
            achieved_rtf = (tau - prev[1]) / self._scales.omega0 / ((now - prev[0]) / 1e9)
        rec_state, rec_values = self._recorder_diagnostics(recorder)
        values = {
            'tick_rate_target': tick_rate,
            'tick_rate_achieved': window.rate,
            'ticks_on_time_fraction': window.on_time_fraction,
            'overruns': window.overruns,
            'overruns_total': total.overruns,
            'ticks_total': total.ticks,
            'tick_period_p50_ms': window.p50_period_ns / 1e6,
            'tick_period_p99_ms': window.p99_period_ns / 1e6,
            'lateness_max_ms': window.max_lateness_ns / 1e6,
            'total_on_time_fraction': total.on_time_fraction,
            'total_tick_period_p50_ms': total.p50_period_ns / 1e6,
            'total_tick_period_p99_ms': total.p99_period_ns / 1e6,
            'total_lateness_max_ms': total.max_lateness_ns / 1e6,
            'real_time_factor_target': rtf,
            'real_time_factor_achieved': 0.0 if paused else achieved_rtf,
            'paused': paused,
            'tau': tau,
            'sim_time_s': self._units.seconds(tau),
            'phase': MODE_NAMES[s.mode] if s is not None else '',
            'stick_count': stick_count,
            'inputs_applied': counts.get('inputs_applied', 0),
            'inputs_rejected': counts.get('inputs_rejected', 0),
            'parameters_rejected': counts.get('parameters_rejected', 0),
            'integrator_errors': counts.get('integrator_errors', 0),
            'recorder_state': rec_state,
            **rec_values,
        }
        status = DiagnosticStatus(name=f'{self.get_name()}: real-time loop',
                                  hardware_id='stickslip_ros virtual friction rig')
        status.level, status.message = DiagnosticStatus.OK, 'running'
        if paused:
            status.message = 'paused'
        if window.ticks and window.on_time_fraction < 0.99:
            status.level, status.message = DiagnosticStatus.WARN, 'ticks late'
        if counts.get('integrator_errors') or rec_state == 'error':
            status.level = DiagnosticStatus.ERROR
            status.message = 'integrator error' if counts.get('integrator_errors') else \
                'recorder error'
        status.values = [KeyValue(key=k, value=_format(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        sim_ns = self._units.stamp_ns(tau)
        array.header.stamp = _stamp(sim_ns)
        self._diag_pub.publish(array)
        if recorder is not None:
            recorder.record(self._diag_pub.topic_name, array, time.time_ns(), sim_ns)

    def _recorder_diagnostics(self, recorder):
        if recorder is None:
            if self._recorder_error:
                return 'error', {'recorder_last_error': self._recorder_error}
            return 'off', {}
        stats = recorder.stats()
        state = stats.pop('state')
        if state == 'error' and not self._recorder_error:   # e.g. the disk filled up
            self._recorder_error = stats.get('last_error') or 'recording failed'
            self._log('error', self._recorder_error)
        return state, {f'recorder_{k}': ('' if v is None else v) for k, v in stats.items()}

    # ----------------------------------------------------------------- teardown

    def destroy_node(self):
        """Stop the tick thread and finalize the recording, then destroy the node."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self._stop_recording()
        self._flush_log()
        return super().destroy_node()


def _format(value):
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def parse_arguments(args=None):
    """
    Parse the node's own (non-ROS) command line flags.

    ``--record [PATH]`` switches recording on from the start (the ``record`` parameter),
    optionally to PATH (``record_path``).  Returns the parameter overrides.
    """
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    parser = argparse.ArgumentParser(prog='rig', description='The stickslip_ros rig node.')
    parser.add_argument('--record', nargs='?', const='', default=None, metavar='PATH',
                        help='record the session to MCAP (default path '
                             'sessions/<UTC timestamp>.mcap)')
    options = parser.parse_args(argv)
    overrides = []
    if options.record is not None:
        overrides.append(Parameter('record', value=True))
        if options.record:
            overrides.append(Parameter('record_path', value=options.record))
    return overrides


def main(args=None):
    """
    Run the rig node until SIGINT or SIGTERM (both finalize a recording).

    A signal only asks for shutdown (``stickslip_ros.ros.shutdown``); the main thread then stops
    the tick thread, finalizes the recording, destroys the node and shuts down, in that order.
    """
    overrides = parse_arguments(args)
    # The tick thread must get the interpreter promptly when its sleep ends, also while the
    # executor thread runs Python; the default switch interval is 5 ms.
    sys.setswitchinterval(0.0002)
    with shutdown.requested_by_signals() as stop:
        shutdown.init(args)
        node = executor = None
        try:
            if not stop.is_set():
                node = RigNode(parameter_overrides=overrides)
                executor = SingleThreadedExecutor()
                executor.add_node(node)
                # The interpreter, rclpy, numpy and scipy make ~60k long-lived objects; a full
                # cyclic collection over them holds the GIL for ~35 ms and stalls the ticks.
                # Frozen, the collector only ever scans what the running rig allocates.
                gc.freeze()
                # The wait returns at least every SIGNAL_POLL_S so that the request is seen.
                while not stop.is_set() and rclpy.ok():
                    executor.spin_once(timeout_sec=SIGNAL_POLL_S)
        except ExternalShutdownException:
            pass
        finally:
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()


if __name__ == '__main__':
    main()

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
Launch-free harness for the rig node tests (rclpy's own test style).

The rig node is created in-process on the test's Context; a second node, the
client, talks to it over DDS: it subscribes to the rig's topics, publishes
inputs and calls services and the parameter services, and one executor spins
both until a future completes or a condition holds.
"""

import math
import time
from unittest import mock

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3, WrenchStamped
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.rig.events import event_records
from stickslip_ros.ros import rig_node
from stickslip_ros.ros.rig_node import RigNode

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
# The state streams are best effort (the rig's publishers); a reliable reader would not match.
STATE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
# Events come in bursts (one per applied input): a history deep enough to keep them all.
EVENTS_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
TIMEOUT = 15.0
# A /diagnostics period for tests that read counts there (see Harness).
QUICK_DIAGNOSTICS_S = 0.1
FLOATS = ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force', 'drive', 'drive_velocity')


def stamp_ns(stamp):
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Harness:
    """A rig node plus a client node on one context, spun by one executor."""

    def __init__(self, context, diagnostics_period=None, firmware=None, **overrides):
        """
        Build the rig with these parameter ``overrides`` and discover it.

        ``diagnostics_period``: seconds between the rig's /diagnostics, for a test that reads
        its counts there and need not wait the node's own period (rig_node's
        DIAGNOSTICS_PERIOD_S, 1 s) for each; None keeps that.  ``firmware``: the device's
        firmware (``'module:name'``, e.g. ``rig_test_firmware.NAME``); None: the rig's own.
        """
        overrides.setdefault('start_paused', True)
        overrides.setdefault('tick_rate', 50.0)
        overrides.setdefault('units', 'dimensionless')
        self.context = context
        period = rig_node.DIAGNOSTICS_PERIOD_S if diagnostics_period is None else float(
            diagnostics_period)
        with mock.patch.object(rig_node, 'DIAGNOSTICS_PERIOD_S', period), \
                mock.patch.object(rig_node, 'FIRMWARE', firmware or rig_node.FIRMWARE):
            self.rig = RigNode(context=context, parameter_overrides=[
                Parameter(name, value=value) for name, value in overrides.items()])
        self.client = rclpy.create_node('rig_test_client', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.rig)
        self.executor.add_node(self.client)

        self.joints = []        # (stamp ns, position[2], velocity[2], effort[2])
        self.floats = {name: [] for name in FLOATS}
        self.events = []        # decoded JSON
        self.phases = []
        self.clock = []
        self.wrench = []
        self.diagnostics = []   # dict of key -> value
        c = self.client
        c.create_subscription(JointState, '/rig/joint_states', self._on_joints, STATE_QOS)
        for name in FLOATS:
            c.create_subscription(Float64, '/rig/' + name,
                                  lambda m, n=name: self.floats[n].append(m.data), STATE_QOS)
        c.create_subscription(String, '/rig/events',
                              lambda m: self.events.extend(event_records(m.data)), EVENTS_QOS)
        c.create_subscription(String, '/rig/phase', lambda m: self.phases.append(m.data),
                              STATE_QOS)
        c.create_subscription(Clock, '/clock',
                              lambda m: self.clock.append(stamp_ns(m.clock)), STATE_QOS)
        c.create_subscription(WrenchStamped, '/rig/contact_wrench',
                              lambda m: self.wrench.append((stamp_ns(m.header.stamp),
                                                            m.wrench.force.x)), STATE_QOS)
        c.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, QOS)
        self.pub_setpoint = c.create_publisher(Float64, '/rig/drive_setpoint', QOS)
        self.pub_stop = c.create_publisher(Empty, '/rig/disturbance/stop', QOS)
        self.pub_impulse = c.create_publisher(Vector3, '/rig/disturbance/impulse', QOS)
        self.pub_displacement = c.create_publisher(Vector3, '/rig/disturbance/displacement',
                                                   QOS)
        # Deep response queues too: a burst of calls gets all its answers.
        self.srv_reset = c.create_client(Trigger, '/rig/reset', qos_profile=SERVICE_QOS)
        self.srv_pause = c.create_client(SetBool, '/rig/pause', qos_profile=SERVICE_QOS)
        self.srv_step = c.create_client(Trigger, '/rig/step', qos_profile=SERVICE_QOS)
        self.srv_record = c.create_client(SetBool, '/rig/record', qos_profile=SERVICE_QOS)
        self.params = AsyncParameterClient(c, 'rig')
        # Discovery: every input reaches the rig and the state comes back.
        self.spin_until(lambda: all(
            p.get_subscription_count() > 0 for p in (
                self.pub_setpoint, self.pub_stop, self.pub_impulse, self.pub_displacement))
            and self.joints, what='discovery')

    def _on_joints(self, msg):
        self.joints.append((stamp_ns(msg.header.stamp), list(msg.position),
                            list(msg.velocity), list(msg.effort)))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name.startswith('rig'):
                self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def destroy(self):
        """Destroy both nodes (the context is the fixture's); idempotent."""
        if self.executor is None:
            return
        self.executor.shutdown()
        self.executor = None
        self.client.destroy_node()
        self.rig.destroy_node()

    def device(self, name, *args):
        """Return the answer of the rig's device to the call ``name(*args)``."""
        return self.rig.device.call(name, *args).result(TIMEOUT)

    # ------------------------------------------------------------------ spinning

    def spin_until(self, predicate, timeout=TIMEOUT, what='condition'):
        """Spin until ``predicate()`` holds; fail the test after ``timeout`` seconds."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f'timed out waiting for {what}')
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds):
        """Spin for a while (for benches and demos: a test waits on a condition instead)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_samples(self, n, what='joint_states samples'):
        """
        Wait for ``n`` more joint_states samples; return them.

        The rig publishes one every tick, paused too (its state again): this waits for ``n``
        ticks of the rig, however long they take.
        """
        count = len(self.joints)
        self.spin_until(lambda: len(self.joints) >= count + n, what=f'{n} {what}')
        return self.joints[count:]

    def wait(self, future, what='future'):
        """Spin until the future completes and return its result."""
        self.spin_until(future.done, what=what)
        return future.result()

    def call(self, client, request):
        """Call a service of the rig and return the response."""
        assert client.wait_for_service(timeout_sec=TIMEOUT), client.srv_name
        return self.wait(client.call_async(request), what=client.srv_name)

    # ------------------------------------------------------------------- lockstep

    def step(self, n=1):
        """Step the paused rig n ticks; return the tau reported by the last step."""
        tau = None
        for _ in range(n):
            response = self.call(self.srv_step, Trigger.Request())
            assert response.success, response.message
            tau = float(response.message.split('=')[1])
        return tau

    def pause(self, paused):
        """Pause or resume; return the tau the rig reports."""
        response = self.call(self.srv_pause, SetBool.Request(data=paused))
        assert response.success, response.message
        return float(response.message.split('=')[1])

    def joint_at(self, ns):
        """Wait for the joint_states sample stamped ``ns`` and return it."""
        def found():
            return any(j[0] == ns for j in reversed(self.joints))
        self.spin_until(found, what=f'joint_states stamped {ns}')
        return next(j for j in reversed(self.joints) if j[0] == ns)

    def wait_float(self, name, value, abs):   # noqa: A002 - as pytest.approx names it
        """
        Wait until the Float64 topic ``name`` carries ``value`` (within ``abs``).

        A Float64 has no stamp: this is how a test knows the value of a step arrived (a paused
        rig republishes each state until the next step, so it cannot be missed).
        """
        start = max(0, len(self.floats[name]) - 3)
        self.spin_until(lambda: any(math.isclose(v, value, rel_tol=0, abs_tol=abs)
                                    for v in self.floats[name][start:]),
                        what=f'{name} = {value!r}')

    def events_of(self, kind, **info):
        """Events of a kind whose fields match ``info``."""
        return [e for e in self.events if e['kind'] == kind
                and all(e.get(k) == v for k, v in info.items())]

    def wait_event(self, kind, **info):
        """Wait for an event of a kind (matching ``info``) and return the last one."""
        self.spin_until(lambda: self.events_of(kind, **info), what=f'{kind} event {info}')
        return self.events_of(kind, **info)[-1]

    def diagnostics_after(self):
        """
        Return the first diagnostics the rig builds after this call.

        Its timer runs in this executor, between spins: the next one built has the sequence
        number the node counts now (one built earlier may still be on its way).
        """
        count, sequence = len(self.diagnostics), self.rig._diagnostics_count

        def built_after():
            return [d for d in self.diagnostics[count:] if int(d['sequence']) >= sequence]
        self.spin_until(built_after, what='diagnostics')
        return built_after()[0]

    # ----------------------------------------------------------------- parameters

    def set_parameters(self, **values):
        """Set parameters through the parameter service; return the SetParametersResults."""
        assert self.params.wait_for_services(timeout_sec=TIMEOUT)
        future = self.params.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        return self.wait(future, what='set_parameters').results

    def set_parameters_atomically(self, **values):
        """Set parameters in one atomic request; return its SetParametersResult."""
        assert self.params.wait_for_services(timeout_sec=TIMEOUT)
        future = self.params.set_parameters_atomically(
            [Parameter(k, value=v) for k, v in values.items()])
        return self.wait(future, what='set_parameters_atomically').result

    def get_parameters(self, *names):
        """Get parameter values through the parameter service."""
        assert self.params.wait_for_services(timeout_sec=TIMEOUT)
        response = self.wait(self.params.get_parameters(list(names)), what='get_parameters')
        from rclpy.parameter import parameter_value_to_python
        return {n: parameter_value_to_python(v) for n, v in zip(names, response.values)}


def all_finite(harness):
    """Whether every number received from the rig is finite."""
    values = [x for j in harness.joints for part in j[1:] for x in part]
    values += [x for series in harness.floats.values() for x in series]
    values += [f for _, f in harness.wrench]
    return all(math.isfinite(x) for x in values)

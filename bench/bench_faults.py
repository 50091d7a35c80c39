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
The rig under floods, bursts, a killed subscriber and a long run; prints figures, asserts nothing.

The rig runs as its own process (config/rig.yaml, 1 kHz, every topic published); this process
talks to it over DDS.  Scenarios (``--only`` picks some):

* drain: ``--inputs`` impulses published as fast as one publisher can; the drain rate (inputs
  applied per second, from the first send to the ~/events report of the last) and the tick
  figures of the node's /diagnostics windows meanwhile; every input applied, refused or lost;
* stream: ``--rate`` impulses a second (5000) for ``--stream`` seconds, paced in 10 ms slots,
  without a reader of ~/events; the rate the rig applies them at and its ticks on time, over
  its 1 s windows inside the stream, and the ticks on time of the quiet windows before;
* services: ``--calls`` asynchronous ~/step, ~/pause and ~/reset calls at once; answers and
  the time to the last one;
* kill: a subscriber process takes every topic of the rig and is killed with SIGKILL; the
  fraction of ticks on time in the 1 s windows after the kill;
* soak: ``--soak`` seconds with random inputs (about 10 a second); simulated against wall
  time from first to last /diagnostics, ticks on time, the rig's RSS at start and end;
* signals: SIGINT, SIGTERM and SIGHUP to rigs of their own recording at 1 kHz, running and
  with a tick stuck holding the rig; the seconds from the signal to a finalized file and the
  end of the process;
* bursts: ``--burst`` asynchronous calls of each kind at once (set_parameters, ~/pause,
  ~/reset, ~/step, ~/record), from a client that keeps its replies; answers and seconds;
* double_signal: SIGINT then SIGINT (or SIGTERM) 20 ms later to a recording rig of its own;
  the seconds from the first signal to a finalized file and the end of the process.

  python bench/bench_faults.py [--only drain stream services kill soak signals bursts
  double_signal] [--soak 600]
"""

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# the tests' signalled rig (a stuck tick is a fault the node cannot be given from outside)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'test'))
from bench_rig import bench_env, start_rig, stop_rig  # noqa: E402, I100
import rclpy  # noqa: E402, I100
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                  reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)

SUBSCRIBER = r"""
import sys, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
rclpy.init()
node = rclpy.create_node('bench_victim')
best, reliable = (QoSProfile(depth=10, reliability=r) for r in
                  (ReliabilityPolicy.BEST_EFFORT, ReliabilityPolicy.RELIABLE))
for name in ('xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'contact_force', 'drive', 'drive_velocity'):
    node.create_subscription(Float64, '/rig/' + name, lambda m: None, best)
node.create_subscription(JointState, '/rig/joint_states', lambda m: None, best)
node.create_subscription(WrenchStamped, '/rig/contact_wrench', lambda m: None, best)
node.create_subscription(String, '/rig/phase', lambda m: None, best)
node.create_subscription(Clock, '/clock', lambda m: None, best)
node.create_subscription(String, '/rig/events', lambda m: None, reliable)
node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: None, reliable)
print('subscribed', flush=True)
rclpy.spin(node)
"""


def rss_kib(pid):
    """Return the resident set size of a process in KiB."""
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    return 0


def load():
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


class Client:
    """This process's node: diagnostics and events of the rig, its inputs and services."""

    def __init__(self, context):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3
        from std_msgs.msg import Empty, Float64, String
        from std_srvs.srv import SetBool, Trigger
        self.Vector3, self.Empty, self.Float64 = Vector3, Empty, Float64
        self.Trigger, self.SetBool = Trigger, SetBool
        self.node = rclpy.create_node('bench_faults', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.diagnostics = []      # (monotonic, dict)
        self.events = []           # (monotonic, dict)
        n = self.node
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, DEEP)
        self.String = String
        self.read_events(True)
        self.impulse = n.create_publisher(Vector3, '/rig/disturbance/impulse', DEEP)
        self.displacement = n.create_publisher(Vector3, '/rig/disturbance/displacement', DEEP)
        self.stop = n.create_publisher(Empty, '/rig/disturbance/stop', DEEP)
        self.setpoint = n.create_publisher(Float64, '/rig/drive_setpoint', DEEP)
        self.services = [n.create_client(Trigger, '/rig/step', qos_profile=DEEP),
                         n.create_client(SetBool, '/rig/pause', qos_profile=DEEP),
                         n.create_client(Trigger, '/rig/reset', qos_profile=DEEP)]
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not (
                self.impulse.get_subscription_count() and self.diagnostics
                and n.count_publishers('/rig/events')
                and all(c.service_is_ready() for c in self.services)):
            self.spin(0.1)

    def read_events(self, on: bool) -> None:
        """Subscribe to ~/events (every event, parsed, into ``events``), or stop."""
        if on:
            self.events_sub = self.node.create_subscription(
                self.String, '/rig/events', lambda m: self.events.extend(
                    (time.monotonic(), json.loads(line))   # one event a line
                    for line in m.data.splitlines()), DEEP)
        else:
            self.node.destroy_subscription(self.events_sub)

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name.startswith('rig'):
                self.diagnostics.append((time.monotonic(),
                                         {kv.key: kv.value for kv in status.values}))

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def windows_since(self, t):
        return [d for when, d in self.diagnostics if when > t]


def on_time(windows):
    ticks = sum(int(d['ticks_total']) and float(d['tick_rate_achieved']) for d in windows)
    fractions = [float(d['ticks_on_time_fraction']) for d in windows]
    return (min(fractions) if fractions else float('nan'),
            sum(fractions) / len(fractions) if fractions else float('nan'), ticks)


def drain(client, args):
    n = args.inputs
    applied = lambda: sum(1 for _, e in client.events  # noqa: E731
                          if e.get('kind') == 'disturbance' and e.get('type') == 'impulse')
    before = applied()
    counted = lambda d: int(d['inputs_applied']) + int(d['inputs_rejected'])  # noqa: E731
    rig_before = counted(client.diagnostics[-1][1])
    print(f'  drain: sending {n} impulses', flush=True)
    t0 = time.monotonic()
    for k in range(n):
        client.impulse.publish(client.Vector3(x=0.0, y=1e-6, z=0.0))
    sent = time.monotonic()
    # done when the rig has counted every input; its events may not all reach this reader
    deadline = sent + 120.0
    while (applied() - before < n and time.monotonic() < deadline
           and counted(client.diagnostics[-1][1]) - rig_before < n):
        client.spin(0.05)
    client.spin(0.5)
    done = max(when for when, e in client.events if e.get('type') == 'impulse')
    client.spin(2.2)
    windows = client.windows_since(t0)
    worst, mean, _ = on_time(windows[:max(1, int(done - t0) + 1)])
    last = windows[-1]
    # The rig's own count (1 Hz diagnostics): when it had taken every input.
    taken = [(when, counted(d) - rig_before) for when, d in client.diagnostics if when > t0]
    rig_done = next((when for when, k in taken if k >= n), None)
    print(f'  drain: {n} impulses sent in {sent - t0:.3f} s, the last applied {done - t0:.2f} s '
          f'after the first was sent = {n / (done - t0):.0f} inputs/s ({applied() - before} '
          f'of their events received here); ticks on time during the drain: worst 1 s '
          f'window {100 * worst:.1f} %, mean {100 * mean:.1f} %; inputs_lost '
          f'{last["inputs_lost"]}, inputs_rejected {last["inputs_rejected"]}')
    print(f'    per the rig (diagnostics): {taken[-1][1] if taken else 0} applied or refused'
          + (f', all {n} within {rig_done - t0:.1f} s (1 s resolution) = '
             f'{n / (rig_done - t0):.0f} inputs/s or more' if rig_done else '')
          + '; per 1 s window: ' + ', '.join(str(k) for _, k in taken[:12]))
    # where the inputs wait: in the controller's queue (the tick is the limit) or in DDS
    print('    queued in the rig, per 1 s window: '
          + ', '.join(d.get('inputs_queued', '?') for d in windows[:12])
          + '; ticks on time: ' + ', '.join(f'{100 * float(d["ticks_on_time_fraction"]):.0f} %'
                                            for d in windows[:12]))


def stream(client, args):
    """Send a paced stream of impulses; print the rate the rig applies them at, its ticks."""
    rate, seconds = args.rate, args.stream
    counted = lambda d: int(d['inputs_applied']) + int(d['inputs_rejected'])  # noqa: E731
    # This process reads no events meanwhile (parsing 5000 a second would take the CPU the
    # rig shares with it); the drain has a reader.
    client.read_events(False)
    quiet_from = time.monotonic()
    client.spin(3.2)                   # the baseline: windows without inputs, just before
    quiet = [d for when, d in client.diagnostics if when > quiet_from]
    print(f'  stream: {rate:g} impulses/s for {seconds:g} s', flush=True)
    slot = 0.01                        # sent in slots of 10 ms
    per_slot = max(1, round(rate * slot))
    t0 = time.monotonic()
    sent, k = 0, 0
    while sent < rate * seconds:
        for _ in range(per_slot):
            client.impulse.publish(client.Vector3(x=0.0, y=1e-6, z=0.0))
        sent += per_slot
        k += 1
        while time.monotonic() < t0 + k * slot:
            client.executor.spin_once(timeout_sec=max(0.0, t0 + k * slot - time.monotonic()))
    t_end = time.monotonic()
    client.spin(2.2)
    client.read_events(True)
    # the rig's 1 s windows that lie wholly inside the stream
    inside = [(when, d) for when, d in client.diagnostics if t0 + 1.0 < when <= t_end]
    if len(inside) < 2:
        print('    too few diagnostics windows inside the stream')
        return
    applied = (counted(inside[-1][1]) - counted(inside[0][1])) / (inside[-1][0] - inside[0][0])
    worst, mean, _ = on_time([d for _, d in inside[1:]])
    _, quiet_mean, _ = on_time(quiet)
    last = client.diagnostics[-1][1]
    print(f'  stream: {sent} impulses sent in {t_end - t0:.2f} s ({sent / (t_end - t0):.0f}/s); '
          f'the rig applied {applied:.0f} inputs/s over its {len(inside) - 1} whole 1 s windows '
          f'inside the stream, ticks on time: worst window {100 * worst:.1f} %, mean '
          f'{100 * mean:.2f} %; ticks a second, worst lateness [ms] and queued inputs at '
          f'the end, per window: '
          + ', '.join(f'{float(d["tick_rate_achieved"]):.0f} / {float(d["lateness_max_ms"]):.1f}'
                      f' / {d.get("inputs_queued", "?")}' for _, d in inside[1:])
          + f'; inputs_lost {last["inputs_lost"]}, inputs_rejected {last["inputs_rejected"]}; '
          f'without inputs, just before: {100 * quiet_mean:.2f} % on time ({len(quiet)} windows)')


def services(client, args):
    calls = []
    t0 = time.monotonic()
    for k in range(args.calls):
        service = client.services[k % 3]
        request = (client.SetBool.Request(data=True) if k % 3 == 1
                   else client.Trigger.Request())
        calls.append(service.call_async(request))
    deadline = t0 + 60.0
    while not all(c.done() for c in calls) and time.monotonic() < deadline:
        client.spin(0.01)
    answered = [c for c in calls if c.done()]
    refused = [c.result().message for c in answered if not c.result().success]
    print(f'  services: {len(answered)}/{len(calls)} calls answered in '
          f'{time.monotonic() - t0:.2f} s; {len(refused)} refused'
          + (f' (e.g. "{refused[0]}")' if refused else ''))
    client.services[1].call_async(client.SetBool.Request(data=False))
    client.spin(1.0)


def bursts(client, args):
    """500 (``--burst``) calls of each kind at once, each kind in turn: answers and seconds."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    node, n = client.node, args.burst
    params = AsyncParameterClient(node, 'rig', qos_profile=DEEP)
    record = node.create_client(client.SetBool, '/rig/record', qos_profile=DEEP)
    params.wait_for_services(timeout_sec=10.0)
    record.wait_for_service(timeout_sec=10.0)
    step, pause, reset = client.services
    kinds = [
        # model alternating, ending on the one it started with (an even count)
        ('set_parameters', lambda k: params.set_parameters([Parameter(
            'model', value='one_mass' if k % 2 == 0 else 'two_mass')]),
         lambda r: r.results[0].successful),
        ('pause', lambda k: pause.call_async(client.SetBool.Request(data=True)),
         lambda r: r.success),
        ('reset', lambda k: reset.call_async(client.Trigger.Request()), lambda r: r.success),
        ('step', lambda k: step.call_async(client.Trigger.Request()), lambda r: r.success),
        ('record', lambda k: record.call_async(client.SetBool.Request(data=False)),
         lambda r: r.success),
    ]
    figures = []
    for name, call, ok in kinds:
        t0 = time.monotonic()
        calls = [call(k) for k in range(n)]
        deadline = t0 + 120.0
        while not all(c.done() for c in calls) and time.monotonic() < deadline:
            client.executor.spin_once(timeout_sec=0.005)
        took = time.monotonic() - t0
        answered = [c.result() for c in calls if c.done()]
        figures.append(f'{name} {len(answered)}/{n} ({sum(map(ok, answered))} successful) '
                       f'in {took:.2f} s')
    print(f'  bursts: {n} calls of each kind at once, a client keeping its replies (depth '
          f'{DEEP.depth}): ' + ', '.join(figures))
    pause.call_async(client.SetBool.Request(data=False))
    client.spin(1.0)


def double_signal(env):
    """Two signals 20 ms apart to a recording rig: the seconds from the first to its file."""
    import tempfile
    from pathlib import Path
    import signalled_rig
    env = {**env, 'ROS_DOMAIN_ID': str((int(env['ROS_DOMAIN_ID']) + 51) % 232)}
    started, popen = [], signalled_rig.subprocess.Popen

    class Recorded(popen):

        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            started.append(self)
    took = []
    signalled_rig.subprocess.Popen = Recorded
    try:
        for second in (signal.SIGINT, signal.SIGTERM):
            with tempfile.TemporaryDirectory() as tmp:
                first_sent = []

                def first():
                    first_sent.append(time.monotonic())
                    started[-1].send_signal(signal.SIGINT)
                    time.sleep(0.02)
                    first_sent.append(time.monotonic())

                out, seconds, _ = signalled_rig.signal_a_recording_rig(
                    signalled_rig.RIG, Path(tmp) / 'session.mcap', second, first,
                    tick_rate=1000.0, env=env)
                total = seconds + first_sent[1] - first_sent[0]
                took.append(f'SIGINT + {signal.Signals(second).name} {total:.2f} s'
                            + (' (a traceback!)' if 'Traceback' in out else ''))
    finally:
        signalled_rig.subprocess.Popen = popen
    print('  double signal: a running rig recording at 1 kHz, two signals 20 ms apart: first '
          'signal -> file finalized and process ended (exit 0): ' + ', '.join(took))


def kill(client, args, env):
    victim = subprocess.Popen([sys.executable, '-c', SUBSCRIBER], env=env,
                              stdout=subprocess.PIPE, text=True)
    victim.stdout.readline()
    client.spin(3.0)
    t_kill = time.monotonic()
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    client.spin(args.after_kill)
    windows = client.windows_since(t_kill)
    fractions = [f'{100 * float(d["ticks_on_time_fraction"]):.1f}'
                 if 'ticks_on_time_fraction' in d else 'no figures' for d in windows]
    unpublished = [d['ticks_unpublished'] for d in windows if 'ticks_unpublished' in d]
    print(f'  kill: a subscriber to every topic killed (SIGKILL); ticks on time in the 1 s '
          f'windows after: {", ".join(fractions)} %; ticks unpublished (total): '
          f'{", ".join(unpublished)}')


def signals(env):
    """Signal recording rigs, healthy and with a stuck tick: the seconds to a finalized file."""
    import tempfile
    from pathlib import Path
    from signalled_rig import RIG, signal_a_recording_rig, stick, stuck_rig
    # a domain of their own: the bench's client must not hear these rigs
    env = {**env, 'ROS_DOMAIN_ID': str((int(env['ROS_DOMAIN_ID']) + 50) % 232)}
    for stuck in (False, True):
        took = []
        for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            with tempfile.TemporaryDirectory() as tmp:
                flag = Path(tmp) / 'stick_now'
                _, seconds, _ = signal_a_recording_rig(
                    stuck_rig(flag) if stuck else RIG, Path(tmp) / 'session.mcap', number,
                    (lambda: stick(flag)) if stuck else (lambda: None), tick_rate=1000.0,
                    env=env)
                took.append(f'{signal.Signals(number).name} {seconds:.2f} s')
        print(f'  signals: {"a tick stuck holding the rig" if stuck else "a running rig"}, '
              f'recording at 1 kHz: signal -> file finalized and process ended: '
              + ', '.join(took))


def soak(client, args, rig_pid):
    rng = random.Random(1)
    client.spin(1.2)       # what the rig published while this process did not listen, read
    rss0 = rss_kib(rig_pid)
    first = client.diagnostics[-1]
    t0 = time.monotonic()
    end = t0 + args.soak
    sent = 0
    while time.monotonic() < end:
        choice = rng.random()
        if choice < 0.6:
            client.impulse.publish(client.Vector3(x=0.0, y=rng.uniform(-0.02, 0.05), z=0.0))
        elif choice < 0.8:
            client.displacement.publish(client.Vector3(x=0.0, y=rng.uniform(-1e-4, 1e-4),
                                                       z=0.0))
        elif choice < 0.9:
            client.stop.publish(client.Empty())
        else:
            client.setpoint.publish(client.Float64(data=rng.uniform(0.0, 0.1)))
        sent += 1
        client.spin(rng.uniform(0.05, 0.15))
    client.spin(1.2)
    rss1 = rss_kib(rig_pid)
    last = client.diagnostics[-1]
    wall = last[0] - first[0]
    sim = float(last[1]['sim_time_s']) - float(first[1]['sim_time_s'])
    windows = client.windows_since(t0)
    worst, mean, _ = on_time(windows)
    print(f'  soak: {args.soak:g} s, {sent} random inputs; simulated {sim:.3f} s in {wall:.3f} s '
          f'of wall time between the first and last /diagnostics (drift {1e3 * (sim - wall):+.1f}'
          f' ms, diagnostics jitter included); ticks on time: mean window {100 * mean:.2f} %, '
          f'worst {100 * worst:.1f} %; rig RSS {rss0 / 1024:.1f} MiB at start, '
          f'{rss1 / 1024:.1f} MiB at the end; inputs_applied {last[1]["inputs_applied"]}, '
          f'rejected {last[1]["inputs_rejected"]}, lost {last[1]["inputs_lost"]}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    scenarios = ['drain', 'stream', 'services', 'kill', 'soak', 'signals', 'bursts',
                 'double_signal']
    parser.add_argument('--only', nargs='+', default=scenarios, choices=scenarios)
    parser.add_argument('--inputs', type=int, default=20000)
    parser.add_argument('--rate', type=float, default=5000.0,
                        help='impulses per second of the stream')
    parser.add_argument('--stream', type=float, default=6.0, help='seconds of the stream')
    parser.add_argument('--calls', type=int, default=1000)
    parser.add_argument('--burst', type=int, default=500, help='calls of each kind of bursts')
    parser.add_argument('--after-kill', type=float, default=5.0)
    parser.add_argument('--soak', type=float, default=600.0)
    parser.add_argument('--tick-rate', type=float, default=1000.0)
    args = parser.parse_args()
    args.record, args.realtime_priority = '', None
    env = bench_env()
    print(f'fault bench: rig at {args.tick_rate:g} Hz in its own process; machine load average '
          f'before: {load()}')
    proc, log = start_rig(args, env)
    context = Context()
    rclpy.init(context=context)
    try:
        client = Client(context)
        client.spin(2.0)
        for scenario in args.only:
            if scenario == 'drain':
                drain(client, args)
            elif scenario == 'stream':
                stream(client, args)
            elif scenario == 'services':
                services(client, args)
            elif scenario == 'kill':
                kill(client, args, env)
            elif scenario == 'signals':
                signals(env)
            elif scenario == 'bursts':
                bursts(client, args)
            elif scenario == 'double_signal':
                double_signal(env)
            else:
                soak(client, args, proc.pid)
            print(f'    (load average now {load()})')
        client.node.destroy_node()
    finally:
        stop_rig(proc)
        context.try_shutdown()
    errors = [line for line in log if 'ERROR' in line or 'Traceback' in line]
    if errors:
        print('  rig log errors:\n    ' + '\n    '.join(errors[:10]))


if __name__ == '__main__':
    main()

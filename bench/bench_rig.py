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
Real-time benchmark of the rig node; prints figures, asserts nothing.

The rig runs as its own process (config/rig.yaml, every topic published) at
``--tick-rate`` for ``--duration`` seconds.  This process watches /diagnostics
and ~/xi2_dot and, every ``--kick-period`` seconds, sends a velocity impulse
on ~/disturbance/impulse.  Figures:

* achieved tick rate, fraction of ticks on time, overruns: differences of the
  node's cumulative counters between the start and the end of the window;
* tick period p50/p99 and worst lateness: the node's 1 s windows (the worst
  window's p99 bounds the p99 over the window from above) and the node's
  histogram of every period since its start;
* achieved real-time factor: the node's figure of each 1 s window (simulated over wall
  seconds);
* CPU % of the rig: its node, device and input processes together (utime + stime from /proc
  over the window);
* disturbance latency: wall time from publishing the impulse here to
  receiving, here, the state of the tick that applied it (the node names that
  tick on ~/events; a round trip with both DDS hops), and from publishing it to
  the deadline of that tick, from the stamps (sim time = wall time - C on the
  node's schedule; C is bounded by the fastest delivery seen).

``--device-only`` runs the rig's device process
(stickslip_ros.ros.rig_firmware: the controller, every topic built and serialized each tick,
no rclpy) with this process as its driver, without DDS: ticks on time, p99 tick period and
worst lateness (the device's tick statistics over the window), impulse -> its tick's bytes
back here (a round trip over the link), the CPU of both processes.

The rig serves Foxglove as config/rig.yaml says, on a free port.  ``--foxglove`` connects a
Foxglove WebSocket client here that subscribes to every channel and reads everything (what
the Foxglove app does with every panel open); without it no client connects.
``--instruments`` turns every instrument of every measured quantity on (noise, bias, drift,
resolution, its own sample rate, a low-pass, latency; INSTRUMENTS below), so that the tick
measures and the ~/measured/... and ~/hw/joint_states topics carry measured values.

  python bench/bench_rig.py [--tick-rate 1000] [--duration 20] [--subscribe-all] [--foxglove]
                            [--instruments]
"""

import argparse
import bisect
import json
import os
import random
import re
import statistics
import subprocess
import sys
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLK_TCK = os.sysconf('SC_CLK_TCK')
# Every instrument on, in config/rig.yaml's SI units: a 1 um encoder, a tachometer, a load cell.
_POSITION = {'noise': 1e-6, 'bias': 2e-6, 'drift': 1e-7, 'resolution': 1e-6,
             'sample_rate': 500.0, 'bandwidth': 300.0, 'latency': 1}
_VELOCITY = {'noise': 1e-4, 'bias': 1e-4, 'drift': 1e-5, 'resolution': 1e-5,
             'sample_rate': 250.0, 'bandwidth': 100.0, 'latency': 2}
_FORCE = {'noise': 0.01, 'bias': 0.02, 'drift': 0.001, 'resolution': 0.005,
          'sample_rate': 1000.0, 'bandwidth': 200.0, 'latency': 3}
INSTRUMENTS = {'x1': _POSITION, 'x2': _POSITION, 'x1_dot': _VELOCITY, 'x2_dot': _VELOCITY,
               'contact_force': _FORCE, 'drive_force': _FORCE}


def cpu_seconds(pid):
    """User + system CPU seconds of a process so far."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def bench_env():
    """Return the environment of a bench run (isolated DDS, the repository importable)."""
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(101 + os.getpid() % 100))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env.setdefault('OPENBLAS_NUM_THREADS', '1')
    env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
    os.environ.update(env)
    return env


def start_rig(args, env):
    cmd = [sys.executable, '-m', 'stickslip_ros.ros.rig_main', '--ros-args',
           '--params-file', os.path.join(REPO, 'config', 'rig.yaml'),
           '-p', f'tick_rate:={float(args.tick_rate)}',
           '-p', f'record:={"true" if args.record else "false"}',
           '-p', 'foxglove_port:=0']
    if args.realtime_priority is not None:
        cmd += ['-p', f'realtime_priority:={args.realtime_priority}']
    if args.record:
        cmd += ['-p', f'record_path:={args.record}']
    if getattr(args, 'instruments', False):      # bench_faults' options have none
        cmd += ['-p', 'instruments_seed:=1']
        for quantity, settings in INSTRUMENTS.items():
            for name, value in settings.items():
                cmd += ['-p', f'instrument.{quantity}.{name}:={value!r}']
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd=REPO)
    lines = []
    ready = threading.Event()

    def drain():
        for line in proc.stdout:
            lines.append(line.rstrip())
            if 'rig running' in line:
                ready.set()
    threading.Thread(target=drain, daemon=True).start()
    if not ready.wait(60.0):
        proc.kill()
        raise SystemExit('rig did not start:\n' + '\n'.join(lines))
    return proc, lines


def stop_rig(proc):
    """Ask the rig to stop (SIGTERM: it finalizes in order); kill it after 20 s."""
    proc.terminate()
    try:
        proc.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        proc.kill()


class FoxgloveReader:
    """A Foxglove WebSocket client that subscribes to every channel and reads everything."""

    def __init__(self, port):
        from websockets.sync.client import connect
        self.ws = connect(f'ws://127.0.0.1:{port}', max_size=None, legacy=True,
                          subprotocols=['foxglove.sdk.v1', 'foxglove.websocket.v1'])
        self.channels, self.messages, self.bytes = 0, 0, 0
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        from websockets.exceptions import ConnectionClosed
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg['op'] == 'advertise':
                        subscriptions = [{'id': c['id'], 'channelId': c['id']}
                                         for c in msg['channels']]
                        self.channels += len(subscriptions)
                        self.ws.send(json.dumps({'op': 'subscribe',
                                                 'subscriptions': subscriptions}))
                elif frame[0] == 1:         # message data
                    self.messages += 1
                    self.bytes += len(frame)
        except ConnectionClosed:
            pass

    def close(self):
        self.ws.close()
        self.thread.join(timeout=5.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--tick-rate', type=float, default=1000.0)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--warmup', type=float, default=2.0)
    parser.add_argument('--kick-period', type=float, default=0.5)
    parser.add_argument('--kick', type=float, default=0.2,
                        help='impulse on mass m [m/s] (2 in units of X0 omega0)')
    parser.add_argument('--subscribe-all', action='store_true',
                        help='also subscribe here to every topic the rig publishes')
    parser.add_argument('--foxglove', action='store_true',
                        help='connect a Foxglove client that subscribes to every channel')
    parser.add_argument('--instruments', action='store_true',
                        help='every instrument of every measured quantity on (INSTRUMENTS)')
    parser.add_argument('--record', default='', help='record the session to this MCAP file')
    parser.add_argument('--device-only', action='store_true',
                        help='the device process alone, this process its driver (no DDS)')
    parser.add_argument('--realtime-priority', type=int, default=None,
                        help="override the rig's realtime_priority (SCHED_FIFO; 0: off; "
                             'default: config/rig.yaml)')
    args = parser.parse_args()
    env = bench_env()
    if args.device_only:
        return bench_device(args)

    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    load = _load()
    proc, log = start_rig(args, env)
    serving = [re.search(r'foxglove: serving ws://[^:]+:(\d+)', line) for line in log]
    port = next((int(m.group(1)) for m in serving if m), None)
    fox = FoxgloveReader(port) if args.foxglove and port else None
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_rig', context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    # the rig's state streams are best effort (stickslip_ros.rig.messages.QOS)
    state_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)

    diags = []
    xi2_dot = []          # (monotonic receive time, value)
    joints = []           # (monotonic receive time, stamp ns, xi2_dot)
    counts = {'all': 0}

    def on_diag(msg):
        for status in msg.status:
            if status.name.startswith('rig'):
                diags.append((time.monotonic(), {kv.key: kv.value for kv in status.values}))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, qos)
    impulses = []         # stamp ns of the tick that applied each impulse, from ~/events

    def on_event(msg):
        for line in msg.data.splitlines():     # a tick's events, one per line
            event = json.loads(line)
            if event.get('kind') == 'disturbance' and event.get('type') == 'impulse':
                impulses.append(round(event['t'] * 1e9))

    node.create_subscription(String, '/rig/events', on_event, qos)
    node.create_subscription(Float64, '/rig/xi2_dot',
                             lambda m: xi2_dot.append((time.monotonic_ns(), m.data)), state_qos)
    node.create_subscription(
        JointState, '/rig/joint_states',
        lambda m: joints.append((time.monotonic_ns(),
                                 m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                 m.velocity[1])), state_qos)
    if args.subscribe_all:
        def count(_):
            counts['all'] += 1
        for name in ('xi1', 'xi2', 'xi1_dot', 'contact_force', 'drive', 'drive_velocity'):
            node.create_subscription(Float64, '/rig/' + name, count, state_qos)
        node.create_subscription(WrenchStamped, '/rig/contact_wrench', count, state_qos)
        node.create_subscription(String, '/rig/phase', count, state_qos)
        node.create_subscription(Clock, '/clock', count, state_qos)
        for name in ('x1', 'x2', 'x1_dot', 'x2_dot', 'contact_force', 'drive_force'):
            node.create_subscription(Float64, '/rig/measured/' + name, count, state_qos)
        node.create_subscription(JointState, '/rig/hw/joint_states', count, state_qos)
    kick_pub = node.create_publisher(Vector3, '/rig/disturbance/impulse', qos)

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    # Discovery and warm-up.
    deadline = time.monotonic() + 20.0
    while (kick_pub.get_subscription_count() == 0 or not xi2_dot
           or not node.count_publishers('/rig/events')) and time.monotonic() < deadline:
        spin_for(0.1)
    spin_for(args.warmup)
    while not diags:
        spin_for(0.1)
    t_first_diag, first_diag = diags[-1]
    pids = [proc.pid] + [int(m.group(1)) for m in (
        re.search(r'device process pid (\d+)', line) for line in log) if m] + [
        int(m.group(1)) for m in (
            re.search(r'input process pid (\d+)', line) for line in log) if m]
    cpu0, wall0 = sum(cpu_seconds(pid) for pid in pids), time.monotonic()
    n_diag0 = len(diags)
    fox0 = (fox.messages, fox.bytes) if fox else (0, 0)

    rng = random.Random(0)
    sends = []   # monotonic_ns of each impulse sent
    end = time.monotonic() + args.duration
    next_kick = time.monotonic() + args.kick_period * rng.uniform(0.5, 1.5)
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.001)
        if time.monotonic() >= next_kick:
            sends.append(time.monotonic_ns())
            kick_pub.publish(Vector3(x=0.0, y=args.kick, z=0.0))
            next_kick += args.kick_period * rng.uniform(0.5, 1.5)
    cpu1, wall1 = sum(cpu_seconds(pid) for pid in pids), time.monotonic()
    fox1 = (fox.messages, fox.bytes) if fox else (0, 0)
    spin_for(1.2)   # the diagnostics of the last window
    t_last_diag, last_diag = diags[-1]
    windows = [d for _, d in diags[n_diag0:]]

    load_after = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    if fox is not None:
        fox.close()
    stop_rig(proc)
    node.destroy_node()
    context.try_shutdown()

    # Tick figures over the window, from the node's cumulative counters.
    def f(d, key):
        return float(d[key])
    ticks = f(last_diag, 'ticks_total') - f(first_diag, 'ticks_total')
    on_time = (f(last_diag, 'total_on_time_fraction') * f(last_diag, 'ticks_total')
               - f(first_diag, 'total_on_time_fraction') * f(first_diag, 'ticks_total'))
    overruns = f(last_diag, 'overruns_total') - f(first_diag, 'overruns_total')
    span = (windows and len(windows)) or 1
    p50s = [f(d, 'tick_period_p50_ms') for d in windows]
    p99s = [f(d, 'tick_period_p99_ms') for d in windows]
    late = [f(d, 'lateness_max_ms') for d in windows]
    rates = [f(d, 'tick_rate_achieved') for d in windows]
    factors = [f(d, 'real_time_factor_achieved') for d in windows]

    # Disturbance latency. The node reports each impulse on ~/events with the tau it took
    # effect at, the tick boundary where the applying tick starts (reliable, in order: the
    # k-th report is the k-th send); that tick publishes its state, the effect in ~/xi2_dot,
    # stamped with its end: the first joint_states stamp after the report's. (A jump in
    # xi2_dot is no detector: late in a long run the spring decelerates a kicked mass by
    # more than half the kick within its tick.)
    latencies, applied = [], []
    offset = min(r - st for r, st, _ in joints) if joints else 0
    by_stamp = sorted((st, r) for r, st, _ in joints)
    stamps = [st for st, _ in by_stamp]
    for t_send, boundary in zip(sends, impulses):
        i = bisect.bisect_right(stamps, boundary)
        if i == len(stamps):
            continue
        stamp, received = by_stamp[i]
        latencies.append((received - t_send) / 1e9)
        # sim time = wall time - C on the node's schedule (tick k is due at its deadline and
        # carries tau(k)); C <= min(receive - stamp): the applying tick was due at most at
        # its stamp + that minimum
        applied.append((stamp + offset - t_send) / 1e9)
    tick_s = 1.0 / args.tick_rate

    print(f'rig bench: tick_rate {args.tick_rate:g} Hz, {args.duration:g} s window after '
          f'{args.warmup:g} s warm-up, every topic published'
          + (', all subscribed here' if args.subscribe_all else '')
          + (f', recording to {args.record}' if args.record else '')
          + (', Foxglove client connected' if fox else '')
          + (', every instrument on' if args.instruments else '')
          + ('' if args.realtime_priority is None
             else f', realtime_priority {args.realtime_priority}'))
    print(f'  machine load average before the run: {load}; at its end: {load_after}')
    print(f'  achieved tick rate     {ticks / (t_last_diag - t_first_diag):9.1f} Hz '
          f'(1 s windows: min {min(rates):.1f}, max {max(rates):.1f}; {span} windows)')
    print(f'  real-time factor       {statistics.median(factors):9.3f} x wall time (median '
          f'of windows; min {min(factors):.3f}, max {max(factors):.3f}; target '
          f'{f(last_diag, "real_time_factor_target"):g})')
    print(f'  ticks on time          {100 * on_time / ticks:9.2f} %  ({ticks:.0f} ticks, '
          f'{overruns:.0f} overruns caught up)')
    print(f'  tick period p50        {statistics.median(p50s):9.3f} ms (median of windows)')
    print(f'  tick period p99        {max(p99s):9.3f} ms (worst window; median window '
          f'{statistics.median(p99s):.3f} ms)')
    print(f'  tick period p99, run   {f(last_diag, "total_tick_period_p99_ms"):9.3f} ms '
          f'(node histogram since its start, warm-up included; p50 '
          f'{f(last_diag, "total_tick_period_p50_ms"):.3f} ms)')
    print(f'  worst lateness         {max(late):9.3f} ms')
    print(f'  rig CPU                {100 * (cpu1 - cpu0) / (wall1 - wall0):9.1f} % of one core'
          + (' (node, device and input processes together)' if len(pids) > 2 else ''))
    if latencies:
        lat = sorted(latencies)
        print(f'  disturbance latency    {1e3 * statistics.median(lat):9.3f} ms median, '
              f'{1e3 * lat[-1]:.3f} ms max = {statistics.median(lat) / tick_s:.2f} / '
              f'{lat[-1] / tick_s:.2f} ticks ({len(lat)}/{len(sends)} impulses; '
              "send -> its tick's state received back here)")
    else:
        print(f'  disturbance latency    no effect seen for {len(sends)} impulses')
    if applied:
        ap = sorted(applied)
        print(f'  send -> applying tick  {1e3 * statistics.median(ap):9.3f} ms median, '
              f'{1e3 * ap[-1]:.3f} ms max = {statistics.median(ap) / tick_s:.2f} / '
              f'{ap[-1] / tick_s:.2f} ticks (from stamps; <= 1 tick + transport + wake-up)')
    if joints:
        delays = sorted(r - st - offset for r, st, _ in joints)
        print(f'  delivery to this proc. {delays[len(delays) // 2] / 1e6:9.3f} ms median, '
              f'{delays[int(0.99 * len(delays))] / 1e6:.3f} ms p99 above the fastest sample '
              '(the return hop in the round trip above)')
    if args.subscribe_all:
        print(f'  messages received here {counts["all"] + len(xi2_dot)}')
    if fox is not None:
        span_s = wall1 - wall0
        print(f'  Foxglove client        {(fox1[0] - fox0[0]) / span_s:9.0f} messages/s, '
              f'{(fox1[1] - fox0[1]) / span_s / 1e6:.2f} MB/s read on {fox.channels} channels '
              f'(unpublished ticks: {last_diag.get("foxglove_ticks_unpublished", "?")})')
    else:
        print('  Foxglove               ' + (f'server on port {port}, no client connected'
                                             if port else 'off (no server)'))
    fifo = [line.split(']: ')[-1] for line in log if 'SCHED_FIFO' in line or
            'realtime_priority' in line]
    print('  scheduling             ' + (fifo[0] if fifo else 'normal (realtime_priority 0)'))
    errors = [line for line in log if 'ERROR' in line or 'Traceback' in line]
    if errors:
        print('  rig log errors:\n    ' + '\n    '.join(errors[:10]))
    print(f'  machine load average after the run:  {_load()}')


def bench_device(args):
    """Run the device process with every topic read; print its figures (--device-only)."""
    from stickslip_ros.core import Impulse, Parameters, Scales
    from stickslip_ros.rig import link
    from stickslip_ros.rig.device import DeviceProcess
    from stickslip_ros.rig.hardware import Joints
    from stickslip_ros.rig.inputs import Disturb
    from stickslip_ros.rig.ticks import tick_dtau
    from stickslip_ros.rig.units import Units
    from stickslip_ros.ros.rig_firmware import RigConfig

    scales = Scales(1.0, 1e4, 10.0)         # config/rig.yaml's
    units = Units(scales, 'si')
    config = RigConfig(Parameters.paper(law='II'), tick_dtau(scales.omega0, 1.0, args.tick_rate),
                       args.tick_rate, units, Joints(), {'input_share': 0.3},
                       priority=args.realtime_priority or 0)
    got = {'ticks': 0, 'bytes': 0}
    applied = []                # monotonic ns at which a tick that applied an impulse came back

    def on_item(kind, body):
        if kind != link.TICK:
            return
        got['ticks'] += 1
        for name, data in body[2]:
            got['bytes'] += len(data)
            if name == '~/events' and b'"impulse"' in data:
                applied.append(time.monotonic_ns())
    load = _load()
    device = DeviceProcess('stickslip_ros.ros.rig_firmware:firmware', config, on_item)
    try:
        ready = device.wait_ready(120.0)
        device.call('read', None).result(5.0)
        device.call('start').result(5.0)
        time.sleep(args.warmup)
        first = device.call('stats').result(5.0)
        cpu0 = cpu_seconds(device.pid), cpu_seconds(os.getpid())
        wall0, ticks0 = time.monotonic(), got['ticks']
        sends = []
        kick = args.kick / (scales.X0 * scales.omega0)      # m/s in units of X0 omega0
        end = wall0 + args.duration
        while time.monotonic() < end:
            sends.append(time.monotonic_ns())
            device.submit([Disturb(Impulse(d_xi2_dot=kick))])
            time.sleep(args.kick_period)
        last = device.call('stats').result(5.0)
        cpu1 = cpu_seconds(device.pid), cpu_seconds(os.getpid())
        wall1 = time.monotonic()
    finally:
        device.stop()
    ticks = last.ticks - first.ticks
    span = wall1 - wall0
    print(f'device bench: tick_rate {args.tick_rate:g} Hz, {args.duration:g} s window after '
          f'{args.warmup:g} s warm-up, every topic built and serialized, no DDS; '
          f'compiled core ready in {ready["core_ready_s"]}, rclpy in the device: '
          f'{ready["rclpy_imported"]}')
    print(f'  machine load average before the run: {load}')
    print(f'  ticks on time          {100 * (last.on_time - first.on_time) / ticks:9.2f} %  '
          f'({ticks} ticks, {last.overruns - first.overruns} overruns)')
    print(f'  tick period p99, run   {last.p99_period_ns / 1e6:9.3f} ms (since the start)')
    print(f'  worst lateness, run    {last.max_lateness_ns / 1e6:9.3f} ms')
    print(f'  tick items received    {got["ticks"] - ticks0} ({device.items.lost} lost), '
          f'{got["bytes"] / 1e6:.1f} MB in all')
    lat = [(b - a) / 1e6 for a, b in zip(sends, applied)]
    if lat:
        period_ms = 1e3 / args.tick_rate
        print(f'  impulse -> tick back   {statistics.median(lat):9.3f} ms median '
              f'({statistics.median(lat) / period_ms:.2f} ticks), {max(lat):.3f} ms worst '
              f'({len(lat)} of {len(sends)})')
    print(f'  device CPU             {100 * (cpu1[0] - cpu0[0]) / span:9.1f} % of one core')
    print(f'  driver CPU             {100 * (cpu1[1] - cpu0[1]) / span:9.1f} % of one core')
    print(f'  machine load average after the run:  {_load()}')
    return 0


def _load():
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


if __name__ == '__main__':
    main()

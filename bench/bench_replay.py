#!/usr/bin/env python3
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
Benchmark replay and re-simulation; prints figures, asserts nothing.

* Replay speed in fast mode (--rate max) of a 1 kHz session in the node's form (a batch
  session: 11 messages per tick), without subscribers: the replay process's own count and
  time, and the player alone in-process (reading + pacing, publishing to nothing).
* Timing error at rate 1: a subscriber here receives /rig/xi1 (1 kHz) while the replay
  process publishes every topic; each arrival is paired with the recorded message it carries
  (by content, so a lost best-effort message moves no later pair), and
  error_i = (arrival_i - arrival_0) - (log_i - log_0), in ms (p50 / p99 / max of |error|),
  plus the replay's own publish lateness (its log line).
* The load average (``os.getloadavg()``) before and after.
* Re-simulation: a live 1 kHz session recorded by the rig node (its own process, SIGINT
  after ``--live-seconds``), re-simulated: largest deviation and time taken.

    OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH=.venv .venv/bin/python bench/bench_replay.py
"""

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(101 + os.getpid() % 100))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from stickslip_ros.core import Impulse, Parameters, simulate, Stop  # noqa: E402
from stickslip_ros.ros.replay import Player  # noqa: E402
from stickslip_ros.sessions import log_time_order  # noqa: E402
from stickslip_ros.sessions import SessionReader  # noqa: E402
from stickslip_ros.sessions.batch_session import write_session  # noqa: E402
from stickslip_ros.sessions.resim import resimulate  # noqa: E402

OMEGA0 = 100.0      # the node's default scales: tau 0.1 per 1 ms tick


def _load():
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def make_session(path, seconds):
    """Write a batch session of ``seconds`` at 1 kHz (dt = 0.1 tau at omega0 = 100)."""
    tau_end = seconds * OMEGA0
    run = simulate(Parameters.paper(law='II'), tau_end, dt=0.1,
                   disturbances=[Stop(tau=0.3 * tau_end),
                                 Impulse(tau=0.6 * tau_end, d_xi1_dot=0.0, d_xi2_dot=0.3)])
    write_session(path, run, units='si')
    return path


def replay_command(path, *args):
    return [sys.executable, '-m', 'stickslip_ros.ros.replay', str(path), *args]


def bench_fast(path):
    with SessionReader(path) as reader:
        first = reader.log_time_range[0]
        start = time.perf_counter()
        stats = Player(rate=None).play(log_time_order(reader.messages(raw=True)),
                                       lambda m: None, first)
        elapsed = time.perf_counter() - start
    print(f'  player alone (read + order + pace, no publish): {stats.published / elapsed:9.0f} '
          'msg/s')
    out = subprocess.run(replay_command(path, '--rate', 'max'), capture_output=True, text=True,
                         cwd=ROOT).stderr
    found = re.search(r'replayed (\d+) messages on (\d+) topics in ([\d.]+) s', out)
    if found:
        n, topics, seconds = int(found[1]), int(found[2]), float(found[3])
        print(f'  replay --rate max, {topics} topics, no subscriber: {n / seconds:9.0f} msg/s '
              f'({n} messages in {seconds:.2f} s)')
    else:
        print('  replay --rate max: no result line\n' + out)


def match_arrivals(recorded, arrivals):
    """
    Pair each arrival with the recorded message it carries: [(arrival ns, log ns)].

    By content (the serialized message), searching forward from the last match: a lost
    best-effort message is skipped, not paired with the next arrival, so it moves no later
    pair.  Returns the pairs and the arrivals that matched nothing.
    """
    pairs, unmatched, k = [], 0, 0
    for arrival_ns, data in arrivals:
        j = k
        while j < len(recorded) and recorded[j][1] != data:
            j += 1
        if j == len(recorded):
            unmatched += 1
            continue
        pairs.append((arrival_ns, recorded[j][0]))
        k = j + 1
    return pairs, unmatched


def bench_timing(path, seconds):
    with SessionReader(path) as reader:
        recorded = [(m.log_time, bytes(m.message))
                    for m in reader.messages('/rig/xi1', raw=True)]
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_replay_subscriber', context=context)
    arrivals = []
    # best effort: the QoS the session recorded for the state streams, which replay offers
    node.create_subscription(Float64, '/rig/xi1',
                             lambda d: arrivals.append((time.monotonic_ns(), bytes(d))),
                             QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT),
                             raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    proc = subprocess.Popen(replay_command(path, '--wait-for-subscribers', '20'),
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    # until the last recorded message arrived after the replay ended (or, if it was lost,
    # nothing arrived for a second)
    end = time.monotonic() + seconds + 60
    last_arrival = time.monotonic()
    while time.monotonic() < end:
        count = len(arrivals)
        executor.spin_once(timeout_sec=0.01)
        if len(arrivals) > count:
            last_arrival = time.monotonic()
        if proc.poll() is not None and arrivals and (
                arrivals[-1][1] == recorded[-1][1] or time.monotonic() > last_arrival + 1.0):
            break
    out = proc.stderr.read()
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()
    pairs, unmatched = match_arrivals(recorded, arrivals)
    arrived = np.array([a for a, _ in pairs])
    logs = np.array([log for _, log in pairs])
    error = (arrived - arrived[0]) - (logs - logs[0])
    jitter = np.abs(error - np.median(error)) / 1e6
    magnitude = np.abs(error) / 1e6
    print(f'  received {len(arrivals)} of {len(recorded)} /rig/xi1 messages (1 kHz, all 11 '
          f'topics replayed); each paired with its recorded message by content '
          f'({len(pairs)} paired, {unmatched} unmatched, {len(recorded) - len(pairs)} lost)')
    print(f'  arrival error relative to the first arrival |e| (ms): p50 '
          f'{np.percentile(magnitude, 50):.3f}, p99 {np.percentile(magnitude, 99):.3f}, max '
          f'{magnitude.max():.3f}')
    drift = np.median(error[-100:]) - np.median(error[:100])
    print(f'  about the median offset |e - median e| (ms): p50 {np.percentile(jitter, 50):.3f}, '
          f'p99 {np.percentile(jitter, 99):.3f}, max {jitter.max():.3f}; drift over the '
          f'session (last 100 vs first 100) {drift / 1e6:+.3f} ms')
    found = re.search(r'lateness mean (\d+) us, max (\d+) us', out)
    if found:
        print(f'  replay publish lateness after deadline: mean {found[1]} us, max {found[2]} us')


def bench_resim(directory, seconds):
    from geometry_msgs.msg import Vector3
    from std_msgs.msg import Empty
    path = os.path.join(directory, 'live.mcap')
    proc = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.rig_main', '--ros-args', '-p', 'record:=true',
         '-p', f'record_path:={path}'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        cwd=ROOT)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_replay_inputs', context=context)
    impulse = node.create_publisher(Vector3, '/rig/disturbance/impulse', 10)
    stop = node.create_publisher(Empty, '/rig/disturbance/stop', 10)
    end = time.monotonic() + 20
    while (impulse.get_subscription_count() == 0 or stop.get_subscription_count() == 0) \
            and time.monotonic() < end:
        time.sleep(0.05)
    # Inputs during the session: an impulse (0.3 X0 omega0 on m) every second, one stop.
    start = time.monotonic()
    sent = 0
    while time.monotonic() < start + seconds:
        time.sleep(1.0)
        impulse.publish(Vector3(x=0.0, y=0.03))      # SI: 0.3 in units of X0 omega0
        sent += 1
        if sent == 2:
            stop.publish(Empty())
    time.sleep(0.2)
    node.destroy_node()
    context.try_shutdown()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=30)
    start = time.perf_counter()
    report = resimulate(path)
    elapsed = time.perf_counter() - start
    print(f'  live 1 kHz session of {report.samples} ticks, {report.inputs_recorded} input '
          f'messages ({report.inputs_matched} matched), actions {report.actions}')
    print(f'  max deviation {report.max_deviation:.3g} (dimensionless), events '
          f'{report.events.recorded} with max |dtau| {report.events.max_dtau:.3g}, '
          f'{report.samples_on_grid} of {report.samples} at their tick tau; ok={report.ok}; '
          f're-simulated in {elapsed:.2f} s ({report.samples / elapsed:.0f} ticks/s)')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seconds', type=float, default=10.0,
                        help='length of the 1 kHz session replayed (default 10)')
    parser.add_argument('--timing-seconds', type=float, default=5.0,
                        help='length of the session replayed at rate 1 (default 5)')
    parser.add_argument('--live-seconds', type=float, default=5.0,
                        help='length of the live session re-simulated (default 5)')
    args = parser.parse_args(argv)
    print(f'python {sys.version.split()[0]}, {os.cpu_count()} CPUs, '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, load {_load()}')
    with tempfile.TemporaryDirectory() as directory:
        fast = make_session(os.path.join(directory, 'fast.mcap'), args.seconds)
        print(f'\n== Replay speed, fast mode ({args.seconds:g} s of 1 kHz ticks) ==')
        bench_fast(fast)
        timed = make_session(os.path.join(directory, 'timed.mcap'), args.timing_seconds)
        print(f'\n== Replay timing at rate 1 ({args.timing_seconds:g} s, over DDS) ==')
        bench_timing(timed, args.timing_seconds)
        print(f'\n== Re-simulation of a live session ({args.live_seconds:g} s at 1 kHz) ==')
        bench_resim(directory, args.live_seconds)
    print(f'\nload {_load()}')


if __name__ == '__main__':
    main()

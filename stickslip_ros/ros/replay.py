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
The ``replay`` executable: republish a recorded session on the ROS graph.

``ros2 run stickslip_ros replay <file> [options]`` publishes every recorded topic (or those
given with ``--topics``) with its recorded QoS (reliability, durability), as the recorded CDR
bytes, at the original relative timing: message i goes out at
t0 + (log_time_i - log_time_first) / rate on the steady clock (absolute deadlines, so
sleeping late never accumulates).  Messages are played in log_time order
(``stickslip_ros.sessions.log_time_order``: a reorder window absorbs the node's inputs, which
are recorded at the tick that applied them but stamped with their receipt time).

``--clock`` publishes /clock from the recorded simulation time (each message's
publish_time) instead of the recorded /clock, so that use_sim_time nodes follow the replay;
``--resim`` re-simulates the session instead (stickslip_ros.sessions.resim) and prints the report;
``--foxglove`` serves it to Foxglove instead (stickslip_ros.ros.foxglove_replay).
A file that cannot be read gives one line on stderr and exit code 2.
"""

import argparse
import math
import re
import sys
import threading
import time
import warnings

from builtin_interfaces.msg import Time
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from stickslip_ros.cli_parser import OneLineParser
from stickslip_ros.ros import shutdown
from stickslip_ros.sessions import (log_time_order, message_class, parse_offered_qos,
                                    SessionError, SessionReader)

NS = 1_000_000_000
SLEEP_SLICE_S = 0.1         # longest single sleep: shutdown is noticed within it
DEFAULT_DEPTH = 1000        # publisher history: a fast replay must not overwrite samples


class PlayStats:
    """What one pass of the player did: count, wall duration, lateness of the publishes."""

    def __init__(self):
        self.published = 0
        self.wall_ns = 0
        self.max_late_ns = 0
        self.total_late_ns = 0
        self.stopped = False

    @property
    def mean_late_ns(self):
        """Mean lateness of a publish after its deadline, in ns."""
        return self.total_late_ns / self.published if self.published else 0.0


class Player:
    """
    Pace messages by their log_time on absolute deadlines of a steady clock.

    ``rate``: playback speed factor (None: as fast as possible); ``start_ns``: skip the first
    so many ns of the recording (timing then counts from that instant); ``clock``, ``sleep``
    and ``ok`` are injectable (tests): a steady ns clock, a sleep in seconds, and whether to
    go on.
    """

    def __init__(self, rate=1.0, start_ns=0, clock=time.monotonic_ns, sleep=time.sleep,
                 ok=lambda: True):
        if rate is not None and not rate > 0.0:
            raise ValueError(f'rate must be > 0 or None (as fast as possible), got {rate!r}')
        self.rate = rate
        self.start_ns = int(start_ns)
        self._clock = clock
        self._sleep = sleep
        self._ok = ok

    def play(self, messages, publish, first_log_time):
        """
        Publish ``messages`` (log_time order) through ``publish(message)``; return PlayStats.

        ``first_log_time``: the recording's first log_time (the origin of ``start_ns``).
        """
        stats = PlayStats()
        origin = first_log_time + self.start_ns
        t0 = None
        for m in messages:
            if m.log_time < origin:
                continue
            if t0 is None:
                # Anchored when the first message is at hand: reading it and filling the
                # reorder window must not make every message late.
                t0 = self._clock()
            if not self._ok():
                stats.stopped = True
                break
            if self.rate is not None:
                deadline = t0 + round((m.log_time - origin) / self.rate)
                if not self._wait_until(deadline):
                    stats.stopped = True
                    break
                late = self._clock() - deadline
                stats.max_late_ns = max(stats.max_late_ns, late)
                stats.total_late_ns += late
            publish(m)
            stats.published += 1
        stats.wall_ns = 0 if t0 is None else self._clock() - t0
        return stats

    def _wait_until(self, deadline):
        while True:
            remaining = deadline - self._clock()
            if remaining <= 0:
                return True
            if not self._ok():
                return False
            self._sleep(min(remaining / NS, SLEEP_SLICE_S))


def qos_from_offer(offer, depth=DEFAULT_DEPTH):
    """
    Return the QoSProfile to republish a recorded topic with.

    Reliability and durability as recorded (rosbag2 stores no usable history or depth for an
    offer, so keep-last ``depth``); deadline, lifespan and liveliness are left at their
    defaults, as ``ros2 bag play`` does.  Older bags' integer policies are understood.
    """
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    offer = offer or {}
    for key, policy in (('reliability', ReliabilityPolicy), ('durability', DurabilityPolicy)):
        value = offer.get(key)
        try:
            if isinstance(value, str):
                value = policy.get_from_short_key(value)
            if not isinstance(value, int):
                continue
            chosen = policy(value)
        except (KeyError, ValueError):
            continue
        if chosen.name not in ('SYSTEM_DEFAULT', 'UNKNOWN', 'BEST_AVAILABLE'):
            setattr(qos, key, chosen)
    return qos


def _rate(text):
    """Return a playback speed factor > 0, or None for 'max' / 0 (as fast as possible)."""
    word = text.strip().lower()
    if word in ('max', 'inf'):
        return None
    try:
        value = float(word)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a speed factor (2, 0.5) or 'max', got {text!r}") from None
    if value == 0.0:
        return None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be > 0, or 0 / 'max', got {text}")
    return value


_SECONDS = {'': 1.0, 's': 1.0, 'ms': 1e-3, 'us': 1e-6, 'ns': 1e-9, 'min': 60.0}
_DURATION = re.compile(r'^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-z]*)\s*$')


def _seconds(text):
    """Return a duration >= 0 in seconds: '5', '5s', '2.5 s', '500ms', '1min'."""
    m = _DURATION.match(text.lower())
    if m is None or m.group(2) not in _SECONDS:
        raise argparse.ArgumentTypeError(
            f'expected seconds such as 5, 5s, 500ms or 1min, got {text!r}')
    value = float(m.group(1)) * _SECONDS[m.group(2)]
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f'must be >= 0 seconds, got {text}')
    return value


def _depth(text):
    """Return a publisher history depth >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer >= 1, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {text}')
    return value


def _port(text):
    """Return a TCP port, 0-65535 (0: a free one)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a port 0-65535, got {text!r}') from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f'must be 0-65535, got {text}')
    return value


def make_parser():
    """Return the argument parser of ``replay`` (the non-ROS arguments)."""
    parser = OneLineParser(
        prog='replay', description='Republish a recorded stickslip_ros session (MCAP) with its '
                                   'original timing, or re-simulate it (--resim).')
    parser.add_argument('path', help='session file (.mcap)')
    parser.add_argument('-r', '--rate', type=_rate, default=1.0,
                        help="playback speed factor; 0 or 'max': as fast as possible "
                             '(default 1)')
    parser.add_argument('-s', '--start', type=_seconds, default=0.0, metavar='SECONDS',
                        help='skip the first SECONDS of the recording (log time): 5, 5s, '
                             '500ms, 1min')
    parser.add_argument('-l', '--loop', action='store_true', help='play again and again')
    parser.add_argument('-t', '--topics', nargs='+', metavar='TOPIC',
                        help='replay only these topics')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the recorded simulation time (publish '
                             'time) instead of the recorded /clock')
    parser.add_argument('--prefix', default='',
                        help="prepend this namespace to every replayed topic, e.g. '/replay'")
    parser.add_argument('--queue-depth', type=_depth, default=DEFAULT_DEPTH,
                        help=f'history depth of the publishers (default {DEFAULT_DEPTH})')
    parser.add_argument('--wait-for-subscribers', type=_seconds, default=0.0,
                        metavar='TIMEOUT',
                        help='before playing, wait up to TIMEOUT seconds until every '
                             'replayed topic has a subscriber')
    parser.add_argument('--recover', action='store_true',
                        help='read the complete chunks of a file that was not finalized')
    parser.add_argument('--resim', action='store_true',
                        help='re-simulate the session from its parameters and inputs and '
                             'print the deviations (no ROS graph)')
    parser.add_argument('--foxglove', action='store_true',
                        help='serve the session to Foxglove over a WebSocket instead, played, '
                             'paused and sought from Foxglove (no ROS graph; --rate is the '
                             'initial speed)')
    parser.add_argument('--foxglove-host', default='127.0.0.1',
                        help='address the Foxglove server binds (default 127.0.0.1; no '
                             'authentication)')
    parser.add_argument('--foxglove-port', type=_port, default=8765,
                        help='port of the Foxglove server (default 8765; 0: a free one)')
    return parser


class Replay(Node):
    """The node 'replay': one publisher per replayed topic, and /clock with --clock."""

    def __init__(self, reader, options, stop=None, **kwargs):
        super().__init__('replay', **kwargs)
        self._reader = reader
        self._options = options
        self._stop = stop or threading.Event()    # set by SIGINT/SIGTERM (see main)
        channels = {c.topic: c for c in reader.channels}
        selected = list(options.topics) if options.topics else list(channels)
        if options.clock and '/clock' in selected:
            selected.remove('/clock')     # replaced by the clock from the publish time
        self._replay_pubs = {}
        for topic in selected:
            channel = channels[topic]
            msg_type = message_class(channel.schema_name)
            if msg_type is None:
                self.get_logger().warning(f'{topic}: type {channel.schema_name} is not '
                                          'installed; not replayed')
                continue
            qos = qos_from_offer(parse_offered_qos(channel.metadata.get(
                'offered_qos_profiles', '')), depth=options.queue_depth)
            self._replay_pubs[topic] = self.create_publisher(
                msg_type, options.prefix.rstrip('/') + topic, qos)
        self._replay_clock = None
        if options.clock:
            self._replay_clock = self.create_publisher(
                Clock, options.prefix.rstrip('/') + '/clock',
                QoSProfile(depth=options.queue_depth, reliability=ReliabilityPolicy.RELIABLE))
        self._last_clock = None

    @property
    def topics(self):
        """Return the recorded topics that are replayed."""
        return list(self._replay_pubs)

    def stopping(self):
        """Whether a signal asked to stop or the context is shut down."""
        return self._stop.is_set() or not self.context.ok()

    def wait_for_subscribers(self, timeout):
        """Wait until every publisher has a subscription; False after ``timeout`` seconds."""
        publishers = list(self._replay_pubs.values())
        if self._replay_clock is not None:
            publishers.append(self._replay_clock)
        end = time.monotonic() + timeout
        while not all(p.get_subscription_count() > 0 for p in publishers):
            if time.monotonic() > end or self.stopping():
                return False
            time.sleep(0.01)
        return True

    def _publish(self, m):
        if self._replay_clock is not None and m.publish_time != self._last_clock:
            self._last_clock = m.publish_time
            sec, nanosec = divmod(m.publish_time, NS)
            self._replay_clock.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
        data = m.message
        self._replay_pubs[m.topic].publish(data if isinstance(data, bytes) else bytes(data))

    def play(self):
        """Play the session (again and again with --loop); return the last PlayStats."""
        options, reader = self._options, self._reader
        first = reader.log_time_range[0]
        player = Player(rate=options.rate, start_ns=round(options.start * NS),
                        ok=lambda: not self.stopping())
        topics = set(self._replay_pubs)
        passes = 0
        while True:
            stats = player.play(log_time_order(reader.messages(topics=topics, raw=True)),
                                self._publish, first if first is not None else 0)
            passes += 1
            rate = 'max' if options.rate is None else f'{options.rate:g}'
            self.get_logger().info(
                f'replayed {stats.published} messages on {len(topics)} topics in '
                f'{stats.wall_ns / NS:.3f} s (rate {rate}'
                + (f', pass {passes}' if options.loop else '')
                + (f'; publish lateness mean {stats.mean_late_ns / 1e3:.0f} us, max '
                   f'{stats.max_late_ns / 1e3:.0f} us' if options.rate is not None else '')
                + ')')
            if stats.stopped or not options.loop or not stats.published:
                return stats

    def wait_for_delivery(self, timeout=5.0):
        """Wait until the reliable subscribers acknowledged what was published."""
        for publisher in list(self._replay_pubs.values()) + [self._replay_clock]:
            if publisher is not None and not self.stopping():
                publisher.wait_for_all_acked(Duration(seconds=timeout))


def _error(text):
    print(f'replay: error: {text}', file=sys.stderr)
    return 2


def main(args=None):
    """Replay a session file; exit code 0, or 2 for a file that cannot be read."""
    argv = remove_ros_args(args if args is not None else sys.argv)[1:]
    try:
        options = make_parser().parse_args(argv)
    except SystemExit as exc:        # --help (0) or a usage error (2, already printed)
        return exc.code
    if options.resim:
        from stickslip_ros.sessions.resim import resimulate
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')      # the report carries the warning
                report = resimulate(options.path, recover=options.recover)
        except SessionError as exc:
            return _error(exc)
        print(report)
        return 0 if report.ok else 1
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            reader = SessionReader(options.path, recover=options.recover)
    except SessionError as exc:
        return _error(exc)
    with reader:
        if reader.warning:
            print(f'replay: warning: {reader.warning}', file=sys.stderr)
        known = {c.topic for c in reader.channels}
        unknown = [t for t in options.topics or () if t not in known]
        if unknown:
            return _error(f'{reader.path}: no topic {", ".join(unknown)} in the file '
                          f'(topics: {", ".join(sorted(known))})')
        if options.foxglove:
            return _serve_foxglove(reader, options)
        return _run(reader, options, args)


def _serve_foxglove(reader, options):
    from stickslip_ros.ros.foxglove_replay import serve    # the SDK only when asked for

    def log(level, text):
        print(text, file=sys.stderr if level != 'info' else sys.stdout, flush=True)
    with shutdown.requested_by_signals() as stop:
        return serve(reader, options, stop, log)


def _run(reader, options, args):
    # A signal asks the player to stop; this thread then destroys the node and shuts down.
    with shutdown.requested_by_signals() as stop:
        shutdown.init(args)
        node = None
        code = 0
        try:
            node = Replay(reader, options, stop=stop)
            if options.wait_for_subscribers and not node.wait_for_subscribers(
                    options.wait_for_subscribers) and not node.stopping():
                node.get_logger().warning('not every topic has a subscriber; playing anyway')
            if not node.stopping():
                node.play()
                node.wait_for_delivery()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except SessionError as exc:      # a corrupt chunk, found when it is reached
            code = _error(exc)
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())

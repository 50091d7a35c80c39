#!/usr/bin/env python3
"""
Benchmark the session layer: write rate, file size, recorder cost in a 1 kHz loop, replay.

The workload is the node's per-tick set, built by the rig's own MessageBuilder
(``stickslip_ros/rig/messages.py``) over the states of a law II run: the seven
std_msgs/Float64 state topics, sensor_msgs/JointState, geometry_msgs/WrenchStamped, the phase
as std_msgs/String and /clock, at 1 kHz.  The load average is printed before and after.

    OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH=.venv .venv/bin/python bench/bench_mcap.py

Prints figures only (no assertions).  ``--seconds`` sets the simulated session length (the
size per minute is measured on a session of that many 1 kHz ticks), ``--loop-seconds`` the
length of each real-time 1 kHz loop run.

Old and new in one run: ``--baseline REV`` (default the commit before the sessions layer used
mcap's public API only) imports that commit's ``stickslip_ros/sessions`` as a package of its
own (``baseline_sessions``, from ``git show``), and every section times both, on the same
messages and files: its writer patched mcap's private chunk builder and kept the chunk index
as bytes; its reader parsed the records with struct.  ``--baseline none`` times the tree alone.

Memory: the writer's state that grows with the recording is the summary's chunk index, one
entry per chunk until the file is finished; the message indexes are per chunk and freed when
it is written.  The memory section measures both (tracemalloc, after a chunk boundary) and
the resident size of a real-time recording.
"""

import argparse
import importlib
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
from stickslip_ros.core import HybridIntegrator, Parameters, Scales  # noqa: E402
from stickslip_ros.rig.messages import MessageBuilder, NAMESPACE, OUTPUT_TOPICS  # noqa: E402
from stickslip_ros.rig.units import Units  # noqa: E402
import stickslip_ros.sessions as new_sessions  # noqa: E402
from stickslip_ros.sessions import DEFAULT_CHUNK_SIZE, serialize  # noqa: E402
from stickslip_ros.sessions.cdr import _rclpy_serialize  # noqa: E402
import stickslip_ros.sessions.recorder as new_recorder  # noqa: E402

BASELINE = '2b577a0'

TICK_NS = 1_000_000
T0 = 1_765_000_000_000_000_000
# The rig's own tick: its MessageBuilder over the states of a law II run (the node's default
# scales, SI units), 1000 ticks of tau 0.1 reused cyclically.
_PARAMS = Parameters.paper(law='II')
_BUILDER = MessageBuilder(Units(Scales(1.0, 1e4, 10.0), 'si'))


def _snapshots(n=1000, dtau=0.1):
    rig = HybridIntegrator(_PARAMS, audit_energy=False)
    out = []
    for i in range(n):
        rig.advance((i + 1) * dtau)
        out.append(rig.snapshot())
    return out


SNAPSHOTS = _snapshots()


def tick_messages(i):
    """Return the (topic, message) pairs of tick i, built fresh as the node builds them."""
    return [(topic.resolve(NAMESPACE), msg)
            for topic, msg in _BUILDER.tick(SNAPSHOTS[i % len(SNAPSHOTS)], _PARAMS)]


PER_TICK = len(tick_messages(0))
TICK_TOPICS = [topic for topic, _ in tick_messages(0)]
assert set(TICK_TOPICS) <= {t.resolve(NAMESPACE) for t in OUTPUT_TOPICS}


def _load():
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


class Side:
    """One version of the sessions layer: its SessionWriter, Recorder, SessionReader, loader."""

    def __init__(self, label, sessions, recorder):
        self.label = label
        self.SessionWriter = sessions.SessionWriter
        self.SessionReader = sessions.SessionReader
        self.load_session = sessions.load_session
        self.Recorder = recorder.Recorder


def baseline_side(rev, directory):
    """Import the ``stickslip_ros/sessions`` of commit ``rev`` as ``baseline_sessions``."""
    def git(*args):
        return subprocess.run(['git', '-C', ROOT, *args], check=True, capture_output=True,
                              text=True).stdout
    package = os.path.join(directory, 'baseline_sessions')
    os.makedirs(package)
    for path in git('ls-tree', '--name-only', rev, 'stickslip_ros/sessions/').split():
        if path.endswith('.py'):
            text = git('show', f'{rev}:{path}')
            text = text.replace('stickslip_ros.sessions', 'baseline_sessions')
            with open(os.path.join(package, os.path.basename(path)), 'w') as f:
                f.write(text)
    sys.path.insert(0, directory)
    return Side(f'old {rev}', importlib.import_module('baseline_sessions'),
                importlib.import_module('baseline_sessions.recorder'))


NEW = Side('new', new_sessions, new_recorder)


def mbs(n_bytes):
    return n_bytes / 1e6


def bench_serialize(n=20000):
    print('\n== CDR serialization (per message, us) ==')
    sample = tick_messages(12345)
    from mcap_ros2._dynamic import serialize_dynamic
    from stickslip_ros.sessions import message_definition, type_name
    kinds = {}
    for topic, msg in sample:               # one message of each type of the tick
        kinds.setdefault(type_name(msg), (topic, msg))
    for topic, msg in kinds.values():
        name = type_name(msg)
        enc = serialize_dynamic(name, message_definition(name))[name]
        row = []
        for label, fn in (('rclpy', _rclpy_serialize), ('mcap_ros2', enc),
                          ('used', serialize)):
            t = time.perf_counter()
            for _ in range(n):
                fn(msg)
            row.append(f'{label} {(time.perf_counter() - t) / n * 1e6:6.2f}')
        print(f'  {name:<30} ' + '  '.join(row))


def bench_writer(side, seconds, compression, directory):
    """Time the SessionWriter alone (one thread): messages/s and bytes per minute at 1 kHz."""
    path = os.path.join(directory, f'writer_{compression}_{side.label.split()[0]}.mcap')
    ticks = int(seconds * 1000)
    batches = [tick_messages(i) for i in range(1000)]   # build cost kept out of the timing
    t = time.perf_counter()
    with side.SessionWriter(path, {'parameters': {'law': 'II'}},
                            compression=compression) as w:
        for i in range(ticks):
            log_ns, pub_ns = T0 + i * TICK_NS, i * TICK_NS
            for topic, msg in batches[i % 1000]:
                w.write(topic, msg, log_ns, pub_ns)
    elapsed = time.perf_counter() - t
    size = os.path.getsize(path)
    n = ticks * PER_TICK
    print(f'  {side.label:<11} {compression:<5} write {n / elapsed:9.0f} msg/s '
          f'({elapsed / ticks * 1e6:5.1f} us per tick)  size {mbs(size) * 60 / seconds:6.2f} '
          f'MB per minute ({size / n:5.1f} B/msg)')
    return path, elapsed / ticks


def bench_chunk_end(side, chunks, directory):
    """Time the write() calls that end a chunk (compression, message indexes): one thread."""
    batches = [tick_messages(i) for i in range(1000)]
    path = os.path.join(directory, 'chunk_end.mcap')
    ends, tick = [], 0
    with side.SessionWriter(path, {'parameters': {'law': 'II'}}) as w:
        while len(ends) < chunks:
            for topic, msg in batches[tick % 1000]:
                before = w.bytes_written
                t = time.perf_counter()
                w.write(topic, msg, T0 + tick * TICK_NS, tick * TICK_NS)
                elapsed = time.perf_counter() - t
                if w.bytes_written != before:
                    ends.append(elapsed)
            tick += 1
    os.unlink(path)
    ends_ms = np.array(ends) * 1e3
    print(f'  {side.label:<11} zstd  the write() that ends a chunk: p50 '
          f'{np.percentile(ends_ms, 50):5.2f} ms, max {ends_ms.max():5.2f} ms '
          f'({chunks} chunks of {DEFAULT_CHUNK_SIZE // 1024} KiB)')


def bench_recorder_throughput(side, seconds, compression, directory, serialize_in):
    """Time the Recorder end to end, caller as fast as it can: msg/s, cost per record()."""
    path = os.path.join(directory, f'rec_{compression}_{serialize_in}.mcap')
    ticks = int(seconds * 1000)
    batches = [tick_messages(i) for i in range(1000)]
    rec = side.Recorder(path, {'parameters': {'law': 'II'}}, compression=compression,
                        queue_size=ticks * PER_TICK + 10, serialize_in=serialize_in)
    t = time.perf_counter()
    caller = 0.0
    for i in range(ticks):
        log_ns, pub_ns = T0 + i * TICK_NS, i * TICK_NS
        c = time.perf_counter()
        for topic, msg in batches[i % 1000]:
            rec.record(topic, msg, log_ns, pub_ns)
        caller += time.perf_counter() - c
    stats = rec.close(timeout=600)
    elapsed = time.perf_counter() - t
    os.unlink(path)
    n = ticks * PER_TICK
    print(f'  {side.label:<11} {compression:<5} serialize in {serialize_in:<6}: '
          f'{n / elapsed:9.0f} msg/s end to end; record() {caller / n * 1e6:5.2f} us/msg in '
          f'the caller (written {stats["written"]}, dropped {stats["dropped"]})')


def busy_work(us):
    """Stand-in for the integrator's work in one tick (pure Python, holds the GIL)."""
    end = time.perf_counter() + us * 1e-6
    x = 0.0
    while time.perf_counter() < end:
        x += 1.0
    return x


def bench_loop(side, seconds, mode, directory, work_us, compression='zstd'):
    """Run a 1 kHz loop on absolute deadlines: rate and lateness with/without recording."""
    rec = None
    path = os.path.join(directory, f'loop_{mode}.mcap')
    if mode != 'off':
        rec = side.Recorder(path, {'parameters': {'law': 'II'}}, compression=compression,
                            serialize_in=mode)
    ticks = int(seconds * 1000)
    late, tick_cost = [], []
    start = time.perf_counter()
    deadline = start
    for i in range(ticks):
        deadline += 1e-3
        c = time.perf_counter()
        busy_work(work_us)
        msgs = tick_messages(i)
        if rec is not None:
            now_ns = time.time_ns()
            for topic, msg in msgs:
                rec.record(topic, msg, now_ns, i * TICK_NS)
        tick_cost.append(time.perf_counter() - c)
        remaining = deadline - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)
        late.append(max(0.0, time.perf_counter() - deadline))
    elapsed = time.perf_counter() - start
    dropped = ''
    if rec is not None:
        stats = rec.close(timeout=600)
        os.unlink(path)
        dropped = f'  dropped {stats["dropped"]} of {ticks * PER_TICK}'
    late_us = np.array(late) * 1e6
    cost_us = np.array(tick_cost) * 1e6
    label = '' if mode == 'off' else side.label
    print(f'  {label:<11} recording {mode:<6}: {ticks / elapsed:7.1f} ticks/s  tick work p50 '
          f'{np.percentile(cost_us, 50):6.0f} us p99 {np.percentile(cost_us, 99):6.0f} us  '
          f'wake-up lateness p50 {np.percentile(late_us, 50):5.0f} us p99 '
          f'{np.percentile(late_us, 99):6.0f} us max {late_us.max():6.0f} us{dropped}')


def traced_bytes():
    return sum(stat.size for stat in tracemalloc.take_snapshot().statistics('filename'))


def bench_memory(side, seconds, directory):
    """Bytes the writer holds per chunk written until the file is finished; per hour at 1 kHz."""
    batches = [tick_messages(i) for i in range(1000)]
    ticks = int(seconds * 1000)
    writer = side.SessionWriter(os.path.join(directory, 'memory.mcap'))
    # the sink's count of Chunk records, which both sides have (the new one as chunk_count)
    stream = writer._stream
    tracemalloc.start()
    for phase in range(2):
        for i in range(ticks // 2):
            tick = phase * (ticks // 2) + i
            for topic, msg in batches[tick % 1000]:
                writer.write(topic, msg, T0 + tick * TICK_NS, tick * TICK_NS)
        writer.flush()                  # a chunk boundary: no message index held
        if phase == 0:
            chunks0, base = stream.chunks, traced_bytes()
    chunks = stream.chunks - chunks0
    grown = traced_bytes() - base
    tracemalloc.stop()
    writer.close()
    per_hour = chunks / (seconds / 2) * 3600
    print(f'  {side.label:<11}: {grown / chunks:6.0f} B per chunk, {chunks / (seconds / 2):4.2f} '
          f'chunks/s at 1 kHz -> {grown / chunks * per_hour / 1e6:5.1f} MB per hour, '
          f'{grown / chunks * per_hour / 20 / 1e6:5.2f} MB per 3 min (until the file is '
          'finished)')


def rss_bytes():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')


def bench_recording_rss(side, seconds, directory):
    """Resident memory of a real-time 1 kHz recording: growth per minute (noisy: allocator)."""
    path = os.path.join(directory, 'rss.mcap')
    rec = side.Recorder(path, {'parameters': {'law': 'II'}})
    ticks = int(seconds * 1000)
    start = time.perf_counter()
    marks = []
    for i in range(ticks):
        now_ns = time.time_ns()
        for topic, msg in tick_messages(i):
            rec.record(topic, msg, now_ns, i * TICK_NS)
        if i % 1000 == 999:
            marks.append(rss_bytes())
        remaining = start + (i + 1) * 1e-3 - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)
    stats = rec.close(timeout=600)
    os.unlink(path)
    half = len(marks) // 2
    slope = (marks[-1] - marks[half]) / max(1, len(marks) - 1 - half)    # per second
    print(f'  {side.label:<11} Recorder, {seconds:.0f} s at 1 kHz ({PER_TICK} topics): '
          f'RSS {marks[-1] / 1e6:.1f} MB, '
          f'growth over the second half {slope * 180 / 1e6:+.2f} MB per 3 min '
          f'(written {stats["written"]}, dropped {stats["dropped"]})')


def bench_read(side, path, label):
    """Time reading one file: messages raw and decoded, CRC verification, load_session."""
    with side.SessionReader(path) as reader:
        n = reader.message_count
        t = time.perf_counter()
        count = sum(1 for _ in reader.messages(raw=True))
        raw_rate = count / (time.perf_counter() - t)
        t = time.perf_counter()
        count = sum(1 for _ in reader.messages())
        decoded_rate = count / (time.perf_counter() - t)
        t = time.perf_counter()
        reader.verify()
        verify = time.perf_counter() - t
    t = time.perf_counter()
    side.load_session(path)
    load = time.perf_counter() - t
    print(f'  {side.label:<11} {label:<5} {n} msgs: messages(raw) {raw_rate:9.0f} msg/s, decoded '
          f'{decoded_rate:8.0f} msg/s, load_session {n / load:8.0f} msg/s ({load:5.2f} s), '
          f'verify CRCs {verify:5.2f} s')
    return load


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0,
                        help='simulated session length for write/size/read figures')
    parser.add_argument('--loop-seconds', type=float, default=5.0,
                        help='length of each real-time 1 kHz loop run')
    parser.add_argument('--work-us', type=float, default=150.0,
                        help='simulated integrator work per tick (us)')
    parser.add_argument('--baseline', default=BASELINE,
                        help=f"commit whose sessions layer is timed beside the tree's "
                             f'(default {BASELINE}; none: the tree alone)')
    parser.add_argument('--memory-only', action='store_true',
                        help='run only the memory section')
    args = parser.parse_args(argv)
    print(f'python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load {_load()}; per tick '
          f'{PER_TICK} messages: {", ".join(TICK_TOPICS)}')
    with tempfile.TemporaryDirectory() as directory:
        sides = [NEW]
        if args.baseline != 'none':
            sides.insert(0, baseline_side(args.baseline, os.path.join(directory, 'baseline')))
        if args.memory_only:
            print(f'\n== Memory that grows with the recording ({args.seconds:.0f} s of 1 kHz '
                  'ticks, simulated) ==')
            for side in sides:
                bench_memory(side, args.seconds, directory)
            for side in sides:
                bench_recording_rss(side, args.loop_seconds * 4, directory)
            print(f'\nload {_load()}')
            return
        bench_serialize()
        print(f'\n== SessionWriter alone, {args.seconds:.0f} s of 1 kHz ticks ==')
        paths, per_tick = {}, {}
        for compression in ('zstd', 'lz4'):
            for side in sides:
                paths[compression], per_tick[side.label, compression] = bench_writer(
                    side, args.seconds, compression, directory)
            if len(sides) == 2:
                old, new = (per_tick[side.label, compression] for side in sides)
                print(f'  {compression}: new / old {new / old:4.2f} '
                      f'({(new - old) * 1e6:+5.1f} us per tick of {PER_TICK} messages)')
        for side in sides:
            bench_chunk_end(side, 40, directory)
        print('\n== Recorder end to end (queue unbounded for the measurement) ==')
        for where in ('caller', 'writer'):
            for side in sides:
                bench_recorder_throughput(side, min(args.seconds, 20.0), 'zstd', directory,
                                          where)
        print(f'\n== 1 kHz loop, {args.loop_seconds:.0f} s each, {args.work_us:.0f} us of '
              'simulated work per tick ==')
        bench_loop(NEW, args.loop_seconds, 'off', directory, args.work_us)
        for mode in ('caller', 'writer'):
            for side in sides:
                bench_loop(side, args.loop_seconds, mode, directory, args.work_us)
        bench_loop(NEW, args.loop_seconds, 'off', directory, args.work_us)
        print(f'\n== Memory that grows with the recording ({args.seconds:.0f} s of 1 kHz ticks, '
              'simulated) ==')
        for side in sides:
            bench_memory(side, args.seconds, directory)
        print('  message indexes: per chunk, freed when the chunk is written (bounded by '
              f'chunk_size={DEFAULT_CHUNK_SIZE // 1024} KiB of records)')
        for side in sides:
            bench_recording_rss(side, args.loop_seconds * 4, directory)
        print('\n== Reading (replay speed, fast mode; the files the new writer wrote) ==')
        for compression, path in paths.items():
            loads = [bench_read(side, path, compression) for side in sides]
            if len(sides) == 2:
                print(f'  {compression}: load_session new / old {loads[1] / loads[0]:4.2f} '
                      f'({loads[0]:.2f} s -> {loads[1]:.2f} s for {args.seconds:.0f} s of '
                      'session)')
    print(f'\nload {_load()}')


if __name__ == '__main__':
    main()

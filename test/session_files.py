"""Session files for the session tests: sample messages, a written session, damage helpers."""

import contextlib
import errno
import os
import random
import resource
import subprocess

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3, WrenchStamped
from mcap.reader import make_reader
from mcap.writer import Writer as PlainMcapWriter
import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64, String
from stickslip_ros.core import Parameters
from stickslip_ros.sessions import SessionReader, SessionWriter

T0 = 1_765_000_000_000_000_000      # a wall-clock epoch in ns
PARAMETERS = Parameters.paper(law='IV').replace(u=0.1)


def stamp(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def sample_messages(i, rng):
    """One message of each type the package records, with values varying by i."""
    js = JointState(name=['drive', 'mass'], position=[rng.uniform(-5, 5), rng.uniform(-5, 5)],
                    velocity=[rng.gauss(0, 1), rng.gauss(0, 1)], effort=[0.0, rng.random()])
    js.header.stamp = stamp(i * 1_000_000)
    js.header.frame_id = 'rig'
    ws = WrenchStamped()
    ws.header.stamp = stamp(i * 1_000_000)
    ws.wrench.force = Vector3(x=rng.gauss(0, 1), y=0.0, z=-1.0)
    ws.wrench.torque = Vector3(x=0.0, y=rng.random(), z=0.0)
    diag = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN if i % 3 else DiagnosticStatus.OK, name='rig: integrator',
        message=f'tick {i}', hardware_id='virtual',
        values=[KeyValue(key='ticks', value=str(i)), KeyValue(key='law', value='II')])])
    diag.header.stamp = stamp(i)
    return [
        ('/rig/contact_force', Float64(data=rng.uniform(-2, 2))),
        ('/rig/joint_states', js),
        ('/rig/contact_wrench', ws),
        ('/rig/phase', String(data=rng.choice(['stick', 'slip_forward', 'slip_backward']))),
        ('/clock', Clock(clock=stamp(i * 1_000_000))),
        ('/rig/drive_cmd', Vector3(x=rng.random(), y=float(i), z=-0.5)),
        ('/rig/stop', Empty()),
        ('/diagnostics', diag),
    ]


def write_session(path, n=300, compression='zstd', chunk_size=8 * 1024, parameters=None):
    """Write n rounds of every message type; return the list of (topic, msg, log, pub)."""
    rng = random.Random(7)
    written = []
    params = parameters if parameters is not None else PARAMETERS.as_dict()
    # a fixed start time: the same bytes every run, so that properties over them repeat
    with SessionWriter(path, {'parameters': params, 'source': 'test',
                              'start_time': '2026-01-01T00:00:00+00:00'},
                       compression=compression, chunk_size=chunk_size) as writer:
        for i in range(n):
            for topic, msg in sample_messages(i, rng):
                log_ns, pub_ns = T0 + i * 1_000_000 + rng.randrange(1000), i * 250_000
                writer.write(topic, msg, log_ns, pub_ns)
                written.append((topic, msg, log_ns, pub_ns))
    return written


def rewrite_session(source, target, transform=lambda m: m.message, parameters=None, after=None,
                    **options):
    """
    Copy a session, each raw message through ``transform(m)`` (bytes, or None to drop).

    ``parameters`` override recorded ones; ``after(writer)`` is called after each message
    written; ``options`` go to SessionWriter.
    """
    with SessionReader(source) as reader:
        metadata = {k: v for k, v in reader.session.items()
                    if k not in ('format_version', 'package_version', 'start_time')}
        metadata['parameters'] = {**reader.parameters, **(parameters or {})}
        with SessionWriter(target, metadata, **options) as writer:
            for c in reader.channels:
                writer.add_channel(c.topic, c.schema_name, c.metadata['offered_qos_profiles'])
            for m in reader.messages(raw=True):
                data = transform(m)
                if data is not None:
                    writer.write_serialized(m.topic, data, m.log_time, m.publish_time)
                    if after is not None:
                        after(writer)


def written_session(tmp_path_factory):
    """Return (path, written) of a finalized session of every message type, many chunks."""
    path = str(tmp_path_factory.mktemp('sessions') / 'session.mcap')
    return path, write_session(path)


def write_foreign(path, profile, messages=1, schema_encoding='jsonschema',
                  message_encoding='json'):
    """Write an MCAP file of another kind: one JSON channel '/points' (mcap's own writer)."""
    with open(path, 'wb') as f:
        writer = PlainMcapWriter(f)
        writer.start(profile=profile, library='test')
        schema = writer.register_schema('Point', schema_encoding, b'{"type": "object"}')
        channel = writer.register_channel('/points', message_encoding, schema)
        for i in range(messages):
            writer.add_message(channel, T0 + i, b'{"x": 1}', T0 + i)
        writer.finish()


def chunk_indexes(path):
    """Return the summary's chunk index entries of a finalized file, in file order."""
    with open(path, 'rb') as f:
        return sorted(make_reader(f).get_summary().chunk_indexes,
                      key=lambda c: c.chunk_start_offset)


def assert_one_line(error, path):
    """Check a SessionError's text: one line, starting with the file's path; return it."""
    text = str(error.value)
    assert '\n' not in text
    assert text.startswith(str(path))
    return text


def _mount(*args):
    """Run mount as root; skip the test where it is not root or mount is refused."""
    if os.geteuid() != 0:
        pytest.skip('needs root to mount')
    done = subprocess.run(['mount', *args], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f'cannot mount here: {done.stderr.strip() or done.returncode}')


@contextlib.contextmanager
def small_tmpfs(directory, size='1m', options=''):
    """Mount a tmpfs of ``size`` on ``directory`` (root only: the test skips otherwise)."""
    os.makedirs(directory, exist_ok=True)
    _mount('-t', 'tmpfs', '-o', f'size={size}{options}', 'tmpfs', str(directory))
    try:
        yield directory
    finally:
        subprocess.run(['umount', '-l', str(directory)], capture_output=True)


@contextlib.contextmanager
def read_only_directory(directory):
    """
    Make ``directory`` one this process cannot write to, without or with root.

    Without root its mode bits say so (0o555); root ignores them, so as root it is bound
    read-only onto itself instead.
    """
    os.makedirs(directory, exist_ok=True)
    if os.geteuid() != 0:
        os.chmod(directory, 0o555)
        try:
            yield directory
        finally:
            os.chmod(directory, 0o755)
        return
    _mount('--bind', str(directory), str(directory))
    try:
        _mount('-o', 'remount,bind,ro', str(directory))
        yield directory
    finally:
        subprocess.run(['umount', '-l', str(directory)], capture_output=True)


def file_size_limit(limit):
    """
    Return a preexec_fn that limits the child's files to ``limit`` bytes (RLIMIT_FSIZE).

    Python ignores SIGXFSZ, so a write past the limit fails with EFBIG ('File too large'),
    as a write to a full disk fails with ENOSPC; no root needed.
    """
    def limit_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return limit_files


def fill(path, most=64 * 1024 * 1024):
    """Write zeros to ``path`` until its file system is full (ENOSPC), at most ``most`` bytes."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT)
    try:
        for _ in range(most // 4096):
            os.write(fd, bytes(4096))
        raise AssertionError(f'{path}: {most} bytes written and its file system not full')
    except OSError as exc:
        assert exc.errno == errno.ENOSPC, exc
    finally:
        os.close(fd)

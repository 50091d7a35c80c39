"""
Recorder, file side: refused paths, write errors, SIGKILL; nothing lost silently.

A write error is made without root by a file size limit in a child process (RLIMIT_FSIZE:
EFBIG); a real full disk (ENOSPC) by a small tmpfs, where root can mount one.
"""

import json
import os
import signal
import textwrap
import time

import pytest
from recorder_child import run_child, T0
from session_files import file_size_limit, fill, small_tmpfs
from std_msgs.msg import Float64
from stickslip_ros.sessions import load_session, SessionError, SessionReader, SessionWarning
from stickslip_ros.sessions.recorder import Recorder


def wait_for(predicate, what, timeout=60.0):
    """Poll until predicate() is true; the timeout is a hang guard, not a figure."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.01)


def test_unwritable_path_gives_error_state_not_an_exception(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    rec = Recorder(blocker / 'sessions' / 'x.mcap')
    assert rec.state == 'error'
    assert str(blocker) in rec.last_error
    assert rec.record('/x', Float64(), T0, 0) is False
    assert rec.dropped == 1
    stats = rec.close()
    assert stats['state'] == 'error' and stats['written'] == 0


def test_no_room_for_the_header_gives_error_state(tmp_path):
    """A file size limit of 0 bytes: state 'error' with the OS's reason, no stub left behind."""
    path = tmp_path / 'x.mcap'
    child = run_child(textwrap.dedent(f"""
        rec = Recorder({str(path)!r})
        state, error = rec.state, rec.last_error
        accepted = rec.record('/x', Float64(), {T0}, 0)
        out(state=state, error=error, accepted=accepted, stats=rec.close())
    """), preexec_fn=file_size_limit(0))
    stdout, stderr = child.communicate(timeout=120)
    assert child.returncode == 0, stderr
    report = json.loads(stdout.strip().splitlines()[-1])
    assert report['state'] == 'error'
    assert report['error'] == f'recording to {path} failed: File too large [errno 27]'
    assert report['accepted'] is False and report['stats']['written'] == 0
    assert not path.exists()


def test_full_disk_gives_error_state(tmp_path):
    """No room even for the header (ENOSPC, root's tmpfs): the OS's reason, no stub left."""
    with small_tmpfs(tmp_path / 'disk', size='64k') as disk:
        fill(disk / 'filler')
        rec = Recorder(disk / 'x.mcap')
        assert rec.state == 'error'
        assert 'No space left on device' in rec.last_error
        assert rec.record('/x', Float64(), T0, 0) is False
        rec.close()
        assert not (disk / 'x.mcap').exists()


def test_a_device_path_that_exists_is_refused():
    if not os.path.exists('/dev/full'):
        pytest.skip('no /dev/full')
    rec = Recorder('/dev/full')
    assert rec.state == 'error'
    assert rec.last_error == ('cannot record to /dev/full: /dev/full exists (a finished or '
                              'interrupted session is never overwritten; choose another '
                              'record_path)')
    assert rec.record('/x', Float64(), T0, 0) is False
    rec.close()


def test_write_error_mid_recording_never_reaches_the_caller(tmp_path):
    """The file hits a size limit (EFBIG, as ENOSPC would): written + dropped = offered."""
    path = tmp_path / 'limited.mcap'
    code = textwrap.dedent(f"""
        rec = Recorder({str(path)!r}, {{'parameters': {{'law': 'II'}}}}, chunk_size=4096,
                       flush_interval=0.02)
        i = 0
        while rec.state == 'recording' and i < 2_000_000:    # the count bounds it
            rec.record('/x', Float64(data=float(i)), {T0} + i, i)
            i += 1
            if i % 1000 == 0:
                time.sleep(0.001)       # the writer thread's turn, as between ticks
        after = [rec.record('/x', Float64(data=-1.0), {T0}, 0) for _ in range(10)]
        out(stats=rec.close(), offered=i, after=after)
    """)
    child = run_child(code, preexec_fn=file_size_limit(60000))
    stdout, stderr = child.communicate(timeout=120)
    assert child.returncode == 0, stderr
    report = json.loads(stdout.strip().splitlines()[-1])
    stats = report['stats']
    assert stats['state'] == 'error'
    assert stats['last_error'] == f'recording to {path} failed: File too large [errno 27]'
    assert report['after'] == [False] * 10
    assert stats['written'] + stats['dropped'] == report['offered'] + 10
    assert stats['flushed'] == stats['written'] > 0 and stats['queued'] == 0
    assert os.path.getsize(path) <= 60000
    # What reached the file before the error is still readable, in order.
    with pytest.warns(SessionWarning):
        session = load_session(path, recover=True)
    data = session['/x']['data']
    # (+1: the failing call may have completed its chunk before the index write failed.)
    assert 0 < len(data) <= stats['written'] + 1
    assert data.tolist() == [float(i) for i in range(len(data))]


def test_sigkill_mid_recording_keeps_every_completed_chunk(tmp_path):
    path = tmp_path / 'killed.mcap'
    code = textwrap.dedent(f"""
        rec = Recorder({str(path)!r}, {{'parameters': {{'law': 'II', 'mu': 5.0}}}},
                       chunk_size=16 * 1024, flush_interval=0.05)
        i = 0
        reported = False
        end = time.monotonic() + 300                  # a hang guard: killed long before
        while time.monotonic() < end:                 # a 1 kHz-like loop, killed from outside
            rec.record('/x', Float64(data=float(i)), time.time_ns(), i)
            i += 1
            if i % 10 == 0:
                time.sleep(0.001)
            if not reported and i >= 3000 and rec.flushed >= 3000:
                out(flushed=rec.flushed, recorded=i, size=rec.bytes_written)
                reported = True
    """)
    child = run_child(code)
    try:
        line = child.stdout.readline()
        assert line, child.stderr.read()
        report = json.loads(line)
        # killed mid-chunk: a chunk more reached the file since the report, and it goes on
        wait_for(lambda: path.stat().st_size >= report['size'] + 16 * 1024,
                 'another chunk in the file')
    finally:
        child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    with pytest.raises(SessionError, match='not finalized'):
        SessionReader(path)
    with pytest.warns(SessionWarning, match='not finalized'):
        reader = SessionReader(path, recover=True)
    with reader:
        assert reader.parameters == {'law': 'II', 'mu': 5.0}
        publish = [m.publish_time for m in reader.messages(raw=True)]
        values = [m.message.data for m in reader.messages()]
    # Every message in a chunk that was complete when the child reported is there, in order.
    assert len(publish) >= report['flushed'] >= 3000
    assert publish == list(range(len(publish)))
    assert values == [float(i) for i in range(len(values))]


def test_time_based_flush_makes_recent_messages_readable(tmp_path):
    """A chunk far from full is still written within flush_interval."""
    path = tmp_path / 'slow.mcap'
    rec = Recorder(path, chunk_size=10 * 1024 * 1024, flush_interval=0.05)
    for i in range(20):
        rec.record('/x', Float64(data=float(i)), T0 + i, i)
    wait_for(lambda: rec.flushed == 20, 'the 20 messages flushed')
    copy = tmp_path / 'copy.mcap'
    copy.write_bytes(path.read_bytes())          # the file as a SIGKILL would leave it
    with pytest.warns(SessionWarning):
        assert load_session(copy, recover=True)['/x']['data'].tolist() == \
            [float(i) for i in range(20)]
    rec.close()


def test_disk_full_while_recording_loses_nothing_silently(tmp_path):
    """
    ENOSPC on a 1 MB tmpfs: written + dropped = offered, and the written are in the file.

    Root only (a mount): a real ENOSPC mid-file, whose partial chunk write a size limit's
    EFBIG (test_write_error_mid_recording_never_reaches_the_caller) does not make.
    """
    with small_tmpfs(tmp_path / 'disk', size='1m') as disk:
        path = disk / 'full.mcap'
        rec = Recorder(path, {'parameters': {'law': 'II'}}, chunk_size=16 * 1024,
                       flush_interval=0.02, compression='none')
        offered = accepted = 0
        while rec.state == 'recording' and offered < 2_000_000:
            accepted += rec.record('/x', Float64(data=float(offered)), T0 + offered, offered)
            offered += 1
            if offered % 500 == 0:
                time.sleep(0.001)       # the writer thread's turn, as between ticks
        assert rec.state == 'error'
        after = [rec.record('/x', Float64(data=-1.0), T0, 0) for _ in range(10)]
        stats = rec.close()
        assert after == [False] * 10
        assert stats['state'] == 'error'
        assert stats['last_error'] == (f'recording to {path} failed: No space left on device '
                                       '[errno 28]')
        assert stats['written'] + stats['dropped'] == offered + 10
        assert stats['flushed'] == stats['written'] > 0
        assert stats['queued'] == 0
        # Every message counted as written is in the file, in order; nothing else is.
        with pytest.warns(SessionWarning, match='not finalized'):
            session = load_session(path, recover=True)
        data = session['/x']['data'].tolist()
        assert data == [float(i) for i in range(stats['written'])]
        assert session.parameters == {'law': 'II'}
        assert accepted >= stats['written']

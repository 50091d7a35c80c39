"""Exclusive sessions: one writer per file, no finished session overwritten, one-line reasons."""

import json
import signal
import textwrap

import pytest
from recorder_child import run_child, T0
from session_files import read_only_directory
from std_msgs.msg import Float64
from stickslip_ros.sessions import (check_record_path, load_session, RecordPathError,
                                    SessionReader, SessionWriter)
from stickslip_ros.sessions import recorder as recorder_module
from stickslip_ros.sessions.recorder import Recorder


def test_a_fresh_path_can_be_recorded_to_and_is_not_created(tmp_path):
    assert check_record_path(tmp_path / 'new.mcap') is None
    assert check_record_path(tmp_path / 'sub' / 'dir' / 'new.mcap') is None
    assert not (tmp_path / 'new.mcap').exists() and not (tmp_path / 'sub').exists()


def test_the_reasons_a_path_is_refused(tmp_path):
    finished = tmp_path / 'done.mcap'
    finished.write_bytes(b'a finished session')
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    reasons = {
        '': 'record path is empty',
        str(finished): f'{finished} exists (a finished or interrupted session is never '
                       'overwritten; choose another record_path)',
        str(tmp_path): f'{tmp_path} is a directory',
        str(blocker / 'x.mcap'): f'{blocker} is a file, not a directory',
        str(blocker / 'deeper' / 'x.mcap'): f'{blocker} is a file, not a directory',
        str(tmp_path / ('n' * 300 + '.mcap')): 'longer than the 255 the file system allows',
        str(tmp_path / ('d' * 260) / 'x.mcap'): 'longer than the 255 the file system allows',
    }
    for path, reason in reasons.items():
        got = check_record_path(path)
        assert got is not None and reason in got and '\n' not in got, (path, got)
    assert check_record_path(tmp_path / 'missing' / 'x.mcap', create_parents=False) == \
        f'parent directory {tmp_path / "missing"} does not exist'


def test_a_read_only_directory_is_not_writable(tmp_path):
    # mode 0o555 without root, a read-only bind mount as root (root ignores mode bits)
    with read_only_directory(tmp_path / 'ro') as mount:
        assert check_record_path(mount / 'x.mcap') == f'cannot write to {mount}: not writable'
        assert check_record_path(mount / 'sub' / 'x.mcap') == \
            f'cannot create the parent directory in {mount}: not writable'
        rec = Recorder(mount / 'x.mcap')
        assert rec.state == 'error'
        assert rec.last_error == f'cannot record to {mount / "x.mcap"}: cannot write to ' \
                                 f'{mount}: not writable'


def test_two_recorders_on_one_path_in_one_process(tmp_path):
    path = tmp_path / 'shared.mcap'
    first = Recorder(path)
    assert first.state == 'recording'
    second = Recorder(path)
    assert second.state == 'error'
    assert second.last_error == (f'cannot record to {path}: {path} is being recorded by '
                                 'another recorder (its lock is held)')
    for i in range(200):
        assert first.record('/x', Float64(data=float(i)), T0 + i, i)
        assert second.record('/x', Float64(data=-1.0), T0 + i, i) is False
    assert second.close()['dropped'] == 200
    assert first.close()['written'] == 200
    assert load_session(path)['/x']['data'].tolist() == [float(i) for i in range(200)]
    # Finished now: refused as existing, not as locked; the session is left as it is.
    third = Recorder(path)
    assert 'exists' in third.last_error and 'never overwritten' in third.last_error
    assert SessionReader(path).message_count == 200


def test_a_recorder_in_another_process_holds_the_path(tmp_path):
    path = tmp_path / 'other.mcap'
    child = run_child(textwrap.dedent(f"""
        rec = Recorder({str(path)!r})
        out(state=rec.state)
        i = 0
        end = time.monotonic() + 300                  # a hang guard: killed long before
        while time.monotonic() < end:                 # holds the lock until killed
            rec.record('/x', Float64(data=float(i)), time.time_ns(), i)
            i += 1
            time.sleep(0.001)                         # a 1 kHz-like loop
    """))
    try:
        assert json.loads(child.stdout.readline()) == {'state': 'recording'}
        assert 'being recorded by another recorder' in check_record_path(path)
        rec = Recorder(path)
        assert rec.state == 'error' and 'its lock is held' in rec.last_error
        with pytest.raises(RecordPathError, match='lock is held'):
            SessionWriter(path)                  # not even a non-exclusive writer replaces it
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    # The lock died with the process; the interrupted session is still never overwritten.
    assert 'exists' in check_record_path(path) and 'lock' not in check_record_path(path)


def test_a_path_taken_between_check_and_open_is_refused(tmp_path, monkeypatch):
    path = tmp_path / 'race.mcap'
    path.write_bytes(b'')
    monkeypatch.setattr(recorder_module, 'check_record_path', lambda p: None)
    rec = Recorder(path)
    assert rec.state == 'error'
    assert rec.last_error.startswith(f'cannot record to {path}: {path} exists')
    assert path.read_bytes() == b''


def test_a_non_exclusive_writer_replaces_an_unlocked_file(tmp_path):
    path = tmp_path / 'batch.mcap'
    path.write_bytes(b'x' * 100000)
    with SessionWriter(path) as writer:
        writer.write('/x', Float64(data=1.0), T0, 0)
    assert load_session(path)['/x']['data'].tolist() == [1.0]
    with pytest.raises(RecordPathError, match='exists'):
        SessionWriter(path, exclusive=True)
    assert load_session(path)['/x']['data'].tolist() == [1.0]

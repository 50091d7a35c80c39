"""
A recording rig in a child process, signalled; its ticks can be made to stick (a fault).

Run as a script, ``python signalled_rig.py FLAG [rig arguments]`` is the rig node whose device
ticks stick (each sleeps 600 s holding the rig, as a stiff integration would) once the file
FLAG exists; the tick that sticks first writes the file :func:`stuck_marker` of FLAG
(:mod:`rig_test_firmware`).
test_rig_node.py and bench/bench_faults.py signal both kinds of rig.
"""

import os
from pathlib import Path
import subprocess
import sys
import threading
import time

RIG = [sys.executable, '-m', 'stickslip_ros.ros.rig_main']
START_TIMEOUT = 120.0     # hang guards: a rig that loads its compiled core takes a few seconds
END_TIMEOUT = 60.0
POLL_S = 0.05             # how often a condition on a file is looked at


def stuck_rig(flag) -> list:
    """Return the command of a rig whose ticks stick once ``flag`` exists."""
    return [sys.executable, os.path.abspath(__file__), str(flag)]


def stuck_marker(flag) -> Path:
    """Return the file the stuck rig writes when a tick has entered its stuck sleep."""
    return Path(str(flag) + '.stuck')


def gone(pid):
    """Return whether the process has ended (gone, or a zombie not yet reaped)."""
    try:
        with open(f'/proc/{pid}/status') as status:
            state, = [line.split()[1] for line in status if line.startswith('State:')]
    except FileNotFoundError:
        return True
    return state == 'Z'


def wait_for_file(path, what, ok=lambda: True, timeout=START_TIMEOUT, min_size=0):
    """Wait until ``path`` exists and holds ``min_size`` bytes at least, while ``ok()``."""
    path = Path(path)
    end = time.monotonic() + timeout
    while not path.exists() or path.stat().st_size < min_size:
        assert ok(), f'gave up waiting for {what}'
        if time.monotonic() > end:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(POLL_S)


def stick(flag, ok=lambda: True):
    """Make the stuck rig's ticks stick; return once a tick is inside its stuck sleep."""
    Path(flag).write_text('')
    wait_for_file(stuck_marker(flag), 'a tick stuck', ok)


def _read_until(proc, words, timeout):
    """Read the child's output until a line holds ``words``; return the lines read."""
    lines = []
    watchdog = threading.Timer(timeout, proc.kill)     # a silent child ends the read
    watchdog.start()
    try:
        for line in proc.stdout:
            lines.append(line)
            if words in line:
                return lines
    finally:
        watchdog.cancel()
    raise AssertionError(f'timed out waiting for {words!r} (or the rig ended): '
                         + ''.join(lines))


def signal_a_recording_rig(command, path, signal_number, before_signal=lambda: None,
                           tick_rate=100.0, env=None):
    """
    Start a recording rig and signal it once its file holds a chunk.

    ``command``: what runs the rig, before its ROS arguments; ``before_signal()`` runs just
    before the signal.  Returns its output, the
    seconds from the signal to its end (a figure for the bench; the tests assert none), and
    the finalized file's message count per topic.
    """
    from stickslip_ros.sessions import SessionReader
    proc = subprocess.Popen(
        [*command, '--ros-args', '-p', f'tick_rate:={float(tick_rate)}', '-p', 'record:=true',
         '-p', f'record_path:={path}', '-p', 'foxglove_port:=0'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)

    def running():
        return proc.poll() is None
    try:
        started = ''.join(_read_until(proc, 'rig running', START_TIMEOUT))
        # The recording opened before 'rig running' (its header and metadata): it grows next
        # by its first chunk of ticks.
        wait_for_file(path, 'the recording opened', running)
        opened = Path(path).stat().st_size
        wait_for_file(path, 'a first chunk in the recording', running, min_size=opened + 1)
        before_signal()
        sent = time.monotonic()
        proc.send_signal(signal_number)
        out, _ = proc.communicate(timeout=END_TIMEOUT)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    out = started + out
    assert proc.returncode == 0, out
    assert 'recording finished' in out
    with SessionReader(str(path)) as session:
        assert session.finalized
        counts = {c.topic: c.count for c in session.channels}
    return out, took, counts


def _run_stuck_rig(flag, args):
    import rig_test_firmware
    from stickslip_ros.ros import rig_main, rig_node
    os.environ[rig_test_firmware.STUCK_FLAG] = str(flag)    # the device inherits it
    rig_node.FIRMWARE = rig_test_firmware.NAME
    return rig_main.main(args)


if __name__ == '__main__':
    sys.exit(_run_stuck_rig(sys.argv[1], sys.argv[2:]))

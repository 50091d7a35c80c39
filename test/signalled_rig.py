"""
A recording rig in a child process, signalled; its ticks can be made to stick (a fault).

Run as a script, ``python signalled_rig.py FLAG [rig arguments]`` is the rig node whose ticks
stick (each sleeps 600 s holding the rig, as a stiff integration would) once the file FLAG
exists.  test_rig_node.py and bench/bench_faults.py signal both kinds of rig.
"""

import os
import subprocess
import sys
import time

RIG = [sys.executable, '-m', 'stickslip_ros.ros.rig_main']


def stuck_rig(flag) -> list:
    """Return the command of a rig whose ticks stick once ``flag`` exists."""
    return [sys.executable, os.path.abspath(__file__), str(flag)]


def signal_a_recording_rig(command, path, signal_number, before_signal=lambda: None,
                           tick_rate=100.0, env=None):
    """
    Start a recording rig and signal it once its file holds a chunk.

    ``command``: what runs the rig, before its ROS arguments.  Returns its output, the seconds
    from the signal to its end, and the finalized file's message count per topic.
    """
    from stickslip_ros.sessions import SessionReader
    proc = subprocess.Popen(
        [*command, '--ros-args', '-p', f'tick_rate:={float(tick_rate)}', '-p', 'record:=true',
         '-p', f'record_path:={path}', '-p', 'foxglove_port:=0'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        for line in proc.stdout:
            if 'rig running' in line:
                break
        while not path.exists() or path.stat().st_size < 2000:   # a first chunk is written
            time.sleep(0.1)
            assert proc.poll() is None
        before_signal()
        sent = time.monotonic()
        proc.send_signal(signal_number)
        out, _ = proc.communicate(timeout=30)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert 'recording finished' in out
    with SessionReader(str(path)) as session:
        assert session.finalized
        counts = {c.topic: c.count for c in session.channels}
    return out, took, counts


def _run_stuck_rig(flag, args):
    from stickslip_ros.rig.controller import RigController
    from stickslip_ros.ros import rig_main
    advance = RigController._advance

    def stuck_once_told(self, target, result):
        if os.path.exists(flag):
            time.sleep(600)
        return advance(self, target, result)

    RigController._advance = stuck_once_told
    return rig_main.main(args)


if __name__ == '__main__':
    sys.exit(_run_stuck_rig(sys.argv[1], sys.argv[2:]))

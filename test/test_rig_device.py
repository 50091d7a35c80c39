"""
The rig's device process and its link, without ROS (stickslip_ros.rig.device, .link).

The device runs test/rig_device_firmware.py's counting firmware: what the driver submits
comes back in the ticks that applied it, so order and loss are checked end to end.
"""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from signalled_rig import gone
from stickslip_ros.rig import link as wire
from stickslip_ros.rig.device import DeviceError, DeviceProcess
from stickslip_ros.rig.link import Outgoing, SequenceCheck

FIRMWARE = 'rig_device_firmware:counter'
TIMEOUT = 30.0      # hang guard: a device starts in about a second


class Ticks:
    """What a driver receives: the tick items in order, and a condition to wait on."""

    def __init__(self):
        self.ticks = []
        self.logs = []
        self.deaths = []
        self.changed = threading.Condition()

    def on_item(self, kind, body):
        with self.changed:
            (self.ticks if kind == wire.TICK else self.logs).append(body)
            self.changed.notify_all()

    def on_death(self, reason):
        with self.changed:
            self.deaths.append(reason)
            self.changed.notify_all()

    def applied(self):
        return [value for _, applied in self.ticks for value in applied]

    def wait(self, condition, what):
        with self.changed:
            if not self.changed.wait_for(condition, TIMEOUT):
                raise AssertionError(f'timed out waiting for {what}')


@pytest.fixture
def device():
    made = []

    def start(firmware=FIRMWARE, tick_rate=1000.0):
        got = Ticks()
        process = DeviceProcess(firmware, {'tick_rate': tick_rate}, got.on_item,
                                got.on_death)
        made.append(process)
        return process, got
    yield start
    for process in made:
        process.stop()


def test_every_input_comes_back_applied_in_order_and_every_tick_numbered(device):
    process, got = device()
    assert process.wait_ready(TIMEOUT) == {'pid': process.pid}
    values = list(range(500))
    for start in range(0, 500, 7):          # batches of 7, the last one of 3
        process.submit(values[start:start + 7])
    got.wait(lambda: len(got.applied()) >= 500, 'the 500 inputs applied')
    assert got.applied() == values
    indices = [index for index, _ in got.ticks]
    assert all(b > a for a, b in zip(indices, indices[1:]))
    assert process.items.lost == 0 and process.items.out_of_order == 0
    assert process.link.frames_lost == 0
    assert process.stop()
    assert process.process.returncode == 0
    assert process.final['reason'] == 'stopped by the driver'
    assert process.final['submitted'] == 500 and process.final['ticks_stopped']
    assert got.deaths == []         # a stop asked for is no death


def test_an_item_its_driver_cannot_take_is_counted_and_the_rest_come():
    got = Ticks()

    def on_item(kind, body):
        if kind == wire.TICK and not got.ticks:
            got.ticks.append((0, []))
            raise ValueError('cannot take the first tick')
        got.on_item(kind, body)
    process = DeviceProcess(FIRMWARE, {'tick_rate': 1000.0}, on_item)
    try:
        process.wait_ready(TIMEOUT)
        got.wait(lambda: len(got.ticks) > 1, 'ticks after the refused one')
        process.submit([7])
        got.wait(lambda: 7 in got.applied(), 'the input applied')
        assert process.item_errors == 1
        assert process.last_error == "ValueError('cannot take the first tick')"
    finally:
        process.stop()


def test_a_call_answers_after_the_inputs_sent_before_it(device):
    process, _ = device(tick_rate=10.0)
    process.wait_ready(TIMEOUT)
    process.submit([1, 2, 3])
    process.submit([4])
    assert process.call('submitted').result(TIMEOUT) == 4
    with pytest.raises(DeviceError, match='no call nothing'):
        process.call('nothing').result(TIMEOUT)


def test_a_firmware_that_cannot_start_says_why(device):
    process, got = device(firmware='rig_device_firmware:failing')
    with pytest.raises(DeviceError, match='ValueError: tick_rate must be > 0'):
        process.wait_ready(TIMEOUT)
    assert process.process.wait(TIMEOUT) == 1


def test_a_killed_device_is_reported_once_with_its_signal(device):
    process, got = device()
    process.wait_ready(TIMEOUT)
    pending = process.call('submitted')       # may be answered before the kill, or fail
    os.kill(process.pid, signal.SIGKILL)
    got.wait(lambda: got.deaths, 'the death reported')
    assert got.deaths == [f'the rig device (pid {process.pid}) has ended: killed by SIGKILL']
    with pytest.raises(DeviceError, match='killed by SIGKILL'):
        process.submit([1])
    with pytest.raises(DeviceError, match='killed by SIGKILL'):
        process.call('submitted').result(TIMEOUT)
    assert pending.done()


def test_sigterm_stops_the_device_in_order_and_is_reported(device):
    process, got = device()
    process.wait_ready(TIMEOUT)
    os.kill(process.pid, signal.SIGTERM)
    got.wait(lambda: got.deaths, 'the end reported')
    assert got.deaths == [f'the rig device (pid {process.pid}) has ended: exit code 0']
    assert process.final['reason'] == 'SIGTERM' and process.final['ticks_stopped']
    late = process.call('submitted')        # failed at once: no answer can come
    assert isinstance(late.exception(timeout=0), DeviceError)


def test_the_device_leaves_sigint_and_sighup_to_its_driver(device):
    # A terminal's Ctrl-C reaches the whole process group; the driver stops the device.
    process, _ = device()
    process.wait_ready(TIMEOUT)
    with open(f'/proc/{process.pid}/status') as status:
        ignored, = [int(line.split()[1], 16) for line in status if line.startswith('SigIgn:')]
    for number in (signal.SIGINT, signal.SIGHUP):
        assert ignored & (1 << (number - 1)), number.name
    assert not ignored & (1 << (signal.SIGTERM - 1))


def test_the_device_ends_when_its_driver_is_killed(tmp_path):
    # The device inherits the driver's stdout: the test's read ends only when both have gone.
    driver = textwrap.dedent(f"""
        import sys
        from stickslip_ros.rig.device import DeviceProcess
        device = DeviceProcess({FIRMWARE!r}, {{'tick_rate': 100.0}}, lambda kind, body: None)
        device.wait_ready({TIMEOUT})
        print(device.pid, flush=True)
        sys.stdin.read()
        """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(os.path.abspath(__file__))] + sys.path))
    proc = subprocess.Popen([sys.executable, '-c', driver], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, env=env, text=True)
    try:
        pid = int(proc.stdout.readline())
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(TIMEOUT)
        out, _ = proc.communicate(timeout=TIMEOUT)    # EOF: the device has closed it too
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert out == ''
    # Its files closed, the device is in its exit; wait for the kernel to finish it.
    deadline = time.monotonic() + TIMEOUT
    while not gone(pid):
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for the device (pid {pid}) to end')
        time.sleep(0.01)


def test_a_hole_in_the_numbers_is_counted_as_lost():
    check = SequenceCheck()
    skipped = [check.accept(seq) for seq in (0, 1, 3, 3, 4, 7)]
    assert skipped == [0, 0, 1, 0, 0, 2]
    assert (check.lost, check.out_of_order, check.expected) == (3, 1, 8)


class HeldLink:
    """A link whose sends wait until released: a driver that has stopped reading."""

    def __init__(self):
        self.frames = []
        self.entered = threading.Event()
        self.release = threading.Event()

    def send(self, kind, body):
        self.entered.set()
        self.release.wait(TIMEOUT)
        self.frames.append((kind, body))


def test_a_driver_behind_loses_the_oldest_state_never_what_is_kept():
    link = HeldLink()
    out = Outgoing(link, max_items=3)
    out.put(wire.TICK, 'state 0', keep=False)
    assert link.entered.wait(TIMEOUT)      # the sender holds item 0, the queue is empty
    keep = {1: False, 2: True, 3: False, 4: False, 5: True, 6: False}
    for seq, kept in keep.items():
        assert out.put(wire.TICK, f'item {seq}', keep=kept) == seq
    link.release.set()
    assert out.close(TIMEOUT)
    # three queued at most: 4 drops 1, 5 drops 3, 6 drops 4 (the oldest droppable each time)
    assert out.dropped == 3
    sent = [seq for _, items in link.frames for seq, _, _ in items]
    assert sent == [0, 2, 5, 6]
    check = SequenceCheck()
    for seq in sent:
        check.accept(seq)
    assert check.lost == 3

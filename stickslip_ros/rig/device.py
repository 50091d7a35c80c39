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
The rig as a device: its firmware ticking in a process of its own, and the driver's handle.

No ROS in here.  The real-time part of the rig (a :class:`Firmware`: the controller and what
it makes of each tick) runs in ``python -m stickslip_ros.rig.device``, like a device's
firmware: its own interpreter, its own tick thread (:class:`stickslip_ros.rig.realtime.TickLoop`),
nothing else of the driver's to share a lock with.  The driver (the ROS node) holds a
:class:`DeviceProcess`: it starts the device, hands it inputs and calls, receives what each tick
made, and stops it; they talk over one link (:mod:`stickslip_ros.rig.link`).

The firmware is named, not pickled: ``'module:function'``, called in the device as
``function(config, device)`` with the picklable ``config`` and the :class:`Device` (its
``log`` and ``loop``), returning the Firmware.

Life and death: the device ends when told (``stop``: the tick thread stops, the firmware
closes, ``bye``), on SIGTERM (the same), and when its driver has gone (the link reads
end-of-file: a driver killed by SIGKILL leaves no device behind).  SIGINT and SIGHUP, which a
terminal sends to the whole process group, are left to the driver, which stops the device in
its own order.  The driver sees the device's end as end-of-file on the link, and reports a
death it did not ask for once (``on_death(reason)``).

A second link carries the inputs of an input process (the driver's reader of its input
topics, :attr:`DeviceProcess.inputs_socket`) to the device straight, past the driver's
interpreter: its inputs go to the firmware's ``submit_inputs``, its counts to ``count``, its
lines to the driver's log.  The device outlives that link's end (said once in the log).
"""

from concurrent.futures import Future
import importlib
import itertools
from multiprocessing.connection import wait
import signal
import socket
import subprocess
import sys
import threading
from typing import Callable, Optional, Protocol

from stickslip_ros.rig import link as wire
from stickslip_ros.rig.link import LinkClosed, LinkEnd, Outgoing, SequenceCheck
from stickslip_ros.rig.realtime import TickLoop

START = 'start'         # the driver's first frame: (firmware name, config, sys.path)
POLL_S = 0.1            # the device's longest wait for a frame: a SIGTERM is seen within it
STOP_S = 5.0            # longest the driver waits for a stopped device to end


class DeviceError(Exception):
    """The device could not start, or has ended: the reason, on one line."""


class Firmware(Protocol):
    """What the device runs: a controller ticked at its tick rate."""

    controller: object          # a RigController
    priority: int               # SCHED_FIFO priority of the tick thread (0: normal)
    ready: object               # the start-up report handed to the driver

    def on_tick(self, result) -> object:
        """Return what the driver gets of a tick (None: nothing), under the controller lock."""

    def submit(self, items: list) -> None:
        """Take the driver's inputs, in order."""

    def submit_inputs(self, items: list) -> None:
        """Take the input process's inputs, in order."""

    def count(self, increments: dict) -> None:
        """Add the input process's counts."""

    def call(self, name: str, args: tuple) -> object:
        """Answer a call of the driver (on the device's command thread)."""

    def close(self) -> dict:
        """Finish (finalize a recording); return counts for the driver's last report."""


class Device:
    """The device side: the firmware, its tick thread and the link's outgoing items."""

    def __init__(self, link: LinkEnd, firmware_name: str, config,
                 inputs: Optional[LinkEnd] = None):
        self.link = link
        self.inputs = inputs
        self.out = Outgoing(link)
        self.loop = None
        self.firmware = load(firmware_name)(config, self)
        controller = self.firmware.controller
        self.loop = TickLoop(controller, controller.tick_rate, self.emit, self.log,
                             priority=getattr(self.firmware, 'priority', 0))

    def log(self, level: str, text: str) -> None:
        """Send a log line to the driver (any thread, never blocks)."""
        self.out.put(wire.LOG, (level, text))

    def emit(self, result) -> None:
        """Hand on one tick's result (the tick thread, or a call that ticks; under the lock)."""
        if result.timing is not None and self.loop is not None:
            self.loop.retime(result.timing.tick_rate)
        body = self.firmware.on_tick(result)
        if body is not None:
            self.out.put(wire.TICK, body, keep=bool(result.events))

    def serve(self, stopping: threading.Event) -> str:
        """Tick, and carry out the driver's frames until told to stop; return why it stopped."""
        self.out.put(wire.READY, getattr(self.firmware, 'ready', None))
        if getattr(self.firmware, 'starts_ticking', True):   # else at a call of its own
            self.loop.start()
        ends = {self.link.connection: self.link}
        if self.inputs is not None:
            ends[self.inputs.connection] = self.inputs
        while not stopping.is_set():
            for connection in wait(list(ends), POLL_S):
                end = ends[connection]
                try:
                    kind, body = end.recv()
                except LinkClosed:
                    if end is self.link:
                        return 'the driver has gone'
                    del ends[connection]
                    if not stopping.is_set():
                        self.log('warning', 'the input process has ended: no input topic '
                                 'reaches the rig')
                    continue
                if end is self.inputs:
                    self._from_inputs(kind, body)
                elif kind == wire.INPUTS:
                    self.firmware.submit(body)
                elif kind == wire.CALL:
                    self._call(*body)
                elif kind == wire.STOP:
                    return 'stopped by the driver'
        return 'SIGTERM'

    def _from_inputs(self, kind: str, body) -> None:
        if kind == wire.INPUTS:
            self.firmware.submit_inputs(body)
        elif kind == wire.COUNTS:
            self.firmware.count(body)
        elif kind == wire.LOG:
            self.log(*body)

    def _call(self, call_id: int, name: str, args: tuple) -> None:
        try:
            value = self.firmware.call(name, args)
        except Exception as exc:   # noqa: B902 - the driver gets it; the device goes on
            self.out.put(wire.REPLY, (call_id, False, f'{type(exc).__name__}: {exc}'))
        else:
            self.out.put(wire.REPLY, (call_id, True, value))

    def close(self, reason: str) -> None:
        """Stop ticking, close the firmware, send what is queued and ``bye``."""
        stopped = self.loop.stop(timeout=1.0)
        counts = {}
        try:
            counts = dict(self.firmware.close() or {})
        finally:
            counts.update(reason=reason, ticks_stopped=stopped, items_dropped=self.out.dropped)
            self.out.close(timeout=1.0)
            try:
                self.link.send(wire.BYE, counts)
            except LinkClosed:
                pass
            self.link.close()


def load(name: str) -> Callable:
    """Return the callable ``'module:attribute'`` names."""
    module, _, attribute = name.partition(':')
    return getattr(importlib.import_module(module), attribute)


def main(argv=None) -> int:
    """
    Run the device on the link whose descriptor is the first argument (the driver's child).

    A second argument is the descriptor of the input process's link.
    """
    argv = sys.argv[1:] if argv is None else argv
    stopping = threading.Event()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda number, frame: stopping.set())
    from multiprocessing.connection import Connection
    link = LinkEnd(Connection(int(argv[0])))
    inputs = LinkEnd(Connection(int(argv[1]))) if len(argv) > 1 else None
    try:
        frame = link.recv()
    except LinkClosed:
        return 1
    kind, (firmware_name, config, path) = frame
    sys.path[:0] = [p for p in path if p not in sys.path]
    try:
        device = Device(link, firmware_name, config, inputs)
    except Exception as exc:   # noqa: B902 - said to the driver, which reports it
        out = Outgoing(link)
        out.put(wire.FAILED, f'{type(exc).__name__}: {exc}')
        out.close()
        link.close()
        return 1
    device.close(device.serve(stopping))
    return 0


def death_reason(returncode: Optional[int]) -> str:
    """Return how a process ended, in words."""
    if returncode is None:
        return 'still running'
    if returncode < 0:
        try:
            return f'killed by {signal.Signals(-returncode).name}'
        except ValueError:
            return f'killed by signal {-returncode}'
    return f'exit code {returncode}'


class DeviceProcess:
    """
    The driver's handle on a device process.

    ``on_item(kind, body)`` receives each ``tick`` and ``log`` item in order, on the link's
    reader thread (an exception it raises is counted, ``item_errors`` and ``last_error``, and
    the next item goes on); ``on_death(reason)`` is called once if the device ends unasked.
    :attr:`items` counts the holes in the device's item numbers (items dropped there).
    While ``on_item`` has a tick, :attr:`ticks_behind` says how many later ticks have
    already arrived (a driver that falls behind may leave the state of those stale ticks out).
    """

    def __init__(self, firmware_name: str, config, on_item: Callable[[str, object], None],
                 on_death: Callable[[str], None] = lambda reason: None,
                 python: str = sys.executable):
        self._on_item = on_item
        self._on_death = on_death
        mine, theirs = wire.pair()
        # the input process's link: the device's end, and the one the driver hands on
        inputs_device, self.inputs_socket = socket.socketpair()
        self.process = subprocess.Popen(
            [python, '-m', 'stickslip_ros.rig.device', str(theirs.fileno()),
             str(inputs_device.fileno())],
            pass_fds=(theirs.fileno(), inputs_device.fileno()))
        theirs.close()      # the device's end is the device's alone: its death is our EOF
        inputs_device.close()
        self.link = LinkEnd(mine)
        self.items = SequenceCheck()
        self.ready = Future()
        self.final = None           # the device's last report (``bye``)
        self.item_errors = 0        # items whose on_item raised
        self.ticks_behind = 0
        self.last_error = ''
        self._calls = {}
        self._calls_lock = threading.Lock()
        self._ids = itertools.count()
        self._stopping = False
        self._ended_reason = None   # set once the link has ended: no answer comes after it
        self.link.send(START, (firmware_name, config, list(sys.path)))
        self._reader = threading.Thread(target=self._read, name='rig_device_link',
                                        daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        """Return the device's process id."""
        return self.process.pid

    @property
    def alive(self) -> bool:
        """Return whether the device process runs."""
        return self.process.poll() is None

    def wait_ready(self, timeout: float):
        """Return the firmware's start-up report; DeviceError if it failed or ended first."""
        return self.ready.result(timeout)

    def submit(self, items: list) -> None:
        """Hand inputs to the device, in order; DeviceError if it has gone."""
        self._send(wire.INPUTS, list(items))

    def call(self, name: str, *args) -> Future:
        """Call the firmware; the Future gets its value, or a DeviceError."""
        future = Future()
        with self._calls_lock:
            if self._ended_reason is not None:      # no answer would come
                future.set_exception(DeviceError(self._ended_reason))
                return future
            call_id = next(self._ids)
            self._calls[call_id] = future
        try:
            self._send(wire.CALL, (call_id, name, args))
        except DeviceError as exc:
            self._answer(call_id, exc)
        return future

    def _answer(self, call_id: int, error: Optional[Exception], value=None) -> None:
        with self._calls_lock:
            future = self._calls.pop(call_id, None)
        if future is None:
            return
        if error is None:
            future.set_result(value)
        else:
            future.set_exception(error)

    def stop(self, timeout: float = STOP_S) -> bool:
        """
        Stop the device and wait for its end; return whether it ended of itself in time.

        A device that does not end within ``timeout`` is terminated, then killed.
        """
        self._stopping = True
        try:
            self.link.send(wire.STOP, None)
        except LinkClosed:
            pass
        try:
            self.process.wait(timeout)
            clean = True
        except subprocess.TimeoutExpired:
            clean = False
            self.process.terminate()
            try:
                self.process.wait(1.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join(timeout)
        self.link.close()
        self.inputs_socket.close()
        return clean

    def _send(self, kind: str, body) -> None:
        try:
            self.link.send(kind, body)
        except LinkClosed:
            raise DeviceError(f'the rig device has ended ({self._ended()})') from None

    def _ended(self) -> str:
        try:
            return death_reason(self.process.wait(1.0))
        except subprocess.TimeoutExpired:
            return 'its link closed'

    def _read(self) -> None:
        try:
            while True:
                kind, body = self.link.recv()
                if kind == wire.BYE:
                    self.final = body
                    break
                ticks = sum(1 for _, item_kind, _ in body if item_kind == wire.TICK)
                for seq, item_kind, item in body:
                    self.items.accept(seq)
                    if item_kind == wire.TICK:
                        ticks -= 1
                        self.ticks_behind = ticks
                    self._dispatch(item_kind, item)
        except LinkClosed:
            pass
        reason = f'the rig device (pid {self.pid}) has ended: {self._ended()}'
        error = DeviceError(reason)
        if not self.ready.done():
            self.ready.set_exception(error)
        with self._calls_lock:
            self._ended_reason = reason
            waiting, self._calls = list(self._calls.values()), {}
        for future in waiting:
            future.set_exception(error)
        if not self._stopping:
            self._on_death(reason)

    def _dispatch(self, kind: str, item) -> None:
        if kind == wire.REPLY:
            call_id, ok, value = item
            self._answer(call_id, None if ok else DeviceError(value), value)
        elif kind == wire.READY:
            self.ready.set_result(item)
        elif kind == wire.FAILED:
            self.ready.set_exception(DeviceError(item))
        else:
            try:
                self._on_item(kind, item)
            except Exception as exc:   # noqa: B902 - the reader must outlive a bad item
                self.item_errors += 1
                self.last_error = repr(exc)


if __name__ == '__main__':
    sys.exit(main())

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
SIGINT, SIGTERM and SIGHUP as a request to shut down, handled by the main thread alone.

rclpy's own handlers shut the context down from the signal path while the program's threads
may still publish and its main thread calls ``try_shutdown`` too (ros2/rclpy#1352): now and
then that crashed the rig (SIGSEGV) or ended it with "rcl_shutdown already called".  With
``requested_by_signals`` a signal only sets an Event; the program stops its work, destroys
its nodes and shuts rclpy down itself, in that order.
"""

import contextlib
import os
import signal
import socket
import sys
import threading
from typing import Callable

import rclpy
from rclpy.signals import SignalHandlerOptions

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def shutdown_handler(stop, insist: bool = True, notice: str = ''):
    """
    Return a signal handler: the first signal sets ``stop``; what a second one does.

    ``insist``: a second signal raises KeyboardInterrupt (a program with nothing to lose).
    Otherwise a second signal never interrupts the shutdown under way (a recording's
    finalization): ``notice`` is written to stderr, once, and the shutdown goes on.
    """
    noticed = []

    def handler(number, frame):
        if not stop.is_set():
            stop.set()
        elif insist:
            raise KeyboardInterrupt
        elif notice and not noticed:
            noticed.append(number)
            # os.write, not print: the main thread may be inside a print of its own
            os.write(sys.stderr.fileno(), notice.encode() + b'\n')
    return handler


@contextlib.contextmanager
def requested_by_signals(insist: bool = True, notice: str = '', restore: bool = True):
    """
    Yield an Event set by SIGINT, SIGTERM or SIGHUP; the previous handlers come back on exit.

    ``insist`` and ``notice``: what a second signal does (:func:`shutdown_handler`).
    ``restore=False``: the signals are ignored after the block, for a program that ends
    there.  (The interpreter's finalization puts back the default action of a signal with a
    Python handler, and DDS's teardown takes a while: a late signal would kill the process
    between its finalized files and its exit code.)
    """
    stop = threading.Event()
    handler = shutdown_handler(stop, insist, notice)
    previous = {number: signal.signal(number, handler) for number in SIGNALS}
    try:
        yield stop
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler if restore else signal.SIG_IGN)


@contextlib.contextmanager
def wake_on_signals(wake: Callable[[], None]):
    """
    Call ``wake`` (from a thread of its own) whenever a signal arrives, while in the block.

    A Python signal handler runs only when the main thread next runs Python, and a main
    thread blocked in an executor's wait runs none until the wait ends.  The signal's number,
    written to a wakeup fd by the interpreter's C handler, ends that wait at once through
    ``wake`` (a guard condition's trigger), instead of a periodic timeout.
    """
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    previous = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)

    def run():
        while True:
            try:
                if not reader.recv(64):
                    return
            except OSError:
                return
            wake()
    thread = threading.Thread(target=run, name='signal_wake', daemon=True)
    thread.start()
    try:
        yield
    finally:
        signal.set_wakeup_fd(previous)
        reader.shutdown(socket.SHUT_RDWR)     # the thread's recv returns
        thread.join(1.0)
        reader.close()
        writer.close()


def init(args=None, context=None):
    """``rclpy.init`` without rclpy's signal handlers (see the module docstring)."""
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)

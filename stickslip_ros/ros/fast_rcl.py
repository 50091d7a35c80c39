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
rcl calls made without the interpreter costs of rclpy's Python paths.

**A publish with the GIL released.**  rclpy's ``Publisher.publish`` holds the GIL through
the whole DDS write.  A write is cheap to a live reader, but to a matched reader whose
process died it burns CPU until that reader's lease ends (Fast DDS retries the dead
locator), and a reliable write to a slow reader waits on its history; with the lock held,
that time is taken from the tick thread.  The same write, ``rcl_publish_serialized_message``
called through ctypes (a foreign call releases the GIL), runs beside the tick thread
instead.  It calls the librcl that rclpy itself has loaded (found in the process's mappings,
so one copy of rcl and its rmw), through the publisher's own handle held for the call (the
handle cannot be destroyed under it).  Where that library or its symbol is missing, rclpy's
``publish`` is used.

**A take with the GIL released.**  rclpy's ``take_message`` also holds the GIL in DDS, and a
take from a history with a backlog costs many times one from a drained history: in a burst of
inputs the tick thread would wait for the lock through all of them.  :class:`SerializedTaker`
takes through ``rcl_take_serialized_message`` into a buffer of its own and returns the bytes
and their reception time.

**A log line without the caller's frame.**  rclpy's logger finds its caller on every call
(``inspect.getframeinfo`` and ``os.path.realpath`` of each frame's file), which holds the
GIL far longer than writing the line; :func:`log` passes rcutils a fixed call site instead,
and :class:`LogWriter` writes the lines of any thread on a thread of its own (an executor
woken for them would walk every entity of its node in Python first).
"""

import collections
import ctypes
import os
import threading
from typing import Callable, Optional

from rclpy.logging import LoggingSeverity

RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401    # nothing to take


class _Allocator(ctypes.Structure):
    # rcutils_allocator_t: four function pointers and a state pointer (unused by a publish).
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _SerializedMessage(ctypes.Structure):
    # rcl_serialized_message_t (rcutils_uint8_array_t): the buffer is the bytes' own (no copy).
    _fields_ = [('buffer', ctypes.c_char_p), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _OwnedMessage(ctypes.Structure):
    # rcl_serialized_message_t again, its buffer allocated by rcutils (rmw may grow it)
    _fields_ = [('buffer', ctypes.c_void_p), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _MessageInfo(ctypes.Structure):
    # rmw_message_info_t: the stamps and sequence numbers, then room for the publisher's gid
    # and the intra-process flag (read by nobody here)
    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64),
                ('reception_sequence_number', ctypes.c_uint64),
                ('rest', ctypes.c_uint8 * 64)]


class _ErrorString(ctypes.Structure):
    _fields_ = [('str', ctypes.c_char * 1024)]   # rcutils_error_string_t


def _loaded(name: str) -> Optional[str]:
    """Return the path of the shared library ``name`` this process has mapped, if any."""
    try:
        with open('/proc/self/maps') as maps:
            for line in maps:
                path = line.rstrip().rpartition(' ')[2]
                if os.path.basename(path) == name:
                    return path
    except OSError:
        pass
    return None


class _Rcl:
    """The two rcl / rcutils calls a publish needs, bound once."""

    def __init__(self):
        rcl, rcutils = _loaded('librcl.so'), _loaded('librcutils.so')
        if rcl is None or rcutils is None:
            raise OSError('librcl.so / librcutils.so are not loaded in this process')
        librcl = ctypes.CDLL(rcl)
        self.publish = librcl.rcl_publish_serialized_message
        self.publish.argtypes = [ctypes.c_void_p, ctypes.POINTER(_SerializedMessage),
                                 ctypes.c_void_p]
        self.publish.restype = ctypes.c_int32
        self.take = librcl.rcl_take_serialized_message
        self.take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_OwnedMessage),
                              ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        self.take.restype = ctypes.c_int32
        utils = ctypes.CDLL(rcutils)
        self.default_allocator = utils.rcutils_get_default_allocator
        self.default_allocator.restype = _Allocator
        self.array_init = utils.rcutils_uint8_array_init
        self.array_init.argtypes = [ctypes.POINTER(_OwnedMessage), ctypes.c_size_t,
                                    ctypes.POINTER(_Allocator)]
        self.array_init.restype = ctypes.c_int32
        self.array_fini = utils.rcutils_uint8_array_fini
        self.array_fini.argtypes = [ctypes.POINTER(_OwnedMessage)]
        self.array_fini.restype = ctypes.c_int32
        self._error = utils.rcutils_get_error_string
        self._error.restype = _ErrorString
        self._reset = utils.rcutils_reset_error

    def error(self, call: str, ret: int) -> str:
        """Return rcl's error text for a failed call, and clear it."""
        text = self._error().str.decode(errors='replace')
        self._reset()
        return '%s failed (%d): %s' % (call, ret, text)


_rcl: Optional[_Rcl] = None


def _bound() -> Optional[_Rcl]:
    global _rcl
    if _rcl is None:
        try:
            _rcl = _Rcl()
        except (OSError, AttributeError):
            return None
    return _rcl


def serialized_sender(publisher) -> Callable[[bytes], None]:
    """
    Return ``send(data)``: publish the CDR bytes ``data`` on ``publisher``, GIL released.

    ``publisher`` is an rclpy Publisher whose type the bytes serialize.  A failed write
    raises RuntimeError with rcl's reason, as rclpy's ``publish`` would raise.
    """
    rcl = _bound()
    if rcl is None:
        return publisher.publish
    handle = publisher.handle
    pointer = handle.pointer
    publish, byref, message = rcl.publish, ctypes.byref, _SerializedMessage

    def send(data: bytes) -> None:
        serialized = message(data, len(data), len(data))
        with handle:
            ret = publish(pointer, byref(serialized), None)
        if ret != RCL_RET_OK:
            raise RuntimeError(rcl.error('rcl_publish_serialized_message', ret))

    return send


class SerializedTaker:
    """
    Take a subscription's messages as CDR bytes with the GIL released.

    ``take()`` returns (bytes, reception time [ns, wall clock]) or None when nothing waits.
    Where the library is missing, rclpy's ``take_message`` serves (the subscription is raw).
    Call ``close()`` when done (the buffer is rcutils'); calls from several threads must be
    serialized by the caller.
    """

    CAPACITY = 256      # bytes; rmw grows the buffer for a larger message

    def __init__(self, subscription):
        self._subscription = subscription
        self._handle = subscription.handle
        self._rcl = _bound()
        self._message = None
        if self._rcl is not None:
            message = _OwnedMessage()
            allocator = self._rcl.default_allocator()
            if self._rcl.array_init(ctypes.byref(message), self.CAPACITY,
                                    ctypes.byref(allocator)) == RCL_RET_OK:
                self._message, self._info = message, _MessageInfo()
                self._args = (self._handle.pointer, ctypes.byref(message),
                              ctypes.byref(self._info), None)

    def take(self):
        """Return the next message's (bytes, received_timestamp ns), or None."""
        if self._message is None:
            with self._handle:
                taken = self._handle.take_message(self._subscription.msg_type, True)
            if taken is None:
                return None
            data, info = taken
            return data, info.get('received_timestamp') or 0
        with self._handle:
            ret = self._rcl.take(*self._args)
        if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != RCL_RET_OK:
            raise RuntimeError(self._rcl.error('rcl_take_serialized_message', ret))
        message = self._message
        return (ctypes.string_at(message.buffer, message.buffer_length),
                self._info.received_timestamp)

    def close(self) -> None:
        """Free the buffer."""
        if self._message is not None:
            self._rcl.array_fini(ctypes.byref(self._message))
            self._message = None
            self._rcl = None


def releases_gil() -> bool:
    """Return whether :func:`serialized_sender` writes with the interpreter lock released."""
    return _bound() is not None


def log(logger, level: str, text: str) -> None:
    """Write ``text`` at ``level`` ('error', 'warning' or 'info') to an rclpy ``logger``."""
    severity = _SEVERITIES[level]
    if not logger.is_enabled_for(severity):
        return
    if _rcutils_log is None:
        logger.log(text, severity)
    else:
        _rcutils_log(severity, logger.name, text, 'log', __file__, 0)


def _bind_log():
    try:
        from rclpy.impl.implementation_singleton import rclpy_implementation
        return rclpy_implementation.rclpy_logging_rcutils_log
    except (ImportError, AttributeError):
        return None


_rcutils_log = _bind_log()
_SEVERITIES = {'error': LoggingSeverity.ERROR, 'warning': LoggingSeverity.WARN,
               'info': LoggingSeverity.INFO}


class LogWriter:
    """
    Log lines queued from any thread (``put``, never blocks), written by a thread of its own.

    ``logger()`` returns the rclpy logger to write to, asked each time lines are written;
    :meth:`flush` writes what is queued now (the caller's thread), :meth:`close` the rest.
    """

    def __init__(self, logger: Callable[[], object], name: str = 'rig_log'):
        self._logger = logger
        self._lines = collections.deque()
        self._writing = threading.Lock()     # lines go out in order, from one thread at a time
        self._wake = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, lines) -> None:
        """Queue (level, text) pairs ('error', 'warning' or 'info')."""
        self._lines.extend(lines)
        if self._closed:
            self.flush()     # no thread any more: written here
        else:
            self._wake.set()

    def flush(self) -> None:
        """Write every line queued so far."""
        with self._writing:
            if not self._lines:
                return
            logger = self._logger()
            while self._lines:
                level, text = self._lines.popleft()
                log(logger, level, text)

    def close(self, timeout: float = 1.0) -> None:
        """Write what is queued and stop the thread."""
        self._closed = True
        self._wake.set()
        self._thread.join(timeout)
        self.flush()

    def _run(self) -> None:
        while not self._closed:
            self._wake.wait()
            self._wake.clear()
            self.flush()

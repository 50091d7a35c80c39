"""
Record a session without ever stalling the caller: a bounded queue and a writer thread.

The node's real-time tick calls ``record()``: it serializes the message to CDR (a few
microseconds; see bench/bench_mcap.py for why here and not in the thread) and appends it to a
deque, or, when the queue is full, drops it and counts the drop.  It never blocks, never does
I/O and never raises.  A writer thread drains the queue into a SessionWriter, cuts a chunk at
``chunk_size`` bytes or every ``flush_interval`` seconds (whichever comes first), so that after
a SIGKILL every chunk older than about a second is in the file.  A write error (ENOSPC, EIO)
stops recording: ``state`` becomes 'error' and ``last_error`` says why; every message
accepted before is then counted either as written (in a complete chunk, recoverable with
``--recover``) or as dropped (queued, or in the chunk that could not be written).

A recording owns its file: a path that exists (a finished session is never overwritten) or
that another recorder is writing (its lock is held) is refused at construction, with the
reason of check_record_path() (see stickslip_ros.sessions.record_path).

The library installs no signal handler: the node calls ``close()`` (idempotent, safe from a
signal or atexit handler) on SIGINT/SIGTERM to finalize the file with its summary.
"""

import collections
import os
import threading
import time
from typing import Any, Dict, Optional

from stickslip_ros.sessions import (check_record_path, DEFAULT_CHUNK_SIZE, RecordPathError,
                                    serialize, SessionWriter)

_SLICE_S = 0.0003

IDLE = 'idle'
RECORDING = 'recording'
ERROR = 'error'


class _Command:
    """A queued call on the writer (channel, metadata): ordered with the messages."""

    __slots__ = ('method', 'args')

    def __init__(self, method, *args):
        self.method = method
        self.args = args


def _describe(exc):
    if isinstance(exc, OSError) and exc.strerror:
        where = f' ({exc.filename})' if exc.filename else ''
        return f'{exc.strerror} [errno {exc.errno}]{where}'
    return f'{type(exc).__name__}: {exc}'


class Recorder:
    """
    Record messages to a session file from a real-time loop.

    ``path``, ``metadata``, ``compression`` and ``chunk_size`` as for SessionWriter; parent
    directories are created; the file must not exist (see check_record_path()).
    ``queue_size`` bounds the messages waiting for the writer thread.
    ``serialize_in='caller'`` (default) serializes in record(), so the caller may
    reuse its message objects; 'writer' moves that work to the thread (then the caller must
    not modify a message after recording it).  Recording starts at construction, which opens
    the file and writes header and metadata (so construct it outside the tick); a path that
    is refused or cannot be written leaves the recorder in state 'error' (``last_error``: one
    line) instead of raising.
    """

    def __init__(self, path: os.PathLike, metadata: Optional[Dict[str, Any]] = None,
                 queue_size: int = 20000, compression: str = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, flush_interval: float = 1.0,
                 serialize_in: str = 'caller'):
        if serialize_in not in ('caller', 'writer'):
            raise ValueError(f"serialize_in must be 'caller' or 'writer', got {serialize_in!r}")
        if queue_size < 1:
            raise ValueError(f'queue_size must be >= 1, got {queue_size}')
        self.path = os.fspath(path)
        self.queue_size = int(queue_size)
        self.flush_interval = float(flush_interval)
        self._in_caller = serialize_in == 'caller'
        self._queue = collections.deque()
        self._drop_lock = threading.Lock()
        self._dropped = 0
        self._taken = 0              # messages the writer thread took off the queue
        self._written = 0
        self._flushed = 0
        self._bytes = 0
        self._last_error = None
        self._stopping = False
        self._closed = False
        self._writer = None
        self._thread = None
        self._state = RECORDING
        reason = check_record_path(self.path)
        if reason is not None:
            self._refuse(f'cannot record to {self.path}: {reason}')
            return
        try:
            os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
            self._writer = SessionWriter(self.path, metadata, compression=compression,
                                         chunk_size=chunk_size, exclusive=True)
            self._bytes = self._writer.bytes_written
        except RecordPathError as exc:      # taken since the check
            self._refuse(str(exc))
            return
        except (OSError, ValueError, LookupError, TypeError) as exc:
            self._fail(exc)
            return
        self._thread = threading.Thread(target=self._run, name='stickslip_recorder',
                                        daemon=True)
        self._thread.start()

    # -- caller side: O(1), never blocks, never raises
    def record(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> bool:
        """Queue one message; return False if it was dropped (queue full or error)."""
        state = self._state
        if state != RECORDING or self._stopping:
            if state == ERROR:
                self._count_drop()
            return False
        if len(self._queue) >= self.queue_size:
            self._count_drop()
            return False
        if self._in_caller:
            try:
                data = serialize(msg)
            except Exception as exc:  # noqa: B902 - a bad message must not break the tick
                self._last_error = f'{topic}: cannot serialize {type(msg).__name__}: {exc}'
                self._count_drop()
                return False
            self._queue.append((topic, type(msg), data, log_time_ns, publish_time_ns))
        else:
            self._queue.append((topic, type(msg), msg, log_time_ns, publish_time_ns))
        return True

    def record_serialized(self, topic: str, msg_type: Any, data: bytes, log_time_ns: int,
                          publish_time_ns: int) -> bool:
        """Queue CDR bytes of ``msg_type`` (a class or 'pkg/msg/Type'); False if dropped."""
        if self._state != RECORDING or self._stopping:
            if self._state == ERROR:
                self._count_drop()
            return False
        if len(self._queue) >= self.queue_size:
            self._count_drop()
            return False
        self._queue.append(_Command('write_serialized', topic, data, log_time_ns,
                                    publish_time_ns, msg_type))
        return True

    def add_channel(self, topic: str, msg_type: Any, qos: Any = None) -> None:
        """Declare a topic's type and offered QoS before its first message (queued, ordered)."""
        if self._state == RECORDING and not self._stopping:
            self._queue.append(_Command('add_channel', topic, msg_type, qos))

    def add_metadata(self, name: str, data: Dict[str, Any]) -> None:
        """Write a Metadata record (dict of str to str) at this point of the session."""
        if self._state == RECORDING and not self._stopping:
            self._queue.append(_Command('add_metadata', name, dict(data)))

    def _count_drop(self):
        with self._drop_lock:      # held for one addition: never waits on I/O
            self._dropped += 1

    # -- stats
    @property
    def state(self) -> str:
        """Return 'recording', 'idle' (stopped, file finalized) or 'error' (see last_error)."""
        return self._state

    @property
    def written(self) -> int:
        """Messages handed to the writer (in the file once their chunk is complete)."""
        return self._written

    @property
    def dropped(self) -> int:
        """Messages lost: queue full, serialization failed, offered after or lost in an error."""
        return self._dropped

    @property
    def flushed(self) -> int:
        """Messages in completed chunks: in the file, readable even after a SIGKILL."""
        return self._flushed

    @property
    def bytes_written(self) -> int:
        """Bytes in the file so far (stats()['bytes'])."""
        return self._bytes

    @property
    def queued(self) -> int:
        """Items waiting for the writer thread."""
        return len(self._queue)

    @property
    def last_error(self) -> Optional[str]:
        """Text of the last error, or None."""
        return self._last_error

    def stats(self) -> Dict[str, Any]:
        """All counters at once: a dict for logs and diagnostics."""
        if self._state == ERROR and self._queue:
            self._drain()
        return {'state': self._state, 'path': self.path, 'written': self._written,
                'flushed': self._flushed, 'dropped': self._dropped, 'bytes': self._bytes,
                'queued': len(self._queue),
                'last_error': self._last_error}

    # -- writer thread
    def _run(self):
        writer, queue = self._writer, self._queue
        in_caller = self._in_caller
        last_flush = time.monotonic()
        try:
            while True:
                if queue:
                    # Work in slices of ~0.3 ms and yield the GIL between them
                    # (time.sleep releases it): otherwise the caller's tick can wait a
                    # whole switch interval (5 ms) for the interpreter.
                    budget_end = time.perf_counter() + _SLICE_S
                    while queue and time.perf_counter() < budget_end:
                        for _ in range(16):
                            if not queue:
                                break
                            item = queue.popleft()
                            if type(item) is tuple:
                                self._taken += 1
                                topic, msg_type, payload, log_ns, pub_ns = item
                                if not in_caller:
                                    payload = serialize(payload)
                                writer.write_serialized(topic, payload, log_ns, pub_ns,
                                                        msg_type)
                                self._written += 1
                            else:
                                is_message = item.method == 'write_serialized'
                                self._taken += is_message
                                getattr(writer, item.method)(*item.args)
                                self._written += is_message
                    self._bytes = writer.bytes_written
                    self._flushed = writer.flushed
                    time.sleep(0)
                elif self._stopping:
                    break
                else:
                    time.sleep(0.002)
                now = time.monotonic()
                if now - last_flush >= self.flush_interval:
                    writer.flush()
                    self._bytes = writer.bytes_written
                    self._flushed = writer.flushed
                    last_flush = now
            writer.close()
            self._flushed = self._written
            self._bytes = os.path.getsize(self.path)
            self._state = IDLE
        except Exception as exc:  # noqa: B902 - disk full, I/O error, bad message: stop cleanly
            self._fail(exc)

    def _refuse(self, reason):
        self._last_error = reason
        self._state = ERROR

    def _fail(self, exc):
        self._last_error = f'recording to {self.path} failed: {_describe(exc)}'
        self._state = ERROR          # first: record() accepts nothing more
        writer = self._writer
        if writer is not None:
            # What is in complete chunks stays written; the rest of what was taken is lost.
            lost = self._taken - writer.flushed
            self._written = self._flushed = writer.flushed
            with self._drop_lock:
                self._dropped += lost
            writer.abandon()
        self._drain()

    def _drain(self):
        """Count what waits in the queue after an error as dropped, and empty it."""
        lost = 0
        while True:
            try:
                item = self._queue.popleft()
            except IndexError:
                break
            lost += type(item) is tuple or item.method == 'write_serialized'
        with self._drop_lock:
            self._dropped += lost

    # -- stopping
    def stop(self, timeout: float = 10.0) -> Dict[str, Any]:
        """Write what is queued, finalize the file (summary) and return stats()."""
        self._stopping = True
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)
        return self.stats()

    def close(self, timeout: float = 10.0) -> Dict[str, Any]:
        """Stop and finalize; idempotent and safe to call from a signal or atexit handler."""
        if self._closed:
            thread = self._thread
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout)
            return self.stats()
        self._closed = True
        return self.stop(timeout)

    def __enter__(self) -> 'Recorder':
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()

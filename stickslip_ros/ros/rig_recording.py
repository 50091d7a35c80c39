"""
The rig node's session recording: one recorder at a time, each tick recorded whole.

:class:`SessionRecording` starts and stops a :class:`stickslip_ros.sessions.recorder.Recorder`
with the node's channels (the QoS each endpoint offers, as rosbag2 keeps it), records a tick's
applied inputs and messages (the bytes DDS publishes), and reports its state for
/diagnostics.  Recording starts and stops between two ticks (``hold``), so that a tick is in
the file whole or not at all.  :class:`RecordingSink` is that recording as one of the node's
tick sinks (:mod:`stickslip_ros.ros.rig_sinks`), switched by the ``record`` parameter.
"""

import contextlib
import datetime
import time
from typing import AbstractSet, Callable, ContextManager, Optional


def default_record_path(now: Optional[datetime.datetime] = None) -> str:
    """Return sessions/<UTC timestamp>.mcap, relative to the working directory."""
    now = now or datetime.datetime.now(datetime.timezone.utc)
    return f'sessions/{now.strftime("%Y%m%dT%H%M%S.%fZ")}.mcap'


class SessionRecording:
    """
    The recorder of a node, when it records.

    ``hold()`` is a context manager holding the rig between ticks; ``log(level, text)`` takes
    the recording's log lines.
    """

    def __init__(self, hold: Callable[[], ContextManager], log: Callable[[str, str], None]):
        self._hold = hold
        self._log = log
        self.recorder = None
        self.path = ''
        self.last_error = ''    # why the last recording failed ('' after a good start)

    @property
    def active(self) -> bool:
        """Return whether a recorder is recording (or was, and has not been stopped)."""
        return self.recorder is not None

    def start(self, path: str, metadata: dict, channels, queue_size: int) -> bool:
        """
        Start recording to ``path``; False (the reason logged) if the recorder cannot.

        ``channels``: (topic name, message type, QoS profile) of every channel, declared first.
        """
        if self.recorder is not None:
            return True
        from stickslip_ros.sessions.recorder import Recorder   # mcap only when recording
        recorder = Recorder(path, metadata, queue_size=queue_size)
        if recorder.state == 'error':   # unwritable path: say so, keep running
            self.last_error = recorder.last_error or f'cannot record to {path}'
            self._log('error', self.last_error)
            return False
        for topic, msg_type, qos in channels:
            recorder.add_channel(topic, msg_type, qos)
        with self._hold():
            self.recorder, self.path, self.last_error = recorder, path, ''
        self._log('info', f'recording to {path}')
        return True

    def stop(self, between_ticks: bool = True) -> None:
        """
        Finalize the file (its summary) and say how it went.

        ``between_ticks=False``: without holding the rig (its tick thread is stuck, and
        waiting again for it would only delay the file).
        """
        with (self._hold() if between_ticks else contextlib.nullcontext()):
            recorder, self.recorder = self.recorder, None
        if recorder is None:
            return
        stats = recorder.close()
        if stats.get('state') == 'error':
            self.last_error = stats.get('last_error') or 'recording failed'
            self._log('error', f'{self.last_error}; recording stopped')
        else:
            self._log('info', f'recording finished: {self.path} ({stats.get("written")} '
                      f'messages, {stats.get("dropped")} dropped)')

    @property
    def failed(self) -> bool:
        """Return whether the recorder stopped on an error (a full disk) while recording."""
        return self.recorder is not None and self.recorder.state == 'error'

    def record_tick(self, applied, wire, log_ns: int, sim_ns: int, names, stamp_ns) -> None:
        """
        Record a tick: its applied inputs at the tau they took effect at, then its messages.

        ``applied``: (Source, tau) pairs; ``wire``: the tick's OutgoingMessage items;
        ``names(topic)`` gives a Topic's or an input topic's full name and type;
        ``stamp_ns(tau)`` a stamp.
        """
        recorder = self.recorder
        if recorder is None:
            return
        for source, tau in applied:
            name, msg_type = names(source.topic)
            recorder.record_serialized(name, msg_type, source.message, source.receipt_ns,
                                       stamp_ns(tau))
        for w in wire:
            name, msg_type = names(w.topic)
            recorder.record_serialized(name, msg_type, w.data, log_ns, sim_ns)

    def diagnostics(self) -> tuple:
        """
        Return (state, values) for /diagnostics: 'off', 'recording' or 'error'.

        Off after a failure (a full disk, a path that could not be created), the values keep
        its reason (``recorder_last_error``) until a recording starts again.
        """
        recorder = self.recorder
        if recorder is None:
            return 'off', ({'recorder_last_error': self.last_error} if self.last_error else {})
        stats = recorder.stats()
        state = stats.pop('state')
        return state, {f'recorder_{k}': ('' if v is None else v) for k, v in stats.items()}


class RecordingSink(SessionRecording):
    """
    The node's recording as a tick sink: what each tick hands it, started and stopped.

    ``value(name)`` reads a parameter; ``channels()`` lists (topic name, type, QoS) of every
    endpoint; ``metadata()`` the session's metadata; ``names(topic)`` a topic's full name and
    type; ``stamp_ns(tau)`` a stamp; ``unset()`` turns the ``record`` parameter false;
    ``flush()`` writes the queued log lines (what the recording said, before the caller
    goes on).
    """

    def __init__(self, hold, log, value: Callable, channels: Callable[[], list],
                 metadata: Callable[[], dict], names: Callable, stamp_ns: Callable,
                 unset: Callable[[], None], flush: Callable[[], None]):
        super().__init__(hold, log)
        self._value, self._channels, self._metadata = value, channels, metadata
        self._names, self._stamp_ns = names, stamp_ns
        self._unset, self._flush = unset, flush

    def read(self, result) -> Optional[AbstractSet]:
        """Return None (every topic) while recording, else none."""
        return None if self.active else frozenset()

    def tick(self, result, wire: list) -> None:
        """Record the tick's applied inputs and messages."""
        self.record_tick(result.applied, wire, time.time_ns(), self._stamp_ns(result.tau),
                         self._names, self._stamp_ns)

    def publish(self, wire: list, tau: float) -> None:
        """Record messages made between ticks."""
        self.record_tick((), wire, time.time_ns(), self._stamp_ns(tau), self._names,
                         self._stamp_ns)

    def close(self, between_ticks: bool = True) -> None:
        """Finalize the file (``between_ticks=False``: without waiting for a stuck tick)."""
        self.switch_off(between_ticks)

    def switch_on(self) -> None:
        """Start recording to ``record_path`` (or the default); ``record`` false if it fails."""
        path = self._value('record_path') or default_record_path()
        if not self.start(path, self._metadata(), self._channels(),
                          self._value('record_queue_size')):
            self._unset()
        self._flush()

    def switch_off(self, between_ticks: bool = True) -> None:
        """Stop recording and finalize the file; ``record`` reads false."""
        self.stop(between_ticks)
        self._flush()
        self._unset()

    def check(self) -> None:
        """Stop a recorder that failed while recording (disk full); ``record`` reads false."""
        if self.failed:
            self.switch_off()

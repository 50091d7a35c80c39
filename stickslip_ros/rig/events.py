"""
What the rig reports on ``~/events``, as dataclasses with one JSON form.

Two families share the form:

* motion events of the integrator (``stick``, ``slip_forward``, ``slip_backward``, ``touch``,
  ``inadmissible_stick``, ``drive_stop``, ``setpoint_reached``, ``disturbance``), the
  :class:`stickslip_ros.core.Event` of a switching point or an applied disturbance;
* node-level events of the rig controller: ``reset`` and ``model`` (the run restarts at
  tau = 0), ``timing`` (the tick grid changes), ``paused``, ``clock`` (/clock switched on or
  off), ``rejected`` (an input refused, with the reason), ``fault`` (the integrator failed;
  the rig paused), ``instrument`` (an instrument's settings or sensor fault changed) and
  ``drive_limits`` (the drive's velocity or acceleration limit changed).

Every event is a JSON object with ``kind``, ``tau``, ``t`` (seconds), ``stick_count`` (stick
phases since the start or last reset) and its own fields; :func:`event_from_dict` reads it back
into the same class.  One ``~/events`` message carries the events of one tick, one object per
line (:func:`events_text`; :func:`event_records`, :func:`event_lines` for a reader that shows
what it cannot decode): a burst of inputs costs one message a tick,
which a reader keeps up with.  Sessions and re-simulation use exactly this form.
"""

from dataclasses import dataclass, field, fields
import json
import math
from typing import ClassVar, Optional

from stickslip_ros.core import Event, from_info, MODE_NAMES


def json_safe(value):
    """Return ``value`` as plain JSON data; NaN and inf become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    try:
        return json_safe(float(value))
    except (TypeError, ValueError):
        return str(value)


_NODE_KINDS = {}
_ENCODER = json.JSONEncoder(allow_nan=False)


def _dumps(record: dict) -> str:
    try:
        # plain finite data (every event of a healthy run) needs no json_safe walk
        return _ENCODER.encode(record)
    except (TypeError, ValueError):
        return _ENCODER.encode(json_safe(record))


@dataclass(frozen=True, kw_only=True)
class RigEvent:
    """Base of the rig's events: at ``tau``, with the stick count at that moment."""

    tau: float
    stick_count: int = 0
    kind: ClassVar[str] = ''     # the JSON object's ``kind``

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        kind = cls.__dict__.get('kind')
        if isinstance(kind, str) and kind:
            _NODE_KINDS[kind] = cls

    def as_dict(self) -> dict:
        """Return the JSON object (without ``t``, which needs the time scale)."""
        return {'kind': self.kind, **{f.name: getattr(self, f.name) for f in fields(self)}}

    def to_json(self, seconds_per_tau: float, states: Optional[dict] = None) -> str:
        """
        Return the JSON text ``~/events`` carries; ``t`` = tau * seconds_per_tau.

        ``states`` (a dict kept by the caller) memoizes the text of the ``state`` objects
        seen: the impulses of one instant share one, and its floats cost most of the text.
        """
        record = self.as_dict()
        record['t'] = self.tau * seconds_per_tau
        state = record.get('state') if states is not None else None
        if not isinstance(state, dict):
            return _dumps(record)
        del record['state']
        seen = states.get(id(state))
        if seen is None or seen[0] is not state:
            seen = states[id(state)] = (state, _dumps(state))
        return _dumps(record)[:-1] + ', "state": ' + seen[1] + '}'


@dataclass(frozen=True, kw_only=True)
class MotionEvent(RigEvent):
    """A switching point or another happening of the motion (:class:`stickslip_ros.core.Event`)."""

    kind: str
    mode_before: str
    mode_after: str
    state: dict
    info: dict = field(default_factory=dict)
    input_topic: Optional[str] = None   # a disturbance applied from this input topic

    @classmethod
    def from_core(cls, event: Event, stick_count: int, input_topic: Optional[str] = None,
                  state: Optional[dict] = None) -> 'MotionEvent':
        """Wrap an integrator event (``state``: its snapshot's ``as_dict``, if at hand)."""
        return cls(tau=event.tau, stick_count=stick_count, kind=event.kind,
                   mode_before=MODE_NAMES[event.mode_before],
                   mode_after=MODE_NAMES[event.mode_after],
                   state=event.snapshot.as_dict() if state is None else state,
                   info=dict(event.info), input_topic=input_topic)

    def as_dict(self) -> dict:
        """Return the JSON object: the integrator event's fields and its info, flat."""
        record = {'tau': self.tau, 'kind': self.kind, 'mode_before': self.mode_before,
                  'mode_after': self.mode_after, 'state': self.state,
                  'stick_count': self.stick_count, **self.info}
        if self.input_topic is not None:
            record['input_topic'] = self.input_topic
        return record

    def disturbance(self):
        """Return the disturbance a ``disturbance`` event records (ValueError if none)."""
        if self.kind != 'disturbance':
            raise ValueError(f'a {self.kind} event records no disturbance')
        return from_info(self.info)


@dataclass(frozen=True, kw_only=True)
class ResetEvent(RigEvent):
    """
    ``~/reset``: the run restarts at tau = 0 in the trivial solution, eqs. (11)-(13).

    ``perturbation`` is the seeded kick the new run starts with (``Perturbation.as_dict``, or
    None); ``setpoint`` the drive setpoint it heads for; ``state`` the state it starts from.
    """

    kind: ClassVar[str] = 'reset'
    tau_before: float
    mode_before: str
    mode_after: str
    perturbation: Optional[dict]
    setpoint: float
    state: dict


@dataclass(frozen=True, kw_only=True)
class ModelEvent(RigEvent):
    """The model changed (two-mass / one-mass, Fig. 12): the run restarts at tau = 0."""

    kind: ClassVar[str] = 'model'
    tau_before: float
    parameters: dict
    perturbation: Optional[dict]
    state: dict


@dataclass(frozen=True, kw_only=True)
class TimingEvent(RigEvent):
    """The tick grid starts again at ``tau`` with a new step ``dtau``."""

    kind: ClassVar[str] = 'timing'
    tick_rate: float
    real_time_factor: float
    dtau: float


@dataclass(frozen=True, kw_only=True)
class PauseEvent(RigEvent):
    """The rig paused (tau held, the state still published) or resumed."""

    kind: ClassVar[str] = 'paused'
    paused: bool


@dataclass(frozen=True, kw_only=True)
class RejectedEvent(RigEvent):
    """An input was refused: nothing changed.  ``input`` names it (the input's kind)."""

    kind: ClassVar[str] = 'rejected'
    input: str   # noqa: A003 - the JSON key
    reason: str
    input_topic: Optional[str] = None   # the input topic of a refused message


@dataclass(frozen=True, kw_only=True)
class ClockEvent(RigEvent):
    """From ``tau`` on, each tick's messages include /clock (or no longer do)."""

    kind: ClassVar[str] = 'clock'
    publish_clock: bool


@dataclass(frozen=True, kw_only=True)
class FaultEvent(RigEvent):
    """The integrator could not go on (``reason``); the rig paused until ``~/reset``."""

    kind: ClassVar[str] = 'fault'
    reason: str


@dataclass(frozen=True, kw_only=True)
class InstrumentEvent(RigEvent):
    """
    From ``tau`` on, the instrument of ``quantity`` measures with ``spec`` (every setting).

    ``changed``: the settings this change set.  Sensor faults (stuck, dropout, offset, drift)
    are settings of the instrument too.
    """

    kind: ClassVar[str] = 'instrument'
    quantity: str
    changed: dict
    spec: dict


@dataclass(frozen=True, kw_only=True)
class DriveLimitsEvent(RigEvent):
    """From ``tau`` on, the drive's limits are these (dimensionless; 0: none)."""

    kind: ClassVar[str] = 'drive_limits'
    velocity_limit: float
    acceleration_limit: float


def event_from_dict(record: dict) -> RigEvent:
    """
    Read an event's JSON object back into its class.

    Raises ValueError when required fields are missing or of the wrong kind.
    """
    kind = record.get('kind')
    if not isinstance(kind, str):
        raise ValueError(f'event without a kind: {record!r}')
    cls = _NODE_KINDS.get(kind)
    try:
        if cls is None:
            core = {'tau', 'kind', 'mode_before', 'mode_after', 'state', 'stick_count', 't',
                    'input_topic'}
            return MotionEvent(tau=float(record['tau']), stick_count=record.get('stick_count', 0),
                               kind=kind, mode_before=record['mode_before'],
                               mode_after=record['mode_after'], state=record.get('state') or {},
                               info={k: v for k, v in record.items() if k not in core},
                               input_topic=record.get('input_topic'))
        names = {f.name for f in fields(cls)}
        values = {k: v for k, v in record.items() if k in names}
        values['tau'] = float(values['tau'])
        return cls(**values)
    except (KeyError, TypeError) as exc:
        raise ValueError(f'{kind} event without its fields ({exc}): {record!r}') from None


def _record(text: str) -> dict:
    """Return the JSON object of one event's text; ValueError if it is not one."""
    try:
        record = json.loads(text)
    except ValueError as exc:
        raise ValueError(f'event is not JSON: {exc}') from None
    if not isinstance(record, dict):
        raise ValueError(f'event is not a JSON object: {text[:80]!r}')
    return record


def events_text(events, seconds_per_tau: float) -> str:
    """Return the ``~/events`` text of a tick's events: one JSON object per line."""
    states = {}
    return '\n'.join(e.to_json(seconds_per_tau, states) for e in events)


def event_records(text: str) -> list:
    """
    Return the JSON objects of one ``~/events`` message, one per line, in order.

    ValueError if a line is not a JSON object.
    """
    return [_record(line) for line in text.splitlines()]


def event_lines(text: str) -> list:
    """Return (line, its JSON object or None if it is not one) for each line of ``text``."""
    out = []
    for line in text.splitlines():
        try:
            record = _record(line)
        except ValueError:
            record = None
        out.append((line, record))
    return out

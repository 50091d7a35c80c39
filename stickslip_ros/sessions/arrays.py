"""
A session as numpy arrays per topic: the offline view for analysis and the studies.

load_session() reads every message (raw CDR, decoded once per topic) into a TopicData of
int64 times and flattened fields; std_msgs/Float64 topics are decoded all at once by numpy.
"""

import dataclasses
import operator
from typing import Any, Dict, Iterable, Optional, Union

import numpy as np
from stickslip_ros.sessions.cdr import decoder_for, float64_values
from stickslip_ros.sessions.format import NS, one_line, SESSION_RECORD, SessionError
from stickslip_ros.sessions.reader import SessionReader


class TopicData:
    """
    One topic of a loaded session: times and flattened fields as numpy arrays.

    ``log_time`` (wall, ns, int64), ``publish_time`` (simulation, ns, int64) and ``fields``:
    dotted field paths as ``ros2 topic echo --field`` names them ('data', 'wrench.force.x');
    a std_msgs/Header becomes 'stamp' (int64 ns) and 'frame_id' (list); Time and Duration
    values int64 ns; numbers float64 / int64 / bool arrays; strings lists; JointState also
    gives 'position.<joint>' etc. per joint (NaN where a message lacks the joint).
    """

    def __init__(self, topic, schema_name, log_time, publish_time, fields):
        self.topic = topic
        self.schema_name = schema_name
        self.log_time = log_time
        self.publish_time = publish_time
        self.fields = fields

    def __len__(self):
        return len(self.log_time)

    def __getitem__(self, key):
        return self.fields[key]

    def __contains__(self, key):
        return key in self.fields

    def keys(self):
        """Field names."""
        return self.fields.keys()

    def __repr__(self):
        return (f'TopicData({self.topic!r}, {self.schema_name!r}, {len(self)} messages, '
                f'fields={sorted(self.fields)})')


@dataclasses.dataclass(repr=False, eq=False)
class Session:
    """A loaded session: ``topics`` (name -> TopicData), ``metadata``, ``parameters``."""

    path: str
    metadata: Dict[str, Dict[str, str]]
    parameters: Optional[Dict[str, Any]]
    topics: Dict[str, TopicData]
    finalized: bool
    warning: Optional[str]       # what recover=True left out; None for an intact file

    @property
    def session(self):
        """Return the ``stickslip_ros/session`` record."""
        return self.metadata.get(SESSION_RECORD, {})

    def __getitem__(self, topic):
        return self.topics[topic]

    def __contains__(self, topic):
        return topic in self.topics

    def __repr__(self):
        return f'Session({self.path!r}, topics={sorted(self.topics)})'


def _is_time(value):
    name = type(value).__name__
    return name in ('Time', 'Duration') and hasattr(value, 'sec') and hasattr(value, 'nanosec')


def _is_message(value):
    # rclpy message classes, or mcap_ros2's dynamic ones (SimpleNamespace with __slots__)
    return hasattr(value, 'get_fields_and_field_types') or (
        hasattr(type(value), '_full_text') and hasattr(type(value), '__slots__'))


def _slots(msg):
    if hasattr(msg, 'get_fields_and_field_types'):
        return list(msg.get_fields_and_field_types())
    return list(type(msg).__slots__)


def _plan(msg, key_prefix='', path_prefix=''):
    """List the leaves of a message type once: (key, 'time' or 'value', attribute path)."""
    leaves = []
    for name in _slots(msg):
        value = getattr(msg, name)
        key, path = key_prefix + name, path_prefix + name
        if _is_time(value):
            leaves.append((key, 'time', path))
        elif type(value).__name__ == 'Header' and hasattr(value, 'frame_id'):
            leaves.append((key_prefix + 'stamp', 'time', path + '.stamp'))
            leaves.append((key_prefix + 'frame_id', 'value', path + '.frame_id'))
        elif _is_message(value):
            leaves.extend(_plan(value, key + '.', path + '.'))
        else:
            leaves.append((key, 'value', path))
    return leaves


def _column(values):
    first = values[0]
    if isinstance(first, bool):
        return np.array(values, dtype=bool)
    if isinstance(first, int):
        return np.array(values, dtype=np.int64)
    if isinstance(first, float):
        return np.array(values, dtype=np.float64)
    if isinstance(first, np.ndarray) and all(v.shape == first.shape for v in values):
        return np.stack(values)
    if hasattr(first, 'tolist'):             # array.array (rclpy sequences), numpy arrays
        return [v.tolist() for v in values]
    if isinstance(first, (list, tuple)):
        return [list(v) for v in values]
    return list(values)


def _flatten(schema_name, messages):
    fields = {}
    if not messages:
        return fields
    for key, kind, path in _plan(messages[0]):
        values = list(map(operator.attrgetter(path), messages))
        if kind == 'time':
            fields[key] = (np.array([v.sec for v in values], dtype=np.int64) * NS
                           + np.array([v.nanosec for v in values], dtype=np.int64))
        else:
            fields[key] = _column(values)
    if schema_name == 'sensor_msgs/msg/JointState':
        _per_joint(messages, fields)
    return fields


def _per_joint(messages, fields):
    joints = []
    for msg in messages:
        for name in msg.name:
            if name not in joints:
                joints.append(name)
    n, k = len(messages), len(joints)
    same_names = all(list(msg.name) == joints for msg in messages)
    for quantity in ('position', 'velocity', 'effort'):
        arrays = [getattr(msg, quantity) for msg in messages]
        if same_names and all(len(a) == k for a in arrays) and hasattr(arrays[0], 'tobytes'):
            # The usual case: one row per message, all of the same joints.
            table = np.frombuffer(b''.join(a.tobytes() for a in arrays),
                                  dtype=np.float64).reshape(n, k).copy()
        else:
            table = np.full((n, k), np.nan)
            for i, msg in enumerate(messages):
                for name, value in zip(msg.name, getattr(msg, quantity)):
                    table[i, joints.index(name)] = value
        fields[quantity] = table
        for j, name in enumerate(joints):
            fields[f'{quantity}.{name}'] = table[:, j]
    fields['name'] = joints


def load_session(path: Any, topics: Union[None, str, Iterable[str]] = None,
                 recover: bool = False) -> 'Session':
    """Load a session into numpy arrays per topic (see TopicData); metadata and parameters."""
    with SessionReader(path, recover=recover) as reader:
        raw = {}
        for m in reader.messages(topics=topics, raw=True):
            entry = raw.get(m.topic)
            if entry is None:
                entry = raw[m.topic] = (m.schema_name, [], [], [])
            entry[1].append(m.log_time)
            entry[2].append(m.publish_time)
            entry[3].append(m.message)
        out = {}
        try:
            for topic, (schema_name, log_times, publish_times, datas) in raw.items():
                fields = None
                if schema_name == 'std_msgs/msg/Float64':
                    values = float64_values(datas)
                    fields = None if values is None else {'data': values}
                if fields is None:
                    decode = decoder_for(reader.schema(topic))
                    fields = _flatten(schema_name, [decode(d) for d in datas])
                out[topic] = TopicData(topic, schema_name, np.array(log_times, dtype=np.int64),
                                       np.array(publish_times, dtype=np.int64), fields)
        except SessionError:
            raise
        except Exception as exc:  # noqa: B902 - undecodable CDR is a corrupt file
            raise SessionError(f'{reader.path}: corrupt message data: {one_line(exc)}') from None
        for channel in reader.channels:            # topics with a channel but no messages
            if channel.topic not in out and (topics is None or channel.topic in topics):
                empty = np.zeros(0, dtype=np.int64)
                out[channel.topic] = TopicData(channel.topic, channel.schema_name, empty,
                                               empty.copy(), {})
        return Session(reader.path, reader.metadata, reader.parameters, out,
                       reader.finalized, reader.warning)


__all__ = ['load_session', 'Session', 'TopicData']

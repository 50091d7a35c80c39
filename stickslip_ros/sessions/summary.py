"""
The text summary of a session file (``stickslip info``): what ``ros2 bag info`` shows, and more.

Topics, types and counts, duration (wall) and simulated span, law and parameters, and the
file's integrity: finalized or not, chunks checked, and with ``recover`` what was left out,
on lines of its own (no Python warning).
"""

import datetime
from typing import Any

from stickslip_ros.sessions.format import NS
from stickslip_ros.sessions.reader import SessionReader


def info(path: Any, recover: bool = False) -> str:
    """
    Return a text summary: topics, types, counts, duration, law, parameters, integrity.

    With ``recover``, what was left out is part of the text: a 'recovered' line and a
    'skipped chunk' line per damaged chunk (no SessionWarning is issued).
    """
    with SessionReader(path, recover=recover, warn=False) as reader:
        chunks = reader.verify()
        state = 'finalized' if reader.finalized else 'NOT FINALIZED'
        checked = f'{chunks} chunks, CRCs ok'
        if reader.skipped:
            checked = f'{chunks} intact chunks, CRCs ok; {len(reader.skipped)} damaged skipped'
        lines = [_row('file', reader.path), _row('size', f'{reader.size} bytes'),
                 _row('state', f'{state} (profile {reader.profile}, {checked})')]
        if reader.note:
            lines.append(_row('recovered', reader.note))
        lines.extend(_row('skipped chunk', s.describe()) for s in reader.skipped)
        session = reader.session
        first, last = reader.log_time_range
        if first is not None:
            start = datetime.datetime.fromtimestamp(first / NS, datetime.timezone.utc)
            lines.append(_row('first message', f'{start.isoformat()} (log_time, wall clock)'))
        lines.append(_row('duration', f'{reader.duration_ns / NS:.3f} s (log_time, wall clock)'))
        sim = _publish_time_span(reader)
        if sim is not None:
            lines.append(_row('simulation', f'{sim[0] / NS:.6f} .. {sim[1] / NS:.6f} s '
                                            '(publish_time)'))
        lines.append(_row('messages', reader.message_count))
        for key in ('package_version', 'start_time', 'law', 'rho', 'D_star'):
            if key in session:
                lines.append(_row(key, session[key]))
        others = {k: v for k, v in session.items()
                  if k not in ('package_version', 'start_time', 'law', 'rho', 'D_star',
                               'format_version')}
        for key in sorted(others):
            lines.append(_row(key, others[key]))
        channels = reader.channels
        lines.append(_row('topics', len(channels)))
        width = max([len(c.topic) for c in channels] + [5])
        for c in channels:
            lines.append(f'  {c.topic:<{width}}  {c.count:>9}  {c.schema_name}')
        parameters = reader.parameters
        if parameters:
            lines.append('parameters:')
            for name in sorted(parameters):
                lines.append(f'  {name} = {parameters[name]!r}')
        return '\n'.join(lines)


def _row(key, value):
    return f'{key + ":":<17}{value}'


def _publish_time_span(reader):
    if not reader.message_count:
        return None
    first = last = None
    for m in reader.messages(raw=True):
        first = m.publish_time if first is None else min(first, m.publish_time)
        last = m.publish_time if last is None else max(last, m.publish_time)
    return first, last


__all__ = ['info']

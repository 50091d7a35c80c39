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
        rows = [('file', reader.path), ('size', f'{reader.size} bytes'),
                ('state', f'{state} (profile {reader.profile}, {checked})')]
        if reader.note:
            rows.append(('recovered', reader.note))
        rows.extend(('skipped chunk', s.describe()) for s in reader.skipped)
        session = reader.session
        # a batch session has no wall clock: its log_time is the write's start + sim time
        clock = ('log_time: write start + simulation time' if 'source' in session
                 and session['source'].startswith('batch') else 'log_time, wall clock')
        first, last = reader.log_time_range
        if first is not None:
            start = datetime.datetime.fromtimestamp(first / NS, datetime.timezone.utc)
            rows.append(('first message', f'{start.isoformat()} ({clock})'))
        rows.append(('duration', f'{reader.duration_ns / NS:.3f} s ({clock})'))
        sim = _publish_time_span(reader)
        if sim is not None:
            rows.append(('simulation', f'{sim[0] / NS:.6f} .. {sim[1] / NS:.6f} s '
                                       '(publish_time)'))
        rows.append(('messages', reader.message_count))
        for key in ('package_version', 'start_time', 'law', 'rho', 'D_star'):
            if key in session:
                rows.append((key, session[key]))
        others = {k: v for k, v in session.items()
                  if k not in ('package_version', 'start_time', 'law', 'rho', 'D_star',
                               'format_version')}
        rows.extend((key, others[key]) for key in sorted(others))
        channels = reader.channels
        rows.append(('topics', len(channels)))
        # a key too long for the column is followed by one space
        lines = [f'{key + ":":<17}{value}' if len(key) < 16 else f'{key}: {value}'
                 for key, value in rows]
        width = max([len(c.topic) for c in channels] + [5])
        for c in channels:
            lines.append(f'  {c.topic:<{width}}  {c.count:>9}  {c.schema_name}')
        parameters = reader.parameters
        if parameters:
            lines.append('parameters:')
            for name in sorted(parameters):
                lines.append(f'  {name} = {parameters[name]!r}')
        return '\n'.join(lines)


def _publish_time_span(reader):
    if not reader.message_count:
        return None
    first = last = None
    for m in reader.messages(raw=True):
        first = m.publish_time if first is None else min(first, m.publish_time)
        last = m.publish_time if last is None else max(last, m.publish_time)
    return first, last


__all__ = ['info']

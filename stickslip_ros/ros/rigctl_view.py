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
What ``rigctl`` shows: one line per rig event, and the ``watch`` view of a :class:`WatchState`.

No ROS in here: ``rigctl`` feeds the state with plain values from the rig's topics, and the
view is a pure function of the state and the time of the frame, so it is tested without a
terminal or a ROS graph.
"""

import collections
from dataclasses import dataclass, field
import json
import math
from typing import Optional

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text

# Fields every event carries; format_event shows the others as name=value.
EVENT_FIELDS = ('tau', 't', 'kind', 'mode_before', 'mode_after', 'stick_count')
# Long fields left to `rigctl events --json`: the dimensionless state and a model's parameters.
EVENT_HIDDEN = ('state', 'parameters')
EVENTS_SHOWN = 8
STALE_AFTER_S = 1.0    # no state for this long: the view says so
PHASE_STYLES = {'stick': 'bold red', 'slip_forward': 'green', 'slip_backward': 'yellow'}
# An instrument's settings (stickslip_ros.rig.instruments) and their values when off.
INSTRUMENT_OFF = {'noise': 0.0, 'bias': 0.0, 'drift': 0.0, 'resolution': 0.0,
                  'sample_rate': 0.0, 'bandwidth': 0.0, 'latency': 0, 'fault': 'none',
                  'fault_value': 0.0}
INSTRUMENT_UNITS = {'sample_rate': ' Hz', 'bandwidth': ' Hz', 'latency': ' ticks'}


def instruments_text(specs: dict) -> str:
    """Return the instruments that are on, e.g. 'x1 noise=0.01; contact_force bandwidth=20 Hz'."""
    parts = []
    for quantity, spec in specs.items():
        on = [f'{k}={format_number(v)}{INSTRUMENT_UNITS.get(k, "")}' for k, v in spec.items()
              if k not in ('fault', 'fault_value') and v != INSTRUMENT_OFF.get(k)]
        if on:
            parts.append(f'{quantity} ' + ' '.join(on))
    return '; '.join(parts) or 'all off (exact)'


def faults_text(specs: dict) -> str:
    """Return the sensor faults that are on, e.g. 'x2 stuck; contact_force offset 0.5'."""
    parts = []
    for quantity, spec in specs.items():
        fault = spec.get('fault', 'none')
        if fault != 'none':
            value = spec.get('fault_value', 0.0)
            parts.append(f'{quantity} {fault}' + (
                f' {format_number(value)}{"/s" if fault == "drift" else ""}'
                if fault in ('offset', 'drift') else ''))
    return '; '.join(parts) or 'none'


def limits_text(velocity_limit, acceleration_limit) -> str:
    """Return the drive's limits (dimensionless; 0: none)."""
    if velocity_limit is None:
        return '-'
    return ', '.join(f'{name} {format_number(v) if v else "none"}' for name, v in (
        ('velocity', velocity_limit), ('acceleration', acceleration_limit))) + ' (dimensionless)'


def format_number(value) -> str:
    """Return a number with 6 significant digits; None as JSON's null (the rig's NaN too)."""
    if value is None:
        return 'null'
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return f'{value:.6g}'


def _format_field(value) -> str:
    if isinstance(value, (dict, list)):
        return json.dumps(value, separators=(',', ':'))
    return format_number(value)


def format_event(event: dict) -> str:
    """
    Return one line for a rig event (a decoded ``~/events`` message).

    Simulation time t [s] and tau first, then the kind, the phase change and the stick count;
    the event's other fields follow as name=value (dimensionless, as the rig reports them).
    """
    parts = [f't={format_number(event.get("t"))} s', f'tau={format_number(event.get("tau"))}',
             str(event.get('kind', '?'))]
    before, after = event.get('mode_before'), event.get('mode_after')
    if before is not None and after is not None and before != after:
        parts.append(f'{before} -> {after}')
    parts += [f'{name}={_format_field(value)}' for name, value in event.items()
              if name not in EVENT_FIELDS and name not in EVENT_HIDDEN]
    if 'stick_count' in event:
        parts.append(f'sticks={event["stick_count"]}')
    return '  '.join(parts)


@dataclass
class WatchState:
    """
    What ``watch`` knows of the rig, updated from its topics by ``rigctl``.

    ``omega0`` [rad/s] turns the simulation time of the stamps into tau = omega0 t;
    ``units`` names the published values' units (position, velocity, force), '' for none.
    """

    rig: str
    system: str
    units: tuple
    omega0: float
    t: Optional[float] = None              # simulation time of the latest state [s]
    phase: str = ''
    xi2_dot: Optional[float] = None        # velocity of mass m, in the rig's units
    contact_force: Optional[float] = None
    drive_velocity: Optional[float] = None
    stick_count: Optional[int] = None
    diagnostics: dict = field(default_factory=dict)   # the rig's latest /diagnostics values
    status: str = ''                                  # its level and message
    events: collections.deque = field(
        default_factory=lambda: collections.deque(maxlen=EVENTS_SHOWN))
    received: Optional[float] = None       # monotonic time of the latest state
    instruments: dict = field(default_factory=dict)   # quantity -> {setting: value}
    velocity_limit: Optional[float] = None
    acceleration_limit: Optional[float] = None

    def on_state(self, t: float, xi2_dot: float, contact_force: float, now: float):
        """Take a ``~/joint_states`` sample: stamp t [s], mass m's velocity and the force."""
        self.t, self.xi2_dot, self.contact_force, self.received = t, xi2_dot, contact_force, now

    def on_event(self, event: dict):
        """Take a decoded ``~/events`` message."""
        self.events.append(event)
        if 'stick_count' in event:
            self.stick_count = event['stick_count']
        if event.get('kind') == 'instrument' and isinstance(event.get('spec'), dict):
            self.instruments[event.get('quantity')] = dict(event['spec'])
        if event.get('kind') == 'drive_limits':
            self.velocity_limit = event.get('velocity_limit')
            self.acceleration_limit = event.get('acceleration_limit')

    def on_parameters(self, values: dict):
        """Take the rig's instrument and limit parameters (name -> value), as read at start."""
        for name, value in values.items():
            parts = name.split('.')
            if len(parts) == 3 and parts[0] == 'instrument':
                self.instruments.setdefault(parts[1], dict(INSTRUMENT_OFF))[parts[2]] = value
        self.velocity_limit = values.get('drive_velocity_limit', self.velocity_limit)
        self.acceleration_limit = values.get('drive_acceleration_limit',
                                             self.acceleration_limit)

    def on_diagnostics(self, values: dict, status: str):
        """Take the rig's status of a ``/diagnostics`` message (key/values as strings)."""
        self.diagnostics, self.status = values, status
        if values.get('stick_count', '').isdigit():
            self.stick_count = int(values['stick_count'])

    @property
    def tau(self) -> Optional[float]:
        """Return the dimensionless time of the latest state, tau = omega0 t."""
        return None if self.t is None else self.t * self.omega0


def _value(value, unit='') -> str:
    if value is None:
        return '-'
    return format_number(value) + (f' {unit}' if unit else '')


def _percent(text) -> str:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return '-'
    return '-' if math.isnan(value) else f'{100.0 * value:.2f} %'


def _ticks(d: dict) -> str:
    if not d:
        return 'no /diagnostics yet'
    return (f'{_percent(d.get("ticks_on_time_fraction"))} on time, '
            f'{d.get("tick_rate_achieved", "-")} of {d.get("tick_rate_target", "-")} Hz, '
            f'p99 period {d.get("tick_period_p99_ms", "-")} ms')


def _rig_status(state: WatchState) -> str:
    d = state.diagnostics
    parts = [state.status]
    if 'recorder_state' in d:
        parts.append(f'recorder {d["recorder_state"]}')
    rejected = d.get('inputs_rejected', '0')
    if rejected != '0':
        parts.append(f'{rejected} input{"" if rejected == "1" else "s"} rejected')
    return ', '.join(p for p in parts if p) or '-'


def rows(state: WatchState, now: float) -> list:
    """Return the view's (label, text) rows for the state at monotonic time ``now``."""
    _, velocity, force = state.units
    if state.received is None:
        age = f'no state from {state.rig} yet'
    elif now - state.received > STALE_AFTER_S:
        age = f'no state from {state.rig} for {now - state.received:.1f} s'
    else:
        age = ''
    time_text = '-' if state.t is None else f'tau = {state.tau:.3f}   t = {state.t:.4f} s'
    return [
        ('time', time_text + (f'   ({age})' if age else '')),
        ('phase', state.phase or '-'),
        ('xi2_dot', _value(state.xi2_dot, velocity)),
        ('contact_force', _value(state.contact_force, force)),
        ('drive_velocity', _value(state.drive_velocity, velocity)),
        ('sticks', '-' if state.stick_count is None else str(state.stick_count)),
        ('ticks', _ticks(state.diagnostics)),
        ('real time', state.diagnostics.get('real_time_factor_achieved', '-')
         + (' x wall time' if 'real_time_factor_achieved' in state.diagnostics else '')),
        ('instruments', instruments_text(state.instruments)),
        ('faults', faults_text(state.instruments)),
        ('drive limits', limits_text(state.velocity_limit, state.acceleration_limit)),
        ('rig', _rig_status(state)),
    ]


def units_text(state: WatchState) -> str:
    """Return how the view's values are given: the rig's ``units`` and their names."""
    if state.system == 'dimensionless':
        return "units: dimensionless (xi' in X0 omega0, F in R_S)"
    return f'units: {state.system} ({", ".join(state.units)})'


def render(state: WatchState, now: float) -> RenderableType:
    """Return the ``watch`` view of the state at monotonic time ``now`` (a rich renderable)."""
    table = Table(title=f'rig {state.rig}   {units_text(state)}', title_justify='left',
                  show_header=False, box=None, pad_edge=False)
    labels = rows(state, now)
    # The labels keep their width on a narrow terminal; long values end in an ellipsis.
    table.add_column(style='bold', no_wrap=True, min_width=max(len(r[0]) for r in labels))
    table.add_column(no_wrap=True, overflow='ellipsis')
    for label, text in labels:
        style = PHASE_STYLES.get(text, '') if label == 'phase' else ''
        table.add_row(label, Text(text, style=style))
    events = Text('\n'.join(format_event(e) for e in state.events) or '(none yet)',
                  no_wrap=True, overflow='ellipsis')
    return Group(table, Text(''), Text('last events', style='bold'), events,
                 Text('Ctrl-C ends', style='dim'))

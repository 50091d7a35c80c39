"""
What ``stickslip identify`` reads and writes: sessions and CSVs in, report, YAML, figure out.

* ``read_session``: a session MCAP the rig recorded (``stickslip_ros.sessions``): the
  topics /rig/xi2, /rig/xi2_dot, /rig/contact_force, /rig/drive_velocity (whichever are
  there; ``use`` picks fewer) at their publish times, in the units and scales the session's
  metadata declares (``--m``, ``--k``, ``--R-S`` override the scales), and the disturbances
  its /rig/events say (``recorded_disturbances``);
* ``read_csv``: a CSV with a header naming its columns (time or t, and any of x2, x2_dot,
  contact_force, drive_velocity); every column's unit is declared (``parse_units``);
* ``report``: the estimates with their intervals and methods, the residuals, what is
  undetermined and why; ``write_yaml``: the fitted parameters as a ``config/rig.yaml``-style
  file the rig node starts from; ``plot``: measured against fitted.
"""

import math
import os
from typing import Dict, Optional, Sequence

import numpy as np

from stickslip_ros.studies.identify import (dimensionless, Identification, IdentifyError,
                                            Measurement, SIGNALS)

EVENTS = '/rig/events'
# disturbances of section 6 on the masses' state: the fit applies them where the events say;
# a change of the drive's setpoint or of the parameters changes the model the fit assumes
APPLIED = ('stop', 'impulse', 'displacement')
TOPICS = {'x2': '/rig/xi2', 'x2_dot': '/rig/xi2_dot', 'contact_force': '/rig/contact_force',
          'drive_velocity': '/rig/drive_velocity'}
# SI factor of each unit a CSV column may declare, by kind
UNITS = {
    'time': {'s': 1.0, 'ms': 1e-3, 'us': 1e-6, 'tau': None},
    'length': {'m': 1.0, 'mm': 1e-3, 'um': 1e-6, 'X0': None},
    'velocity': {'m/s': 1.0, 'mm/s': 1e-3, 'um/s': 1e-6, 'X0w0': None},
    'force': {'N': 1.0, 'mN': 1e-3, 'kN': 1e3, 'R_S': None},
}
KINDS = {'time': 'time', 'x2': 'length', 'x2_dot': 'velocity', 'contact_force': 'force',
         'drive_velocity': 'velocity'}
ALIASES = {'t': 'time', 'force': 'contact_force', 'xi2': 'x2', 'xi2_dot': 'x2_dot',
           'eta_dot': 'drive_velocity'}
YAML_ORDER = ('m', 'k', 'R_S', 'model', 'mu', 'sigma', 'D', 'v', 'a', 'u', 'alpha', 'setpoint',
              'law', 'rho', 'D_star', 'direction', 'units')


def parse_units(text: str) -> Dict[str, str]:
    """'time=s,x2=mm,...' into {column: unit}; IdentifyError for an unknown unit."""
    out = {}
    for item in (text or '').split(','):
        if not item.strip():
            continue
        name, _, unit = item.partition('=')
        name = ALIASES.get(name.strip(), name.strip())
        unit = unit.strip()
        if name not in KINDS:
            raise IdentifyError(f'--units: unknown column {name!r} (time, {", ".join(SIGNALS)})')
        if unit not in UNITS[KINDS[name]]:
            raise IdentifyError(f'--units: {name} in {unit!r}? (one of '
                                f'{", ".join(UNITS[KINDS[name]])})')
        out[name] = unit
    return out


def read_csv(path: str, units: Dict[str, str], scales: Optional[dict],
             use: Sequence[str] = SIGNALS) -> Measurement:
    """Read a CSV of time and signals; every column present needs its unit in ``units``."""
    with open(path, encoding='utf-8') as f:
        header = [ALIASES.get(h.strip(), h.strip()) for h in f.readline().split(',')]
        data = np.loadtxt(f, delimiter=',', ndmin=2) if header else None
    if 'time' not in header:
        raise IdentifyError(f'{path}: no time column (a header with time or t)')
    columns = {name: data[:, i] for i, name in enumerate(header) if name in KINDS}
    missing = [name for name in columns if name not in units]
    if missing:
        raise IdentifyError(f'units missing for {", ".join(missing)} (--units '
                            f'{",".join(m + "=..." for m in missing)})')
    dimensionless_units = {name: UNITS[KINDS[name]][units[name]] is None for name in columns}
    if len(set(dimensionless_units.values())) > 1:
        raise IdentifyError('--units: mix of SI and dimensionless columns')
    is_si = not next(iter(dimensionless_units.values()))
    values = {}
    for name in SIGNALS:
        if name in columns and name in use:
            factor = UNITS[KINDS[name]][units[name]]
            values[name] = columns[name] * (factor if is_si else 1.0)
        else:
            values[name] = None
    t = columns['time'] * (UNITS['time'][units['time']] if is_si else 1.0)
    return dimensionless(t, values, scales, 'si' if is_si else 'dimensionless', source=path)


def read_session(path: str, scales: Optional[dict] = None,
                 use: Sequence[str] = SIGNALS) -> Measurement:
    """Read a session MCAP's signals (module doc)."""
    from stickslip_ros.sessions import load_session, SessionReader
    with SessionReader(path) as reader:
        meta = reader.session
        recorded = reader.parameters or {}
        topics = set(reader.topics)
    units = meta.get('units', recorded.get('units', 'dimensionless'))
    given = {k: v for k, v in (scales or {}).items() if v is not None}
    scales = {k: float(given.get(k, recorded.get(k))) if given.get(k, recorded.get(k))
              is not None else None for k in ('m', 'k', 'R_S')}
    wanted = [TOPICS[name] for name in SIGNALS if name in use and TOPICS[name] in topics]
    if not wanted:
        raise IdentifyError(f'{path}: none of the topics {", ".join(TOPICS.values())}')
    session = load_session(path, topics=wanted)
    t = None
    values = {}
    for name in SIGNALS:
        topic = TOPICS[name]
        if topic not in wanted:
            values[name] = None
            continue
        data = session[topic]
        stamps = np.asarray(data.publish_time, dtype=float) * 1e-9
        if t is None:
            t = stamps
        elif stamps.size != t.size or np.any(stamps != t):
            raise IdentifyError(f'{path}: {topic} is not sampled at the times of the others')
        values[name] = np.asarray(data['data'], dtype=float)
    if units == 'dimensionless':
        # the stamps are the simulation time t = tau/omega0 in either units (the node's form)
        if scales['m'] is None or scales['k'] is None:
            raise IdentifyError(f'{path}: no scales m, k to convert its time stamps to tau '
                                '(--m, --k)')
        t = t * math.sqrt(scales['k'] / scales['m'])
    measurement = dimensionless(t, values, scales, units, source=path)
    if EVENTS in topics:
        events = load_session(path, topics=[EVENTS])[EVENTS]
        texts = events['data'] if len(events) else []     # a channel without messages
        measurement.disturbances = recorded_disturbances(
            path, texts, recorded, scales, units, float(measurement.tau[0]))
        if measurement.disturbances and measurement.unscaled:
            raise IdentifyError(f'{path}: its events record disturbances, in units of scales '
                                'it does not declare (--m, --k, --R-S)')
    return measurement


def recorded_disturbances(path: str, texts, recorded: dict, scales: dict, units: str,
                          tau0: float) -> list:
    """
    Return the disturbances of a session's ~/events texts, on the measurement's tau.

    An event's tau and values are the rig's (its scales ``recorded``); with other ``scales``
    given they are converted (in ``si`` units: a session's dimensionless values are the
    rig's).  A reset or a model change after the first sample (the run restarts at tau = 0)
    and a disturbance the fit cannot apply (``APPLIED``) refuse the session.
    """
    from stickslip_ros.core import from_info
    from stickslip_ros.rig.events import event_records
    rec = {k: recorded.get(k) for k in ('m', 'k', 'R_S')}
    time_factor = length = speed = 1.0
    if all(rec.get(k) is not None for k in ('m', 'k')) and all(
            scales.get(k) is not None for k in ('m', 'k')):
        time_factor = math.sqrt(scales['k'] / scales['m']) / math.sqrt(rec['k'] / rec['m'])
        if units == 'si' and rec.get('R_S') is not None and scales.get('R_S') is not None:
            length = (rec['R_S'] / rec['k']) / (scales['R_S'] / scales['k'])
            speed = length / time_factor
    out = []
    for text in texts:
        try:
            records = event_records(str(text))
        except ValueError as exc:
            raise IdentifyError(f'{path}: an event it records is not readable: {exc}') from None
        for record in records:
            kind, tau = record.get('kind'), record.get('tau')
            if kind in ('reset', 'model') and tau is not None and \
                    float(tau) * time_factor > tau0:
                raise IdentifyError(f'{path}: the run restarts at tau {float(tau):.6g} (a {kind} '
                                    'event): identify a session of one run')
            if kind != 'disturbance':
                continue
            info = {k: v for k, v in record.items() if k not in (
                'tau', 'kind', 'mode_before', 'mode_after', 'state', 'stick_count', 't',
                'input_topic')}
            if info.get('type') not in APPLIED:
                raise IdentifyError(f'{path}: a {info.get("type")} disturbance at tau '
                                    f'{float(tau):.6g} changes the model the fit assumes '
                                    f'(it applies {", ".join(APPLIED)})')
            try:
                d = from_info(info, tau=float(tau) * time_factor)
            except ValueError as exc:
                raise IdentifyError(f'{path}: {exc}') from None
            out.append(_rescaled(d, length, speed))
    return out


def _rescaled(d, length: float, speed: float):
    """Return disturbance ``d`` with its lengths and velocities in the measurement's units."""
    import dataclasses
    if length == 1.0 and speed == 1.0:
        return d
    if d.kind == 'impulse':
        return dataclasses.replace(d, d_xi1_dot=d.d_xi1_dot * speed,
                                   d_xi2_dot=d.d_xi2_dot * speed)
    if d.kind == 'displacement':
        return dataclasses.replace(d, d_xi1=d.d_xi1 * length, d_xi2=d.d_xi2 * length)
    return d


def _number(x: float) -> str:
    return f'{x:.6g}' if math.isfinite(x) else 'nan'


def report(result: Identification) -> str:
    """Return the identification as text: estimates, intervals, residuals, limits."""
    lines = [f'identify {result.measurement.source if result.measurement else ""}'.rstrip(),
             f'stick phases: {result.sticks}; law: {result.law}']
    if result.drive:
        lines.append('drive (eq. 7, from the drive velocity): ' + ', '.join(
            f'{k} {_number(v)}' for k, v in result.drive.items()))
    lines.append('| parameter | estimate | 95 % interval | interval |')
    lines.append('|---|---|---|---|')
    for name in ('rho', 'D_star', 'mu', 'sigma', 'D', 'omega0', 'X0', 'R_S'):
        e = result.estimates.get(name)
        if e is not None:
            lines.append(f'| {name} | {_number(e.value)} | [{_number(e.low)}, '
                         f'{_number(e.high)}] | {e.method} |')
    for name, reason in result.undetermined.items():
        lines.append(f'| {name} | undetermined | | {reason} |')
    for d in (result.measurement.disturbances if result.measurement else ()):
        lines.append(_recorded(d))
    for d in result.disturbances:
        lines.append(_disturbance(d))
    if result.residual_rms:
        lines.append('residual rms (measured - fitted, dimensionless): ' + ', '.join(
            f'{k} {v:.3g}' for k, v in result.residual_rms.items()))
    if result.scales:
        lines.append('scales (estimated): ' + ', '.join(
            f'{k} {_number(v)}' for k, v in result.scales.items()))
    if result.evaluations:
        lines.append(f'model runs: {result.evaluations}')
    return '\n'.join(lines)


def _recorded(d) -> str:
    """Return a disturbance the session's events say (applied in the fit) as one line."""
    values = ', '.join(f'{k} {_number(v)}' for k, v in d.info().items())
    return (f'disturbance the events say (applied): {d.kind} at tau {_number(d.tau)}'
            + (f' ({values})' if values else ''))


def _disturbance(d: dict) -> str:
    """Return a disturbance found in the data as one line of the report."""
    t0, t1 = d['tau_interval']
    text = (f'disturbance no event says: {d["type"]} at tau {_number(d["tau"])} (between the '
            f'samples at {_number(t0)} and {_number(t1)})')
    if d['type'] == 'impulse':
        text += (f", d_xi2_dot {_number(d['d_xi2_dot'])} [{_number(d['low'])}, "
                 f"{_number(d['high'])}] (95 %, linearised)")
    return text


def yaml_parameters(result: Identification, scales: Optional[dict]) -> dict:
    """Return the rig node's parameters of the fitted model (``config/rig.yaml``'s names)."""
    p = result.params
    values = p.as_dict()
    scales = scales or {}
    values.update(m=float(scales.get('m') or 1.0), k=float(scales.get('k') or 1e4),
                  R_S=float(scales.get('R_S') or 10.0),
                  units='si' if scales.get('m') else 'dimensionless')
    return {name: values[name] for name in YAML_ORDER}


def write_yaml(result: Identification, path: str, scales: Optional[dict] = None) -> str:
    """Write the fitted parameters as ``rig: ros__parameters:`` YAML; return the path."""
    if result.params is None:
        raise IdentifyError('nothing to write: the dynamics are undetermined')
    values = yaml_parameters(result, scales)
    lines = [f'# Fitted by stickslip identify from {result.measurement.source}',
             '#   ros2 run stickslip_ros rig --ros-args --params-file ' + os.path.basename(path),
             ]
    for name in ('rho', 'D_star', 'mu', 'sigma', 'D'):
        e = result.estimates.get(name)
        if e is not None:
            lines.append(f'#   {name} {_number(e.value)}, 95 % interval [{_number(e.low)}, '
                         f'{_number(e.high)}]: {e.method}')
    lines += ['# ' + _recorded(d) for d in result.measurement.disturbances]
    lines += ['# ' + _disturbance(d) for d in result.disturbances]
    lines += ['rig:', '  ros__parameters:']
    for name, value in values.items():
        if isinstance(value, str):
            text = f"'{value}'"
        elif isinstance(value, bool):
            text = 'true' if value else 'false'
        else:
            text = repr(float(value))
        lines.append(f'    {name}: {text}')
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as f:
        f.write('\n'.join(lines) + '\n')
    return path


def plot(result: Identification, stem: str, formats=('png',), dpi: int = 150) -> list:
    """Measured against fitted: each compared signal and its residual, over tau."""
    from stickslip_ros.studies.plot_style import new_figure, save, style, SYMBOLS, UNITS as U
    m = result.measurement
    shown = [(name, key) for name, key in (('xi2_dot', 'x2_dot'), ('contact_force',
                                                                   'contact_force'),
                                           ('xi2', 'x2')) if m.has(key)]
    if result.fitted is None or not shown:
        return []
    with style():
        fig = new_figure(6.5, 1.6 * len(shown) + 0.4)
        axes = fig.subplots(len(shown), 1, sharex=True, squeeze=False)[:, 0]
        for ax, (name, key) in zip(axes, shown):
            measured = m.signals[key]
            fitted = getattr(result.fitted, name)
            ax.plot(m.tau, measured, color='0.6', lw=1.2, label='measured')
            ax.plot(m.tau, fitted, color='C3', lw=0.6, label='fitted')
            ax.plot(m.tau, measured - fitted, color='C0', lw=0.5, label='residual')
            ax.set_ylabel(f'{SYMBOLS[name]} [{U[name]}]')
        axes[0].legend(loc='upper right', ncol=3, frameon=False)
        axes[0].set_title(f'stickslip identify: law {result.law}, ' + ', '.join(
            f'{n} = {result.value(n):.4g}' for n in ('rho', 'D_star', 'mu', 'sigma', 'D')))
        axes[-1].set_xlabel('τ')
        return save(fig, stem, formats, dpi)

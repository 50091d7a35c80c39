"""
The rig node's instrument parameters: their table, their check, the controller's inputs.

One parameter per setting of each measured quantity's instrument
(:mod:`stickslip_ros.rig.instruments`), named ``instrument.<quantity>.<setting>``, e.g.
``instrument.contact_force.bandwidth``; in a params file they nest as
``instrument: {contact_force: {bandwidth: 200.0}}``.  Every one is off (0, ``none``) by
default; values are in the node's units, rates in Hz, latency in ticks.  ``instruments_seed``
(read-only) seeds every instrument's noise and drift.  A change is checked here (the
parameter's own range, then the instrument's rule) and, if accepted, queued for the next tick
as a :class:`stickslip_ros.rig.inputs.SetInstrument`, reported there as an ``instrument``
event.  Sensor faults are settings too: ``instrument.<quantity>.fault`` (``none``, ``stuck``,
``dropout``, ``offset``, ``drift``) with ``instrument.<quantity>.fault_value``.
"""

from dataclasses import fields, replace
from typing import Callable, Dict, List, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange

from stickslip_ros.rig.inputs import SetInstrument
from stickslip_ros.rig.instruments import (FAULTS, InstrumentSpec, MAX_LATENCY_TICKS,
                                           QUANTITIES)

PREFIX = 'instrument.'
SEED = 'instruments_seed'
BIG = 1e12   # the widest value a setting takes (the instrument refuses what makes no sense)


def _range(lo, hi):
    return {'floating_point_range': [FloatingPointRange(from_value=float(lo),
                                                        to_value=float(hi), step=0.0)]}


_SETTINGS = {
    'noise': (0.0, 'standard deviation of its Gaussian noise, per sample', _range(0.0, BIG)),
    'bias': (0.0, 'constant offset', _range(-BIG, BIG)),
    'drift': (0.0, 'random-walk drift: its standard deviation grows by this per sqrt(s)',
              _range(0.0, BIG)),
    'resolution': (0.0, 'quantization step (encoder resolution, ADC least bit); 0: none',
                   _range(0.0, BIG)),
    'sample_rate': (0.0, '[Hz] its own sample rate, held between samples; 0: every tick',
                    _range(0.0, 1e6)),
    'bandwidth': (0.0, '[Hz] first-order low-pass (a load cell); 0: none', _range(0.0, 1e6)),
    'latency': (0, '[ticks] transport delay', {'integer_range': [IntegerRange(
        from_value=0, to_value=MAX_LATENCY_TICKS, step=1)]}),
    'fault': ('none', 'sensor fault: none, stuck (its last value), dropout (no message), '
                      'offset (adds fault_value), drift (adds fault_value per second)',
              {'additional_constraints': 'one of: ' + ', '.join(FAULTS)}),
    'fault_value': (0.0, 'the offset, or the drift per second, of the fault', _range(-BIG, BIG)),
}
UNITS = {'x1': 'position', 'x2': 'position', 'x1_dot': 'velocity', 'x2_dot': 'velocity',
         'contact_force': 'force', 'drive_force': 'force'}

# name: (default, description, descriptor extras), as stickslip_ros.ros.rig_parameters' table
PARAMETERS = {SEED: (0, 'seed of every instrument noise and drift (the same seed, the same '
                        'measured values)',
                     {'integer_range': [IntegerRange(from_value=0, to_value=2**31 - 1, step=1)],
                      'read_only': True})}
for _quantity in QUANTITIES:
    for _setting, (_default, _description, _extras) in _SETTINGS.items():
        PARAMETERS[f'{PREFIX}{_quantity}.{_setting}'] = (
            _default, f'{_quantity} ({UNITS[_quantity]} units): {_description}', _extras)


def split(name: str):
    """Return (quantity, setting) of an instrument parameter's name, or None."""
    if not name.startswith(PREFIX):
        return None
    quantity, _, setting = name[len(PREFIX):].partition('.')
    return (quantity, setting) if quantity in QUANTITIES and setting in _SETTINGS else None


def changes(settings: dict) -> Dict[str, dict]:
    """Return the instrument settings of a request by quantity: {quantity: {setting: value}}."""
    out = {}
    for name, value in settings.items():
        parts = split(name)
        if parts is not None:
            out.setdefault(parts[0], {})[parts[1]] = value
    return out


def specs(value_of: Callable) -> Dict[str, InstrumentSpec]:
    """Return every instrument's settings from the parameters (``value_of(name)``)."""
    return {q: InstrumentSpec(**{f.name: value_of(f'{PREFIX}{q}.{f.name}')
                                 for f in fields(InstrumentSpec)})
            for q in QUANTITIES}


def reason(settings: dict, value_of: Callable) -> Optional[str]:
    """Return why a request's instrument settings cannot be used, or None."""
    for quantity, changed in changes(settings).items():
        spec = InstrumentSpec(**{f.name: value_of(f'{PREFIX}{quantity}.{f.name}')
                                 for f in fields(InstrumentSpec)})
        why = replace(spec, **changed).refusal()
        if why is not None:
            return f'instrument {quantity}: {why}'
    return None


def inputs(settings: dict) -> List[SetInstrument]:
    """Return the controller's inputs of a request's (accepted) instrument settings."""
    return [SetInstrument(q, changed) for q, changed in changes(settings).items()]


def active(specs_by_quantity: Dict[str, InstrumentSpec]) -> Dict[str, dict]:
    """Return the settings that are on, by quantity (what `rigctl watch` shows)."""
    default = InstrumentSpec()
    return {q: {f.name: getattr(s, f.name) for f in fields(s)
                if getattr(s, f.name) != getattr(default, f.name)}
            for q, s in specs_by_quantity.items() if not s.exact}

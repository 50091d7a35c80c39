"""
What a recorded event says was applied to the rig: the controller inputs a re-simulation feeds.

A session's ``~/events`` carry each input as it took effect (a disturbance with its exact
dimensionless values, a parameter or model change, a reset, a tick grid, a pause, a refusal);
inputs_of() turns one back into the RigController inputs that apply it again, and
instrument_specs() the recorded parameters into the instruments' settings.
"""

import dataclasses

from stickslip_ros.core import Parameters, Perturbation
from stickslip_ros.rig.events import (ClockEvent, DriveLimitsEvent, InstrumentEvent, ModelEvent,
                                      MotionEvent, PauseEvent, RejectedEvent, ResetEvent,
                                      TimingEvent)
from stickslip_ros.rig.inputs import (Disturb, Pause, Reject, Reset, SetDriveLimits,
                                      SetInstrument, SetParameters, SetPerturbation,
                                      SetPublishClock, SetTiming, Source)
from stickslip_ros.rig.instruments import InstrumentSpec, QUANTITIES
from stickslip_ros.sessions.format import SessionError


def recorded_number(value, name, path):
    """Return a recorded parameter as a float; SessionError (one line) if it is no number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SessionError(f'{path}: recorded parameter {name} is not a number: {value!r}')
    return float(value)


def inputs_of(event):
    """Return the controller inputs a recorded event says were applied, in order."""
    if isinstance(event, ResetEvent):
        return [SetPerturbation(Perturbation.from_dict(event.perturbation)),
                Reset(setpoint=event.setpoint)]
    if isinstance(event, ModelEvent):
        return [SetPerturbation(Perturbation.from_dict(event.perturbation)),
                SetParameters(Parameters.from_dict(event.parameters).validate())]
    if isinstance(event, TimingEvent):
        return [SetTiming(event.dtau, event.tick_rate, event.real_time_factor)]
    if isinstance(event, PauseEvent):
        return [Pause(event.paused)]
    if isinstance(event, ClockEvent):
        return [SetPublishClock(event.publish_clock)]
    if isinstance(event, InstrumentEvent):
        return [SetInstrument(event.quantity, dict(event.changed))]
    if isinstance(event, DriveLimitsEvent):
        return [SetDriveLimits(event.velocity_limit, event.acceleration_limit)]
    if isinstance(event, RejectedEvent):
        source = Source(event.input_topic, None, 0) if event.input_topic else None
        return [Reject(event.input, event.reason, source)]
    if isinstance(event, MotionEvent) and event.kind == 'disturbance':
        kind = event.info.get('type')
        if kind == 'parameters':
            return [SetParameters(changed=event.info.get('changed') or {})]
        if kind != 'perturbation':   # a new run's own kick
            source = Source(event.input_topic, None, 0) if event.input_topic else None
            return [Disturb(requested_disturbance(event), source)]
    return []


def requested_disturbance(event):
    """Return the disturbance an event's input asked for (a limited setpoint: as sent)."""
    disturbance = event.disturbance()
    if 'requested' in event.info:
        return dataclasses.replace(disturbance, velocity=float(event.info['requested']))
    return disturbance


def instrument_specs(recorded: dict) -> dict:
    """Return the instruments' settings of the recorded parameters (off where not recorded)."""
    default = vars(InstrumentSpec())
    return {q: InstrumentSpec(**{name: recorded.get(f'instrument.{q}.{name}', value)
                                 for name, value in default.items()})
            for q in QUANTITIES}


def describe_event(event) -> str:
    """Return an event's kind (with its disturbance type) and tau, for a report's note."""
    kind = event.kind
    if isinstance(event, MotionEvent) and event.info.get('type'):
        kind = f'{kind}/{event.info["type"]}'
    return f'{kind} at tau={event.tau!r}'


__all__ = ['describe_event', 'inputs_of', 'instrument_specs', 'recorded_number',
           'requested_disturbance']

"""
The inputs of the rig controller: everything that can change the rig between two ticks.

Front ends (the ROS node, re-simulation, any later one) build these and hand them to
:meth:`stickslip_ros.rig.controller.RigController.submit`; the controller applies them at the
next tick boundary, in arrival order.  What each one means is written in the controller, once.
"""

from dataclasses import dataclass
from typing import Optional

from stickslip_ros.core import Disturbance, Parameters, Perturbation


@dataclass(frozen=True)
class Source:
    """Where an input came from: its topic, the message as received, and when [ns, wall]."""

    topic: str
    message: object
    receipt_ns: int


@dataclass(frozen=True)
class Disturb:
    """Apply a disturbance (stop, impulse, displacement, setpoint) at the tick boundary."""

    disturbance: Disturbance
    source: Optional[Source] = None

    @property
    def name(self) -> str:
        """Return the input's name as events and logs give it."""
        return self.disturbance.kind


@dataclass(frozen=True)
class Reject:
    """An input refused before it reached the rig; reported in order, with the reason."""

    name: str
    reason: str
    source: Optional[Source] = None


@dataclass(frozen=True)
class SetParameters:
    """
    New parameters (validated by the front end: ``Parameters.validate`` and ``realtime_reason``).

    Either the whole ``params``, or ``changed``: names and values to change in the parameters
    in force when the input is applied (re-simulation, from a recorded event).
    """

    params: Optional[Parameters] = None
    changed: Optional[dict] = None
    name: str = 'parameters'


@dataclass(frozen=True)
class SetTiming:
    """A new tick step dtau (from tick_rate [Hz] and real_time_factor)."""

    dtau: float
    tick_rate: float
    real_time_factor: float
    name: str = 'timing'


@dataclass(frozen=True)
class SetPerturbation:
    """The seeded kick that the next reset starts with (None: none)."""

    perturbation: Optional[Perturbation]
    name: str = 'perturbation'


@dataclass(frozen=True)
class SetPublishClock:
    """Whether each tick's messages include /clock."""

    publish_clock: bool
    name: str = 'publish_clock'


@dataclass(frozen=True)
class Reset:
    """Restart at tau = 0; ``setpoint`` None heads for the rig's start setpoint."""

    setpoint: Optional[float] = None
    name: str = 'reset'


@dataclass(frozen=True)
class Pause:
    """Pause (tau held, the state still published each tick) or resume."""

    paused: bool
    name: str = 'pause'


@dataclass(frozen=True)
class SetInstrument:
    """New settings of one instrument (:mod:`stickslip_ros.rig.instruments`), validated."""

    quantity: str
    settings: dict
    name: str = 'instrument'


@dataclass(frozen=True)
class SetDriveLimits:
    """The drive's velocity and acceleration limits, dimensionless (0: none)."""

    velocity_limit: float
    acceleration_limit: float
    name: str = 'drive_limits'

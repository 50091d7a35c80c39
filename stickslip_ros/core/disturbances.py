"""
Disturbances: what can be done to the rig at one instant (section 6), and their one JSON form.

Each disturbance is a frozen dataclass that knows how to apply itself to a
:class:`stickslip_ros.core.integrator.HybridIntegrator` and how it is written in the
``disturbance`` event that applying it produces (``type`` plus the fields of :meth:`info`).
``from_info`` reads such an event back, so a batch run, the live rig and a re-simulation of a
session apply the same objects.  All values are dimensionless.

Adding a disturbance type: a subclass here with a unique ``kind``, its fields and ``apply``
(built on the integrator's primitives: ``stop_mass``, ``kick``, ``displace``, ``set_setpoint``,
``set_parameters``); for the live rig, one row in the input table of
``stickslip_ros.rig.messages``.
"""

from dataclasses import dataclass, fields
import math
from typing import ClassVar, Optional

import numpy as np

from stickslip_ros.core.model import Parameters

_KINDS = {}


@dataclass(frozen=True)
class Disturbance:
    """
    Base of the disturbances: ``tau`` is when it acts (None: now, at the rig's tau).

    Subclasses set ``kind`` (the ``type`` of their ``disturbance`` event) and ``apply``.
    """

    kind: ClassVar[str] = ''

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.kind:
            if cls.kind in _KINDS:
                raise TypeError(f'disturbance kind {cls.kind!r} defined twice')
            _KINDS[cls.kind] = cls

    def apply(self, rig) -> list:
        """Apply to ``rig`` at its present tau; return the events (the first: 'disturbance')."""
        raise NotImplementedError

    def info(self) -> dict:
        """Return the values the ``disturbance`` event carries (every field but ``tau``)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != 'tau'}

    def time(self, params) -> float:
        """Return the tau at which a batch run applies it."""
        if self.tau is None:
            raise ValueError(f'{type(self).__name__} needs a tau in a batch run')
        return self.tau


def kinds() -> tuple:
    """Return the registered disturbance kinds."""
    return tuple(_KINDS)


def from_info(info: dict, tau: Optional[float] = None) -> Disturbance:
    """
    Rebuild the disturbance a ``disturbance`` event records (its ``type`` and values).

    Raises ValueError for an unknown type or missing values.
    """
    kind = info.get('type')
    cls = _KINDS.get(kind)
    if cls is None:
        raise ValueError(f'unknown disturbance type {kind!r}')
    names = list(cls().info())      # exactly what such an event carries
    missing = [n for n in names if n not in info]
    if missing:
        raise ValueError(f'{kind} disturbance without {", ".join(missing)}')
    return cls(tau=tau, **{n: info[n] for n in names})


@dataclass(frozen=True)
class Stop(Disturbance):
    """
    Sudden disturbance of section 6: xi2' := 0.

    In a batch run at ``tau``, or when the mean drive velocity v + a tau has fallen to
    ``drive_velocity`` (the paper's eta0').
    """

    kind: ClassVar[str] = 'stop'
    tau: Optional[float] = None
    drive_velocity: Optional[float] = None

    def apply(self, rig) -> list:
        """Set xi2' to 0 now."""
        return rig.stop_mass()

    def info(self) -> dict:
        """Return nothing: a stop has no values (``drive_velocity`` only times a batch run)."""
        return {}

    def time(self, params) -> float:
        """Return ``tau``, or the tau at which the mean drive velocity is ``drive_velocity``."""
        if self.tau is not None:
            return self.tau
        if self.drive_velocity is None:
            raise ValueError('Stop needs tau or drive_velocity')
        if params.a == 0.0:
            raise ValueError('Stop(drive_velocity=...) needs a decelerating drive (a < 0)')
        return (self.drive_velocity - params.v) / params.a


@dataclass(frozen=True)
class Impulse(Disturbance):
    """Velocity kick: xi1' += d_xi1_dot, xi2' += d_xi2_dot."""

    kind: ClassVar[str] = 'impulse'
    tau: Optional[float] = None
    d_xi1_dot: float = 0.0
    d_xi2_dot: float = 0.0

    def apply(self, rig) -> list:
        """Kick the masses' velocities now."""
        return rig.kick(self.d_xi1_dot, self.d_xi2_dot)

    def info(self) -> dict:
        """Return the kicks (what ``Disturbance.info`` gives, without a walk of the fields)."""
        return {'d_xi1_dot': self.d_xi1_dot, 'd_xi2_dot': self.d_xi2_dot}


@dataclass(frozen=True)
class Displacement(Disturbance):
    """Displacement kick: xi1 += d_xi1, xi2 += d_xi2."""

    kind: ClassVar[str] = 'displacement'
    tau: Optional[float] = None
    d_xi1: float = 0.0
    d_xi2: float = 0.0

    def apply(self, rig) -> list:
        """Displace the masses now."""
        return rig.displace(self.d_xi1, self.d_xi2)


@dataclass(frozen=True)
class Setpoint(Disturbance):
    """New drive velocity setpoint, reached at rate |a| from the present mean velocity."""

    kind: ClassVar[str] = 'setpoint'
    tau: Optional[float] = None
    velocity: float = 0.0

    def apply(self, rig) -> list:
        """Set the drive's setpoint now."""
        return rig.set_setpoint(self.velocity)


@dataclass(frozen=True)
class ParameterChange(Disturbance):
    """
    New parameters in force, the state kept: ``changed`` maps names to their new values.

    ``changed`` is the whole difference to the parameters in force, so that together they are
    exactly the new :class:`stickslip_ros.core.model.Parameters`.
    """

    kind: ClassVar[str] = 'parameters'
    tau: Optional[float] = None
    changed: dict = None

    def parameters(self, current: Parameters) -> Parameters:
        """Return the parameters ``current`` becomes."""
        return type(current).from_dict({**current.as_dict(), **(self.changed or {})})

    def apply(self, rig) -> list:
        """Adopt the changed parameters now."""
        return rig.set_parameters(self.parameters(rig.params))


@dataclass(frozen=True)
class Perturbation:
    """
    Seeded tiny kick of every state component at tau = 0 (not an input: part of a reset).

    The paper's law III instability (Fig. 4) grows from "unavoidable numerical disturbances";
    an exact integrator has none, so the seed is made explicit and reproducible.
    """

    size: float = 1e-6
    seed: int = 0

    def kicks(self, model) -> tuple:
        """Return (d_xi1, d_xi2, d_xi1_dot, d_xi2_dot) drawn from N(0, size**2)."""
        draw = np.random.default_rng(self.seed).normal(0.0, self.size, 4)
        if model == 'one_mass':
            draw[[0, 2]] = 0.0
        return tuple(float(x) for x in draw)

    def as_dict(self) -> dict:
        """Return the JSON form that reset and model events carry."""
        return {'size': self.size, 'seed': self.seed}

    @classmethod
    def from_dict(cls, values) -> Optional['Perturbation']:
        """Read :meth:`as_dict` back; None or an empty value for none."""
        if not values:
            return None
        size = float(values['size'])
        if not math.isfinite(size) or size < 0.0:
            raise ValueError(f'perturbation size must be finite and >= 0, got {size!r}')
        return cls(size=size, seed=int(values['seed'])) if size else None

"""
What the integrator hands out: the state at an instant, sampled trajectories, events, runs.

All values are dimensionless (section 3), positions absolute (the integrator's offset added).
"""

from dataclasses import dataclass, field, fields
from typing import Iterable

import numpy as np

from stickslip_ros.core.disturbances import Perturbation
from stickslip_ros.core.energy import EnergyAudit
from stickslip_ros.core.equations import MODE_NAMES, N_OUT, OUTPUTS
from stickslip_ros.core.model import Parameters

SAMPLE_FIELDS = ('tau', 'xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'eta', 'eta_dot', 'contact_force',
                 'mode')


@dataclass(frozen=True)
class Snapshot:
    """State of the system at one instant (dimensionless, absolute positions)."""

    tau: float
    xi1: float
    xi2: float
    xi1_dot: float
    xi2_dot: float
    eta: float
    eta_dot: float
    contact_force: float
    mode: int

    @property
    def mode_name(self) -> str:
        """'stick', 'slip_forward' or 'slip_backward'."""
        return MODE_NAMES[self.mode]

    def as_dict(self) -> dict:
        """Plain dict of the fields."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


_SNAPSHOT_FIELDS = tuple(f.name for f in fields(Snapshot))
_new = object.__new__


def snapshot_of(values) -> Snapshot:
    """
    Return the Snapshot of ``values`` in field order, as ``Snapshot(*values)`` would.

    What the integrator hands out per tick and per event: filled without the frozen
    dataclass's per-field ``__setattr__`` calls (the same object, a third of the time).
    """
    snap = _new(Snapshot)
    snap.__dict__.update(zip(_SNAPSHOT_FIELDS, values))
    return snap


@dataclass
class Samples:
    """A sampled trajectory: one numpy array per quantity."""

    tau: np.ndarray
    xi1: np.ndarray
    xi2: np.ndarray
    xi1_dot: np.ndarray
    xi2_dot: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    contact_force: np.ndarray
    mode: np.ndarray

    @classmethod
    def empty(cls) -> 'Samples':
        """No samples."""
        return cls(*([np.zeros(0)] * 8 + [np.zeros(0, dtype=np.int8)]))

    @classmethod
    def allocate(cls, n: int) -> 'Samples':
        """
        Uninitialised arrays for n samples: rows of one block, tau then the phase outputs.

        The outputs in the order of ``equations.OUTPUTS``, so that they are evaluated in place.
        """
        data = np.empty((1 + N_OUT, n))
        rows = dict(zip(OUTPUTS, data[1:]))
        return cls(tau=data[0], mode=np.empty(n, dtype=np.int8), **rows)

    @classmethod
    def concatenate(cls, parts: Iterable['Samples']) -> 'Samples':
        """Join several Samples in order."""
        parts = list(parts)
        if not parts:
            return cls.empty()
        if len(parts) == 1:
            return parts[0]
        return cls(*[np.concatenate([getattr(p, name) for p in parts])
                     for name in SAMPLE_FIELDS])

    def __len__(self) -> int:
        return len(self.tau)

    def as_dict(self) -> dict:
        """Return a dict of arrays."""
        return {name: getattr(self, name) for name in SAMPLE_FIELDS}


@dataclass(frozen=True)
class Event:
    """A switching point or another discrete happening, at its exact tau."""

    tau: float
    kind: str
    mode_before: int
    mode_after: int
    snapshot: Snapshot
    info: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-friendly dict."""
        return {'tau': self.tau, 'kind': self.kind,
                'mode_before': MODE_NAMES[self.mode_before],
                'mode_after': MODE_NAMES[self.mode_after],
                'state': self.snapshot.as_dict(), **self.info}


def event_of(tau: float, kind: str, mode_before: int, mode_after: int, snapshot: Snapshot,
             info: dict) -> Event:
    """Return ``Event(tau, kind, mode_before, mode_after, snapshot, info)``, filled directly."""
    event = _new(Event)
    event.__dict__.update(tau=tau, kind=kind, mode_before=mode_before, mode_after=mode_after,
                          snapshot=snapshot, info=info)
    return event


@dataclass
class Run:
    """Result of a batch simulation."""

    params: Parameters
    samples: Samples
    events: list
    energy: EnergyAudit
    disturbances: tuple = ()
    perturbation: Perturbation = None
    sample_grid: tuple = None     # (t0, dt): the samples lie on t0 + k dt, k = 0, 1, ...

    @property
    def stick_events(self) -> list:
        """Events entering a stick phase."""
        return [e for e in self.events if e.kind == 'stick']

"""
The rig's instruments inside its tick: the exact state measured once a tick, from a seed.

:class:`Measurement` holds an :class:`stickslip_ros.rig.instruments.InstrumentBank` and feeds it
each tick's state in the rig's published units, at the simulated time of the tick.  The rig
controller owns it: the settings change only through the controller's queue
(:class:`stickslip_ros.rig.inputs.SetInstrument`, reported as an ``instrument`` event), each
run (a reset, a model change) starts a new bank from the same seed with the settings in force,
and every tick that the rig publishes is measured once.  A session's recorded parameters,
events and ticks therefore fix every measured value, and re-simulation reproduces them.
"""

from typing import Dict, Mapping, Optional

from stickslip_ros.core import Parameters, Snapshot
from stickslip_ros.rig.hardware import drive_force
from stickslip_ros.rig.instruments import InstrumentBank, InstrumentSpec, QUANTITIES
from stickslip_ros.rig.units import Units


def exact_values(snapshot: Snapshot, params: Parameters, units: Units) -> Dict[str, float]:
    """Return the exact value of every measured quantity at ``snapshot``, in ``units``."""
    u = units
    return dict(zip(QUANTITIES, (
        u.position(snapshot.xi1), u.position(snapshot.xi2), u.velocity(snapshot.xi1_dot),
        u.velocity(snapshot.xi2_dot), u.force(snapshot.contact_force),
        u.force(drive_force(snapshot, params)))))


class Measurement:
    """The instruments of a rig in the units ``units``, seeded by ``seed``."""

    def __init__(self, units: Units, seed: int = 0,
                 specs: Optional[Mapping[str, InstrumentSpec]] = None):
        self.units = units
        self.seed = seed
        self._bank = InstrumentBank(seed, specs)

    @property
    def specs(self) -> Dict[str, InstrumentSpec]:
        """Return the settings of every quantity."""
        return self._bank.specs

    @property
    def exact(self) -> bool:
        """Whether every instrument is off (a measurement is the exact value)."""
        return self._bank.exact

    def restart(self) -> None:
        """Start the instruments of a new run: same seed and settings, no history."""
        self._bank = InstrumentBank(self.seed, self._bank.specs)

    def configure(self, quantity: str, tau: float, settings: dict) -> InstrumentSpec:
        """Change settings of ``quantity`` at ``tau``; ValueError (nothing changed) if refused."""
        return self._bank.configure(quantity, self.units.seconds(tau), **settings)

    def measure(self, snapshot: Snapshot, params: Parameters) -> Dict[str, Optional[float]]:
        """Return the measurements of the tick at ``snapshot`` (one call a published tick)."""
        return self._bank.measure(self.units.seconds(snapshot.tau),
                                  exact_values(snapshot, params, self.units))

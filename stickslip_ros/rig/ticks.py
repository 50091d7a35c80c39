"""
The rig's tick grid: which dimensionless time tau each tick reaches.

Tick ``k`` after the grid's anchor reaches ``anchor + k * dtau``, computed from the anchor,
never summed, so simulated time cannot drift from the tick count.  The live tick thread, the
``~/step`` service and re-simulation all ask this one grid.  Pausing leaves the grid alone (the
index just stops); a reset or model change restarts it at tau = 0, and a change of tick rate
or real-time factor at the present tau with the new step.
"""

from dataclasses import dataclass
import math


def tick_dtau(omega0: float, real_time_factor: float, tick_rate: float) -> float:
    """Return the tau one tick advances: omega0 [rad/s] * real_time_factor / tick_rate [Hz]."""
    for name, value in (('omega0', omega0), ('real_time_factor', real_time_factor),
                        ('tick_rate', tick_rate)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'{name} must be a number, got {value!r}')
        if not math.isfinite(value) or value <= 0.0:
            raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    return omega0 * real_time_factor / tick_rate


@dataclass(frozen=True)
class TickGrid:
    """Ticks at tau = anchor + k * dtau, k = 0, 1, 2, ..."""

    anchor: float = 0.0
    dtau: float = 0.1

    def __post_init__(self):
        if not (math.isfinite(self.dtau) and self.dtau > 0.0):
            raise ValueError(f'dtau must be finite and > 0, got {self.dtau!r}')
        if not math.isfinite(self.anchor):
            raise ValueError(f'anchor must be finite, got {self.anchor!r}')

    def tau(self, index: int) -> float:
        """Return the tau tick ``index`` reaches."""
        return self.anchor + index * self.dtau

    def nearest_index(self, tau: float) -> int:
        """Return the index of the tick nearest to ``tau`` (not before the anchor)."""
        return max(0, round((tau - self.anchor) / self.dtau))

"""
The drive of eq. (7), generalised to a velocity setpoint.

The paper's drive is eta = v tau + a tau**2/2 + u sin(alpha tau) until tau_s = -v/a, after which
it is switched off.  Here the mean drive velocity w ramps at rate |a| from its present value
towards a setpoint (the paper's run is the setpoint 0 from w = v); while the drive runs the
harmonic permanent disturbance u sin(alpha tau) is superimposed.  When the mean velocity reaches
a setpoint of 0 the drive is switched off and holds its last position (eq. (7)'s "0" is the drive
velocity; the position does not jump back).

The drive position is tracked by the integrator as an increment over each phase, so that no
absolute position near 3e4 ever enters the dynamics.  Over a phase starting at tau0 the drive
is expressed in the forcing basis
phi(s) = [1, s, s**2, sin(alpha (tau0 + s)), cos(alpha (tau0 + s))].
"""

from dataclasses import dataclass, replace
import math
from typing import List, NamedTuple, Optional, Tuple

from stickslip_ros.core.double_double import add, difference, Pair


def ramp_duration(w: float, target: float, rate: float) -> float:
    """
    Time the mean drive velocity takes from w to ``target`` at ``rate`` = |a| (inf if 0).

    Eq. (7)'s stop time tau_s = -v/a is the ramp from v to the setpoint 0.
    """
    if rate == 0.0:
        return math.inf
    return abs(target - w) / rate


@dataclass(frozen=True)
class DriveState:
    """Mean drive velocity, its setpoint ramp and the harmonic disturbance."""

    w: float            # mean drive velocity v + a tau (eq. 7) or its generalisation
    target: float       # velocity setpoint
    rate: float         # ramp rate |a| (0: setpoint changes are steps)
    running: bool       # False once switched off at a setpoint of 0
    u: float = 0.0      # harmonic amplitude
    alpha: float = 0.0  # harmonic frequency ratio

    @classmethod
    def initial(cls, params) -> 'DriveState':
        """Drive at tau = 0: mean velocity v heading for the setpoint."""
        state = cls(w=params.v, target=params.setpoint, rate=abs(params.a),
                    running=True, u=params.u, alpha=params.alpha)
        if state.rate == 0.0:
            state = replace(state, w=params.setpoint)
        return state._settled()

    def _settled(self):
        if self.w == self.target == 0.0:
            return replace(self, running=False)
        return self

    @property
    def acceleration(self) -> float:
        """Mean drive acceleration while ramping (+-|a|), 0 at the setpoint."""
        if self.w == self.target or not self.running:
            return 0.0
        return math.copysign(self.rate, self.target - self.w)

    def reaches_target(self, s: float) -> bool:
        """Whether the mean velocity is on or past the setpoint after s (in floating point)."""
        if not self.running or self.w == self.target:
            return False
        w = self.w + self.acceleration * s
        return (self.target - w) * (self.target - self.w) <= 0.0

    def velocity(self, tau: float) -> float:
        """Drive velocity eta'(tau) at absolute time tau (ramp plus harmonic)."""
        if not self.running:
            return 0.0
        return self.w + self.u * self.alpha * math.cos(self.alpha * tau)

    def coefficients(self, theta0: float, eta0: float) -> Tuple[List[float], List[float]]:
        """
        Coefficients of eta(s) and eta'(s) in the basis phi(s) over a phase.

        ``theta0`` is alpha * tau0 and ``eta0`` the drive position at s = 0 (relative to the
        phase's offset).  Returns two lists of length 5 (built once per phase: plain floats).
        """
        if not self.running:
            return [eta0, 0.0, 0.0, 0.0, 0.0], [0.0] * 5
        acc = self.acceleration
        u = self.u
        eta = [eta0 - u * math.sin(theta0), self.w, 0.5 * acc, u, 0.0]
        eta_dot = [self.w, acc, 0.0, 0.0, u * self.alpha]
        return eta, eta_dot

    def with_velocity(self, w: float) -> 'DriveState':
        """Return the drive with mean velocity w (``replace`` without its generic overhead)."""
        return DriveState(w, self.target, self.rate, self.running, self.u, self.alpha)

    def advanced(self, s: float, at_target: bool = False) -> 'DriveState':
        """State after s units of time within one phase (``at_target``: the ramp ended)."""
        if not self.running:
            return self
        if at_target:
            return replace(self, w=self.target)._settled()
        return self.with_velocity(self.w + self.acceleration * s)

    def with_setpoint(self, target: float) -> 'DriveState':
        """Set a new setpoint: ramp at |a| from the present mean velocity (steps if a == 0)."""
        w = self.w if self.running else 0.0
        state = replace(self, target=float(target), running=True, w=w)
        if state.rate == 0.0:
            state = replace(state, w=float(target))
        return state._settled()

    def with_parameters(self, params) -> 'DriveState':
        """Adopt new ramp rate and harmonic parameters; the mean velocity is kept."""
        state = replace(self, rate=abs(params.a), u=params.u, alpha=params.alpha)
        if state.rate == 0.0 and state.running:
            state = replace(state, w=state.target)
        return state._settled()


class Ramp(NamedTuple):
    """
    Where the present ramp of the mean drive velocity started: its end is timed from there.

    Timing from the ramp's start (one division, as eq. (7)'s tau_s = -v/a) keeps the ramp's
    end and the mean velocity exact however many phases the ramp spans.
    """

    origin: Pair    # absolute time of the ramp's start
    w: float        # mean drive velocity there

    def synced(self, drive: DriveState, tau0: Pair) -> DriveState:
        """Return ``drive`` at absolute time tau0 with its mean velocity from the ramp's start."""
        acc = drive.acceleration
        if not acc:
            return drive
        return drive.with_velocity(self.w + acc * difference(tau0, self.origin))

    def end(self, drive: DriveState) -> Optional[Pair]:
        """Return the absolute time at which the ramp reaches the setpoint, or None."""
        if not drive.running or drive.w == drive.target:
            return None
        return add(self.origin, ramp_duration(self.w, drive.target, drive.rate))

"""
Paper scenarios shared by the reference tests and the benchmark (inputs only).

Each scenario names its parameters and disturbances once, in the core's terms and in the
references' terms, so both sides simulate exactly the same thing.
"""

from dataclasses import dataclass
import math

from stickslip_ros.core import Displacement, Impulse, Parameters, Stop

from .scipy_reference import RefDisturbance

PI = math.pi


@dataclass(frozen=True)
class Scenario:
    """One run: parameters, horizon and disturbances."""

    name: str
    params: Parameters
    tau_end: float
    stop_at_drive_velocity: float = None
    kicks: tuple = ()        # (kind, tau, d1, d2) with kind 'impulse', 'displacement', 'stop'

    def core_disturbances(self):
        """Disturbances for ``stickslip_ros.core.simulate``."""
        out = []
        if self.stop_at_drive_velocity is not None:
            out.append(Stop(drive_velocity=self.stop_at_drive_velocity))
        for kind, tau, d1, d2 in self.kicks:
            if kind == 'impulse':
                out.append(Impulse(tau, d1, d2))
            elif kind == 'displacement':
                out.append(Displacement(tau, d1, d2))
            else:
                out.append(Stop(tau=tau))
        return out

    def reference_disturbances(self):
        """Disturbances for the scipy reference."""
        return [RefDisturbance(kind, tau, d1, d2) for kind, tau, d1, d2 in self.kicks]

    def exact_disturbance_taus(self):
        """Exact taus (mpmath strings) of the disturbances, in time order."""
        from mpmath import mp, mpf
        taus = []
        with mp.workdps(60):
            if self.stop_at_drive_velocity is not None:
                p = self.params
                taus.append((mpf(self.stop_at_drive_velocity) - mpf(p.v)) / mpf(p.a))
            taus += [mpf(tau) for _, tau, _, _ in self.kicks]
            return [mp.nstr(t, 55) for t in sorted(taus)]


KICKS = (('impulse', 100.0, 0.3, -0.8), ('displacement', 300.0, 0.5, -0.2),
         ('stop', 500.0, 0.0, 0.0), ('impulse', 700.0, 0.0, -1.5))

FIG6 = {law: Scenario(f'fig6_law{law}', Parameters.paper(law=law), 300 * PI + 60,
                      stop_at_drive_velocity=0.15 * PI) for law in ('I', 'II', 'III', 'IV')}
FIG7 = Scenario('fig7_lawIV', Parameters.paper(law='IV'), 300 * PI + 60,
                stop_at_drive_velocity=0.08 * PI)
FIG8 = Scenario('fig8_lawIV_Dstar+0.02', Parameters.paper(law='IV').replace(D_star=0.02),
                300 * PI + 60, stop_at_drive_velocity=0.15 * PI)
FIG11 = Scenario('fig11_lawI_a-0.01', Parameters.paper(law='I', v=3 * PI, a=-0.01),
                 300 * PI + 30, stop_at_drive_velocity=0.5 * PI)
FIG13 = Scenario('fig13_lawIII_D0.03', Parameters.paper(law='III', D=0.03), 300 * PI + 60,
                 stop_at_drive_velocity=0.15 * PI)
PERMANENT_SHORT = Scenario('permanent_u0.1_lawII_300pi', Parameters.paper(law='II', u=0.1),
                           300 * PI)
BIDIRECTIONAL = Scenario('bidirectional_u0.5_lawII',
                         Parameters.paper(law='II', u=0.5, direction='bidirectional'),
                         300 * PI + 30)
KICKED_FORWARD = Scenario('kicks_lawIII_forward_only', Parameters.paper(law='III'),
                          300 * PI + 30, kicks=KICKS)
KICKED_BIDIRECTIONAL = Scenario('kicks_lawIV_bidirectional',
                                Parameters.paper(law='IV', direction='bidirectional'),
                                300 * PI + 30, kicks=KICKS)


def section7(law):
    """Return the permanent-disturbance run of section 7: 2400 pi, u = 0.1, alpha = 0.85."""
    return Scenario(f'section7_law{law}',
                    Parameters.paper(law=law, v=2.4 * PI, u=0.1, alpha=0.85), 2400 * PI)

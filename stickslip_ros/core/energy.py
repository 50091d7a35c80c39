"""
The energy audit: drive work + disturbance work = stored change + dissipation.

The integrator is exact, so the balance closes to rounding; it is the run's own check.  The
stored energy (kinetic plus spring) is evaluated at instants; the drive power and the damper
and friction dissipation are integrated over every stretch of every phase the integrator moves
through, queued and integrated together by Gauss panels (vectorised over many phases).
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from stickslip_ros.core.equations import (CONTACT_FORCE, ETA, ETA_DOT, X_ETA, XI1, XI1_DOT, XI2,
                                          XI2_DOT)
from stickslip_ros.core.modal_phase import piecewise_outputs
from stickslip_ros.core.model import Parameters

# Stretches integrated together (vectorised); bounds what a long-running rig holds.
AUDIT_BATCH = 1024
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


@dataclass
class EnergyAudit:
    """Energy balance: drive work + disturbance work = stored change + dissipation."""

    drive_work: float = 0.0
    disturbance_work: float = 0.0
    stored_change: float = 0.0
    damper_dissipation: float = 0.0
    friction_dissipation: float = 0.0

    @property
    def residual(self) -> float:
        """Imbalance of the energy equation (zero for an exact integration)."""
        return (self.drive_work + self.disturbance_work - self.stored_change
                - self.damper_dissipation - self.friction_dissipation)

    @property
    def relative_residual(self) -> float:
        """Residual relative to the largest term of the balance."""
        scale = max(abs(self.drive_work), abs(self.disturbance_work), abs(self.stored_change),
                    abs(self.damper_dissipation), abs(self.friction_dissipation), 1e-300)
        return abs(self.residual) / scale


def stored_energy(params: Parameters, x: np.ndarray) -> float:
    """Kinetic plus spring energy of the full state x in units of k X0**2."""
    if params.model == 'one_mass':
        return 0.5 * x[XI2_DOT] ** 2 + 0.5 * (x[XI2] - x[X_ETA]) ** 2
    return (0.5 * params.mu * x[XI1_DOT] ** 2 + 0.5 * x[XI2_DOT] ** 2
            + 0.5 * params.sigma * (x[XI1] - x[X_ETA]) ** 2 + 0.5 * (x[XI2] - x[XI1]) ** 2)


def panel_length(grid_step: float) -> float:
    """
    Gauss panel length for a mode system with this scan step.

    The integrands hold products of modes (frequency up to 2 omega_max), and 8-point Gauss on
    a half-width of 1 / omega_max integrates cos(2 omega_max s) to 1.4e-13 relative.
    """
    return min(2.0, 4.0 * grid_step)


class Stretch(NamedTuple):
    """[sa, sb] of one phase, to be integrated with Gauss panels of length ``panel``."""

    phase: object
    sa: float
    sb: float
    panel: float
    params: Parameters


class EnergyAccount:
    """The running audit of one integrator: queued stretches and the balance so far."""

    def __init__(self):
        self.audit = EnergyAudit()
        self._pending = []

    def add(self, stretch: Stretch) -> None:
        """Queue a stretch for the integrals (integrated in batches of AUDIT_BATCH)."""
        self._pending.append(stretch)
        if len(self._pending) >= AUDIT_BATCH:
            self.flush()

    def flush(self) -> None:
        """Integrate drive power and dissipation over the queued stretches (Gauss panels)."""
        pending, self._pending = self._pending, []
        if not pending:
            return
        phases, sa, sb, panel, params = zip(*pending)
        sa, sb, panel = np.array(sa), np.array(sb), np.array(panel)
        panels = np.maximum(1, np.ceil((sb - sa) / panel)).astype(np.intp)
        owner = np.repeat(np.arange(len(pending)), panels)
        j = np.arange(owner.size) - np.repeat(np.cumsum(panels) - panels, panels)
        step = ((sb - sa) / panels)[owner]
        left = sa[owner] + j * step
        right = np.where(j == panels[owner] - 1, sb[owner], left + step)
        half = 0.5 * (right - left)
        nodes = (0.5 * (right + left))[:, None] + half[:, None] * _GAUSS_X
        weights = (half[:, None] * _GAUSS_W).ravel()
        y = piecewise_outputs(phases, nodes.ravel(), panels * _GAUSS_X.size)
        per_node = np.repeat(owner, _GAUSS_X.size)
        sigma = np.array([q.sigma for q in params])[per_node]
        damping = 2.0 * np.array([q.D for q in params])[per_node]
        eta_dot = y[ETA_DOT]
        if params[0].model == 'one_mass':
            spring = (y[ETA] - y[XI2]) + damping * (eta_dot - y[XI2_DOT])
            damper = damping * (eta_dot - y[XI2_DOT]) ** 2
        else:
            spring = sigma * (y[ETA] - y[XI1])
            damper = damping * (y[XI1_DOT] - y[XI2_DOT]) ** 2
        e = self.audit
        e.drive_work += float(weights @ (spring * eta_dot))
        e.damper_dissipation += float(weights @ damper)
        e.friction_dissipation += float(weights @ (-y[CONTACT_FORCE] * y[XI2_DOT]))

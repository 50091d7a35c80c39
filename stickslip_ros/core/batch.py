"""
The batch driver: one run of the integrator sampled on a uniform grid, with timed disturbances.

What the studies and the batch sessions use; the live rig drives ``HybridIntegrator`` itself.
"""

import math
from typing import Optional, Sequence

import numpy as np

from stickslip_ros.core.disturbances import Disturbance, Perturbation
from stickslip_ros.core.integrator import HybridIntegrator
from stickslip_ros.core.model import Parameters
from stickslip_ros.core.results import Run, Samples


def simulate(params: Parameters, tau_end: float, dt: float = 0.05, t_out_start: float = 0.0,
             disturbances: Sequence[Disturbance] = (),
             perturbation: Optional[Perturbation] = None, audit_energy: bool = True,
             max_phases: Optional[int] = None, compiled: Optional[bool] = None) -> Run:
    """
    Batch run: sampled trajectory every ``dt`` from ``t_out_start`` plus the exact events.

    ``max_phases`` bounds the phases between two disturbances (None: no bound, the run is
    asked for); the run raises what ``HybridIntegrator.advance`` raises.  ``compiled``: as
    ``HybridIntegrator``'s (False: the numpy path).
    """
    rig = HybridIntegrator(params, perturbation=perturbation, audit_energy=audit_energy,
                           max_phases=max_phases, compiled=compiled)
    n = int(math.floor((tau_end - t_out_start) / dt + 1e-9)) + 1 if dt else 0
    grid = t_out_start + dt * np.arange(max(n, 0))
    grid = grid[(grid >= 0.0) & (grid <= tau_end)]
    timed = sorted(((d.time(rig.params), d) for d in disturbances),
                   key=lambda item: item[0])
    events, parts = [], []
    pos = 0
    for tau_d, d in timed:
        if tau_d < rig.tau or tau_d > tau_end:
            raise ValueError(f'disturbance {d} at tau={tau_d} lies outside [0, {tau_end}]')
        k = int(np.searchsorted(grid, tau_d, side='left'))
        ev, smp = rig.advance(tau_d, sample_at=grid[pos:k])
        events.extend(ev)
        parts.append(smp)
        pos = k
        events.extend(d.apply(rig))
    ev, smp = rig.advance(tau_end, sample_at=grid[pos:])
    events.extend(ev)
    parts.append(smp)
    return Run(params=rig.params, samples=Samples.concatenate(parts), events=events,
               energy=rig.energy, disturbances=tuple(disturbances), perturbation=perturbation,
               sample_grid=(t_out_start, dt))

"""
The compiled kernel made ready before a live caller's first tick (compiled, or loaded from disk).

It sits above the integrator and the kernel (it runs the one through the other), so neither
imports the other for it.
"""

import time
from typing import Optional

import numpy as np

from stickslip_ros.core.integrator import HybridIntegrator
from stickslip_ros.core.jit import AVAILABLE
from stickslip_ros.core.kernel.features import run_features
from stickslip_ros.core.model import Parameters


def warm_up() -> Optional[float]:
    """
    Compile every function of the kernel, or load it from the disk cache; return the seconds.

    A live caller calls it before its first tick, so that no tick pays for compilation.  Runs
    a short exact run through each kernel entry point (phases, samples, the energy audit, a
    disturbance, the features-only path and its counts).  None without numba: the integrator
    runs its numpy path, which needs none.
    """
    if not AVAILABLE:
        return None
    start = time.perf_counter()
    for law in ('II', 'III'):
        rig = HybridIntegrator(Parameters(law=law, v=0.05 * np.pi, a=-0.01))
        rig.advance(3.0, sample_at=np.linspace(0.0, 3.0, 40))
        rig.kick(0.0, 0.1)
        rig.stop_mass()
        rig.advance(rig.tau + 30.0, sample_at=np.array([rig.tau + 1.0, rig.tau + 2.5]))
        rig.snapshot()
        _ = rig.energy
        # the features-only path and its compiled counts (sweeps, identification)
        run_features(rig.params, 30.0, sample_at=np.array([1.0, 2.0])).counts(
            0.0, rig.params.stop_time, 0.05, rig.params.v, rig.params.a, rig.params.setpoint)
    return time.perf_counter() - start


__all__ = ['warm_up']

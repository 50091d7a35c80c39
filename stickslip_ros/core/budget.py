"""
The integrator's work and its limits: counters, the cost of a parameter set, divergence.

The cost of integrating is set by the phases: each phase costs a fixed amount (building it,
searching its end) plus a little per scan step, and a phase lasts at most RESTART_STEPS scan
steps of half a period of the fastest rate.  ``work_per_tau`` gives that rate for a parameter
set before integrating it, so that a real-time caller can refuse what it cannot keep up with;
the per-call budget ``max_phases`` and STATE_LIMIT make sure that no call runs unbounded.
"""

from typing import NamedTuple

import numpy as np

from stickslip_ros.core.equations import MODES, OUTPUTS
from stickslip_ros.core.errors import StateDiverged
from stickslip_ros.core.modal_phase import mode_system
from stickslip_ros.core.model import Parameters

# Phases one advance may finish unless the caller says otherwise (None: no limit).
DEFAULT_MAX_PHASES = 1_000_000
# Zero-length phases in a row at one tau before the switching counts as chatter.
CHATTER_LIMIT = 1000
# |any output| beyond this (dimensionless) is divergence: far beyond physical motion, and
# small enough that squares, bounds and one phase's growth stay finite.
STATE_LIMIT = 1e50
_LIMIT_SQUARED = STATE_LIMIT ** 2   # compared with |y|**2 of the outputs


class Work(NamedTuple):
    """What an integrator has done since its construction (compare two to count one call)."""

    phases: int        # phases finished
    scan_steps: int    # grid intervals scanned by the switching-point search
    splits: int        # intervals the search refined


class WorkRate(NamedTuple):
    """Work per unit tau of quiet motion (no switching): see ``work_per_tau``."""

    scan_steps: float
    phases: float
    augmented: bool     # a mode uses the fallback: a matrix exponential per scan step


def work_per_tau(params: Parameters) -> WorkRate:
    """
    Scan steps and phases per unit tau that integrating ``params`` costs at least.

    The scan step is half a period of the fastest rate, 0.5 / max(fastest_frequency, alpha)
    (an augmented mode uses its matrix norm if larger), so the scan costs about
    2 max(fastest_frequency, alpha) steps per tau, and a phase is restarted every RESTART_STEPS
    of them (sooner where sliding is unstable).  The work per tau grows in proportion: each
    phase costs a fixed amount plus a small one per scan step, and each switching point adds a
    phase.  ``phases`` times the tau of one tick is what one ``advance`` of a tick needs from
    its ``max_phases`` budget.  ``augmented``: a mode is solved by the fallback, whose every
    scan step (and every sample, and every energy-audit node) costs a matrix exponential,
    some hundred times a modal one.
    """
    steps, phases, augmented = 0.0, 0.0, False
    for mode in MODES:
        system = mode_system(params, mode)
        steps = max(steps, 1.0 / system.grid_step)
        phases = max(phases, 1.0 / system.restart_length)
        augmented = augmented or not system.modal
    return WorkRate(steps, phases, augmented)


def check_outputs(y: np.ndarray, tau: float, mode_name: str) -> np.ndarray:
    """Return the outputs y of a phase; StateDiverged if their norm is beyond STATE_LIMIT."""
    if not float(y @ y) <= _LIMIT_SQUARED:     # also NaN
        row = int(np.argmax(np.abs(np.nan_to_num(y, nan=np.inf))))
        raise StateDiverged(
            f'the state diverges in {mode_name} after tau={tau!r}: {OUTPUTS[row]} = '
            f'{y[row]:.3g} (relative to the offset), the outputs beyond {STATE_LIMIT:g}',
            tau=tau)
    return y

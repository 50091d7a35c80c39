"""
What a real-time rig can integrate per wall second: the check that refuses too stiff a run.

Quiet motion of a parameter set costs ``work_per_tau`` phases and scan steps per tau (both
grow with the fastest mode and the harmonic's frequency, :func:`stickslip_ros.core.work_per_tau`);
at a given tau per wall second (omega0 times the real-time factor) the rig keeps up only below
``MAX_PHASES_PER_SECOND`` and ``MAX_SCAN_STEPS_PER_SECOND``.  No ROS in here.
"""

from typing import Optional

from stickslip_ros.core import fastest_frequency, Parameters, work_per_tau

# What the real-time rig integrates per wall second at most, in the integrator's own measure
# of work: phases (each costs a build and a search) and the scan steps of the switching-point
# search (an augmented mode's cost a matrix exponential).
MAX_PHASES_PER_SECOND = 3000.0
MAX_SCAN_STEPS_PER_SECOND = 2.0e6
AUGMENTED_STEP_COST = 100.0


def realtime_reason(params: Parameters, tau_rate: float) -> Optional[str]:
    """Return why a real-time rig cannot integrate ``params`` at ``tau_rate`` tau/s, or None."""
    work = work_per_tau(params)
    step_cost = AUGMENTED_STEP_COST if work.augmented else 1.0
    load = max(work.phases * tau_rate / MAX_PHASES_PER_SECOND,
               work.scan_steps * step_cost * tau_rate / MAX_SCAN_STEPS_PER_SECOND)
    if not load <= 1.0:
        return (f'too stiff for real time: the fastest rate (|lambda| = '
                f'{fastest_frequency(params):.3g} per tau with mu = {params.mu:g}, sigma = '
                f'{params.sigma:g}, alpha = {params.alpha:g}) needs {work.phases * tau_rate:.3g}'
                f' phases and {work.scan_steps * tau_rate:.3g} search steps per second at '
                f'{tau_rate:g} tau/s, {load:.3g} times what the rig integrates in real time; '
                f'lower real_time_factor to {1.0 / load:.2g} of its value or less')
    return None

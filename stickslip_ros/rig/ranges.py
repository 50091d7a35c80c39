"""
The one table of parameter ranges: the model's and the rig's own settings.

:data:`RANGES` holds the closed range of every numeric parameter the rig takes: the model's
dimensionless groups as :data:`stickslip_ros.core.RANGES` gives them (what
``Parameters.validate`` enforces), and the rig's own settings (scales, timing, limits) beside
them.  The ROS node declares each parameter with its entry (``ros/rig_parameters.py``) and the
sweep of section 8 takes its axes from it (``studies/sweep.py``), so a bound changed here is the
bound everywhere.  The drive's actuator limits bound what the model's drive velocity and
deceleration can be.  No ROS in here.
"""

from stickslip_ros.core import ParameterRange, RANGES as MODEL_RANGES


def _largest_magnitude(*names: str) -> float:
    """Return the largest |value| the model's ranges of ``names`` allow."""
    return max(max(abs(MODEL_RANGES[n].lo), abs(MODEL_RANGES[n].hi)) for n in names)


# The rig's own settings; an integer setting has integer bounds.
SETTING_RANGES = {
    'm': ParameterRange(1e-9, 1e9, 'mass m of the frictional device [kg]'),
    'k': ParameterRange(1e-9, 1e12, 'coupling spring stiffness k [N/m]'),
    'R_S': ParameterRange(1e-12, 1e9, 'static friction threshold R_S [N]'),
    'perturbation_size': ParameterRange(0.0, 1.0, 'size of the seeded kick at reset'),
    'perturbation_seed': ParameterRange(0, 2**31 - 1, 'seed of that kick'),
    'tick_rate': ParameterRange(1.0, 5000.0, 'integration and publishing tick [Hz]'),
    'real_time_factor': ParameterRange(1e-3, 1e3, 'simulated seconds per wall second'),
    'realtime_priority': ParameterRange(0, 99, 'SCHED_FIFO priority of the tick thread'),
    'input_limit': ParameterRange(1e-6, 1e12, 'largest |topic input|, dimensionless'),
    'record_queue_size': ParameterRange(16, 10_000_000, 'messages the recorder may hold'),
    'foxglove_port': ParameterRange(0, 65535, 'port of the Foxglove server'),
    'drive_velocity_limit': ParameterRange(
        0.0, _largest_magnitude('setpoint', 'v'), 'largest |drive velocity|; 0: none'),
    'drive_acceleration_limit': ParameterRange(
        0.0, _largest_magnitude('a'), 'largest |drive acceleration|; 0: none'),
}

RANGES = {**MODEL_RANGES, **SETTING_RANGES}

__all__ = ['RANGES', 'SETTING_RANGES']

"""
The physics core: the paper's model, friction laws, drive and the exact hybrid integrator.

No ROS and no I/O in here: plain Python and numpy, tested with plain pytest.  The other
layers (rig, sessions, ros, studies) import the core through the names exported here, so
the modules behind them can be rearranged without touching those layers.
"""

from stickslip_ros.core.disturbances import (Displacement, Disturbance, from_info, Impulse, kinds,
                                             ParameterChange, Perturbation, Setpoint, Stop)
from stickslip_ros.core.integrator import (EnergyAudit, Event, HybridIntegrator, MODE_NAMES, Run,
                                           SAMPLE_FIELDS, Samples, simulate, Snapshot,
                                           trivial_solution)
from stickslip_ros.core.model import (DIRECTIONS, FrictionLaw, LAW_NAMES, LAWS, MODELS, Parameters,
                                      PhysicalParameters, Scales)
from stickslip_ros.core.phase import SLIP_BACKWARD, SLIP_FORWARD, STICK
from stickslip_ros.core.stability import (critical_damping, growth_rate, is_stable,
                                          natural_frequencies, sliding_eigenvalues,
                                          stability_boundary)

__all__ = [
    'critical_damping', 'DIRECTIONS', 'Displacement', 'Disturbance', 'EnergyAudit', 'Event',
    'FrictionLaw', 'from_info', 'growth_rate', 'HybridIntegrator', 'Impulse', 'is_stable',
    'kinds', 'LAW_NAMES', 'LAWS', 'MODE_NAMES', 'MODELS', 'natural_frequencies',
    'ParameterChange', 'Parameters', 'Perturbation', 'PhysicalParameters', 'Run',
    'SAMPLE_FIELDS', 'Samples', 'Scales', 'Setpoint', 'simulate', 'SLIP_BACKWARD',
    'SLIP_FORWARD', 'sliding_eigenvalues', 'Snapshot', 'stability_boundary', 'STICK', 'Stop',
    'trivial_solution',
]

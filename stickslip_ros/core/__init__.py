"""
The physics core: the paper's model, friction laws, drive and the exact hybrid integrator.

No ROS and no I/O in here: plain Python and numpy, its phase loop compiled by numba
(``kernel``; a live caller calls ``warm_up()`` before its first tick), tested with plain
pytest.  The other
layers (rig, sessions, ros, studies) import the core through the names exported here, so
the modules behind them can be rearranged without touching those layers.  A live caller
catches ``IntegrationError`` (``WorkLimitExceeded``, ``StateDiverged``) around ``advance`` and
the disturbances, and can refuse parameters beforehand by ``work_per_tau``.
"""

from stickslip_ros.core.batch import simulate
from stickslip_ros.core.budget import (DEFAULT_MAX_PHASES, STATE_LIMIT, Work, work_per_tau,
                                       WorkRate)
from stickslip_ros.core.disturbances import (Displacement, Disturbance, from_info, Impulse, kinds,
                                             ParameterChange, Perturbation, Setpoint, Stop)
from stickslip_ros.core.energy import EnergyAudit
from stickslip_ros.core.equations import MODE_NAMES, SLIP_BACKWARD, SLIP_FORWARD, STICK
from stickslip_ros.core.errors import IntegrationError, StateDiverged, WorkLimitExceeded
from stickslip_ros.core.integrator import HybridIntegrator
from stickslip_ros.core.kernel.features import advance_features, Features, run_features
from stickslip_ros.core.model import (DIRECTIONS, FrictionLaw, LAW_NAMES, LAWS, MODELS,
                                      ParameterRange, Parameters, PhysicalParameters, RANGES,
                                      Scales)
from stickslip_ros.core.results import Event, Run, SAMPLE_FIELDS, Samples, Snapshot
from stickslip_ros.core.stability import (critical_damping, fastest_frequency, growth_rate,
                                          is_stable, natural_frequencies, sliding_eigenvalues,
                                          stability_boundary, trivial_solution)
from stickslip_ros.core.warmup import warm_up

__all__ = [
    'advance_features', 'critical_damping', 'DEFAULT_MAX_PHASES', 'DIRECTIONS', 'Displacement',
    'Disturbance', 'EnergyAudit', 'Event', 'fastest_frequency', 'Features', 'FrictionLaw',
    'from_info', 'growth_rate',
    'HybridIntegrator', 'Impulse', 'IntegrationError', 'is_stable', 'kinds', 'LAW_NAMES',
    'LAWS', 'MODE_NAMES', 'MODELS', 'natural_frequencies', 'ParameterChange',
    'ParameterRange', 'Parameters', 'Perturbation', 'PhysicalParameters', 'RANGES', 'Run',
    'run_features',
    'SAMPLE_FIELDS', 'Samples', 'Scales', 'Setpoint', 'simulate', 'SLIP_BACKWARD',
    'SLIP_FORWARD', 'sliding_eigenvalues', 'Snapshot', 'stability_boundary', 'STATE_LIMIT',
    'StateDiverged', 'STICK', 'Stop', 'trivial_solution', 'warm_up', 'Work', 'work_per_tau',
    'WorkLimitExceeded', 'WorkRate',
]

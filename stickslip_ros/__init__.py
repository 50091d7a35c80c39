"""
stickslip_ros: a friction test rig as a virtual ROS 2 device.

The public API, importable from here without ROS::

    from stickslip_ros import Parameters, simulate, Stop
    run = simulate(Parameters.paper(law='II'), tau_end=1000.0, disturbances=[Stop(tau=500.0)])

Names are resolved on first use, so ``import stickslip_ros`` stays cheap and a core module
never pulls in the session code (or rclpy) by being imported.  The layers are the
subpackages ``core`` (physics), ``rig`` (the device without ROS), ``sessions`` (MCAP),
``ros`` (the nodes) and ``studies`` (the paper's figures); see docs/architecture.md.
"""

import importlib

# name -> module that defines it
_PUBLIC = {
    'Parameters': 'stickslip_ros.core.model',
    'PhysicalParameters': 'stickslip_ros.core.model',
    'Scales': 'stickslip_ros.core.model',
    'FrictionLaw': 'stickslip_ros.core.model',
    'LAWS': 'stickslip_ros.core.model',
    'HybridIntegrator': 'stickslip_ros.core.integrator',
    'simulate': 'stickslip_ros.core.integrator',
    'Stop': 'stickslip_ros.core.integrator',
    'Impulse': 'stickslip_ros.core.integrator',
    'Displacement': 'stickslip_ros.core.integrator',
    'Setpoint': 'stickslip_ros.core.integrator',
    'Perturbation': 'stickslip_ros.core.integrator',
    'load_session': 'stickslip_ros.sessions.mcap_io',
    'info': 'stickslip_ros.sessions.mcap_io',
}

__all__ = sorted(_PUBLIC)


def __getattr__(name):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

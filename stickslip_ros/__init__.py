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
    'Parameters': 'stickslip_ros.core',
    'PhysicalParameters': 'stickslip_ros.core',
    'Scales': 'stickslip_ros.core',
    'FrictionLaw': 'stickslip_ros.core',
    'LAWS': 'stickslip_ros.core',
    'HybridIntegrator': 'stickslip_ros.core',
    'simulate': 'stickslip_ros.core',
    'Stop': 'stickslip_ros.core',
    'Impulse': 'stickslip_ros.core',
    'Displacement': 'stickslip_ros.core',
    'Setpoint': 'stickslip_ros.core',
    'Perturbation': 'stickslip_ros.core',
    'load_session': 'stickslip_ros.sessions',
    'info': 'stickslip_ros.sessions',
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

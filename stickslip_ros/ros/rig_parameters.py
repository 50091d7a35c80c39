"""
The rig node's ROS parameters: their table, descriptors, and how a set request is checked.

Every numeric parameter's range is its entry in the one table of
:data:`stickslip_ros.rig.ranges.RANGES` (the model's from :data:`stickslip_ros.core.RANGES`),
which the descriptor declares and :func:`candidate` enforces.

The parameter callbacks of :class:`stickslip_ros.ros.rig_node.RigNode` each do one job: the
pre-set callback completes a request (integers for floating-point parameters, the rho and D*
a named law implies) and builds its one :class:`Candidate`; the on-set callback accepts or
refuses that candidate with its reason; the post-set callback hands it to the rig.
"""

from dataclasses import dataclass, field
import math
from typing import Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from stickslip_ros.core import DIRECTIONS, LAW_NAMES, MODELS, Parameters, Perturbation
from stickslip_ros.rig.ranges import RANGES
from stickslip_ros.rig.units import SYSTEMS
from stickslip_ros.ros import rig_instruments

MODEL_FIELDS = tuple(Parameters().as_dict())
SCALE_FIELDS = ('m', 'k', 'R_S')
# Settings of the node that take effect without touching the model.
TIMING_FIELDS = ('tick_rate', 'real_time_factor')
PERTURBATION_FIELDS = ('perturbation_size', 'perturbation_seed')


def _range(name):
    # the bound the rig's one table gives (the model's: what it validates with), so that what
    # the descriptor shows is what the rig takes
    r = RANGES[name]
    return {'floating_point_range': [FloatingPointRange(from_value=float(r.lo),
                                                        to_value=float(r.hi), step=0.0)]}


def _irange(name):
    r = RANGES[name]
    return {'integer_range': [IntegerRange(from_value=int(r.lo), to_value=int(r.hi), step=1)]}


def _choice(options):
    return {'additional_constraints': 'one of: ' + ', '.join(options)}


_PAPER = Parameters.paper(law='II').as_dict()
# name: (default, description, descriptor extras).  Defaults are the paper's (section 4);
# config/rig.yaml states them again with units.
PARAMETERS = {
    # Scales of the dimensionless groups (section 3).  Read-only: they fix the meaning of
    # every published number and of the stamps, which must not change under a subscriber.
    'm': (1.0, 'mass m of the frictional device [kg]; omega0 = sqrt(k/m)',
          {**_range('m'), 'read_only': True}),
    'k': (1e4, 'coupling spring stiffness k [N/m]; omega0 = sqrt(k/m), X0 = R_S/k',
          {**_range('k'), 'read_only': True}),
    'R_S': (10.0, 'static friction threshold R_S [N]; forces are published in units of it '
                  'when units=dimensionless', {**_range('R_S'), 'read_only': True}),
    # Model: system, drive, friction (Parameters of stickslip_ros.core).
    'model': (_PAPER['model'], "'two_mass' (Fig. 2) or 'one_mass' (Fig. 12, M -> 0, "
                               'K -> inf); changing it restarts the run', _choice(MODELS)),
    'mu': (_PAPER['mu'], 'mass ratio mu = M/m [1]', _range('mu')),
    'sigma': (_PAPER['sigma'], 'stiffness ratio sigma = K/k [1]', _range('sigma')),
    'D': (_PAPER['D'], 'internal damping D = d/(2 m omega0) [1]', _range('D')),
    'v': (_PAPER['v'], 'initial drive velocity v = V/(X0 omega0) [1]; used at reset',
          _range('v')),
    'a': (_PAPER['a'], 'drive deceleration a = A/(X0 omega0^2) [1]; the drive velocity ramps '
                       'towards the setpoint at |a|', _range('a')),
    'u': (_PAPER['u'], 'harmonic permanent disturbance amplitude u = U/X0 [1], eq. (7)',
          _range('u')),
    'alpha': (_PAPER['alpha'], 'harmonic frequency ratio alpha = Omega/omega0 [1], eq. (7)',
              _range('alpha')),
    'setpoint': (_PAPER['setpoint'], 'target drive velocity [1, dimensionless]; also set by '
                                     'the ~/drive_setpoint topic (in the published units); '
                                     '~/reset puts it back to its start value',
                 _range('setpoint')),
    'law': (_PAPER['law'], "friction law: 'I'..'IV' set rho and D_star (section 2); 'custom' "
                           'takes them as given', _choice(LAW_NAMES)),
    'rho': (_PAPER['rho'], 'rho = R_D/R_S [1], dynamic friction at the origin (<= 1); '
                           "setting it alone makes the law 'custom'", _range('rho')),
    'D_star': (_PAPER['D_star'], 'friction slope D* = C/(2 m omega0) [1]; setting it alone '
                                 "makes the law 'custom'", _range('D_star')),
    'direction': (_PAPER['direction'], "'forward_only' (the paper's restriction, eqs. 8-9) or "
                                       "'bidirectional' (the sgn law of eq. 1)",
                  _choice(DIRECTIONS)),
    'perturbation_size': (0.0, 'size of the seeded tiny kick of all four state components '
                               'at reset (law III, Fig. 4); 0 for none; takes effect at reset',
                          _range('perturbation_size')),
    'perturbation_seed': (0, 'seed of that kick; takes effect at reset',
                          _irange('perturbation_seed')),
    # Real time and interfaces.
    'units': ('si', "units of the published values and of the inputs: 'si' (m, m/s, N) or "
                    "'dimensionless' (the paper's xi, xi', F); stamps are seconds either way",
              {**_choice(SYSTEMS), 'read_only': True}),
    'tick_rate': (1000.0, 'integration and publishing tick [Hz]', _range('tick_rate')),
    'real_time_factor': (1.0, 'simulated seconds per wall second', _range('real_time_factor')),
    'publish_clock': (True, 'publish the simulation time on /clock (for use_sim_time nodes)',
                      {}),
    'start_paused': (False, 'start paused (lockstep use through ~/step)', {'read_only': True}),
    'realtime_priority': (0, 'SCHED_FIFO priority of the tick thread (1-99, needs the '
                             'privilege); 0 keeps normal scheduling',
                          {**_irange('realtime_priority'), 'read_only': True}),
    'input_limit': (1e4, 'largest accepted magnitude of a topic input, dimensionless; larger '
                         'ones are rejected as absurd', _range('input_limit')),
    'record': (False, 'record the session to MCAP (also the ~/record service); reads false '
                      'whenever the recorder is not recording', {}),
    'record_path': ('', "MCAP file of the next recording; '' for sessions/<UTC timestamp>.mcap",
                    {}),
    'record_queue_size': (100000, 'messages the recorder may hold before it drops',
                          {**_irange('record_queue_size'), 'read_only': True}),
    # Foxglove WebSocket server (stickslip_ros.ros.foxglove_bridge); config/rig.yaml turns it on.
    'foxglove': (False, 'serve the topics, inputs, parameters and services to Foxglove over a '
                        'WebSocket (no authentication)', {'read_only': True}),
    'foxglove_host': ('127.0.0.1', 'address the Foxglove server binds; beyond the loopback '
                                   'interface anyone who reaches it can drive the rig',
                      {'read_only': True}),
    'foxglove_port': (8765, 'port of the Foxglove server; 0 picks a free one',
                      {**_irange('foxglove_port'), 'read_only': True}),
    # ros2_control's topic interface (stickslip_ros.rig.hardware): the joint names of its tag.
    'hw_drive_joint': ('drive', 'joint of the drive on ~/hw/joint_commands (its velocity is the '
                                'drive setpoint) and ~/hw/joint_states', {'read_only': True}),
    'hw_slider_joint': ('slider', 'joint of mass m on ~/hw/joint_states (states only)',
                        {'read_only': True}),
    # The drive's actuator limits (stickslip_ros.rig.limits), dimensionless as a and setpoint.
    'drive_velocity_limit': (0.0, 'largest |drive velocity| [1]; a topic setpoint beyond it is '
                                  'limited to it (its event says so); 0: none',
                             _range('drive_velocity_limit')),
    'drive_acceleration_limit': (0.0, 'largest |drive acceleration| [1]; the drive ramps at '
                                      'exactly |a|, so an a beyond it is refused; 0: none',
                                 _range('drive_acceleration_limit')),
    # The instruments (stickslip_ros.ros.rig_instruments): all off by default.
    **rig_instruments.PARAMETERS,
}


def descriptors():
    """Return (name, default, ParameterDescriptor) of every parameter, in table order."""
    for name, (default, description, extras) in PARAMETERS.items():
        yield name, default, ParameterDescriptor(name=name, description=description, **extras)


_TYPE_NAMES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


def _type_name(value):
    return _TYPE_NAMES.get(type(value), type(value).__name__)


def _range_of(extras):
    for key in ('floating_point_range', 'integer_range'):
        if key in extras:
            return extras[key][0]
    return None


def descriptor_reason(parameter: Parameter) -> Optional[str]:
    """
    Return why rclpy's descriptor check will refuse ``parameter``, or None.

    The same checks rclpy makes before the node's own validation (type, read-only, range),
    made here too so that such a refusal is counted and logged like any other.  rclpy takes a
    double within its relative tolerance (``Node.PARAM_REL_TOL``) of a bound: such a value
    passes here too, and :func:`candidate` refuses it against the exact bound.
    """
    declared = PARAMETERS.get(parameter.name)
    if declared is None:
        return None
    default, _, extras = declared
    value = parameter.value
    if extras.get('read_only'):
        return f'{parameter.name} is read-only'
    if type(value) is not type(default):
        return (f'{parameter.name} must be of type {_type_name(default)}, got '
                f'{_type_name(value)} {value!r}')
    r = _range_of(extras)
    if r is not None and not (r.from_value <= value <= r.to_value):
        on_edge = isinstance(value, float) and any(
            math.isclose(value, bound, rel_tol=Node.PARAM_REL_TOL)
            for bound in (r.from_value, r.to_value))
        if not on_edge:
            return range_reason(parameter.name, value, r)
    return None


def range_reason(name: str, value, r) -> str:
    """Return the refusal of ``value`` outside the range ``r`` of parameter ``name``."""
    return f'{name} = {value!r} is out of range [{r.from_value:g}, {r.to_value:g}]'


def complete(parameters: list, current: Parameters) -> list:
    """
    Return the request as it will be set: doubles for integers, the implied law, rho and D*.

    Naming a law I-IV sets rho and D* from its preset; naming rho or D* alone makes the law
    'custom' (:meth:`stickslip_ros.core.Parameters.replace`).  The implied changes are added
    so that the ROS parameters always show what the rig uses; a request that names a law and
    a conflicting rho or D* is left as it is, for the validation to refuse.
    """
    out = []
    for p in parameters:
        declared = PARAMETERS.get(p.name)
        if (declared is not None and isinstance(declared[0], float)
                and p.type_ == Parameter.Type.INTEGER):
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        out.append(p)
    changes = {p.name: p.value for p in out if p.name in MODEL_FIELDS}
    if changes:
        try:
            candidate = current.replace(**changes)
        except (TypeError, ValueError):
            return out   # the validation refuses it with the reason
        for name in ('law', 'rho', 'D_star'):
            value = getattr(candidate, name)
            if name not in changes and value != getattr(current, name):
                out.append(Parameter(name, value=value))
    return out


@dataclass
class Candidate:
    """What one set request changes: the model, the node's settings, the perturbation."""

    params: Parameters
    names: tuple = ()
    settings: dict = field(default_factory=dict)   # name -> value, the node's own parameters
    perturbation: Optional[Perturbation] = None
    perturbation_changed: bool = False

    @property
    def model_changed(self) -> bool:
        """Return whether the request names a model parameter."""
        return any(n in MODEL_FIELDS for n in self.names)


def perturbation_of(size: float, seed: int) -> Optional[Perturbation]:
    """Return the perturbation of the parameters perturbation_size and _seed (None for 0)."""
    return Perturbation(size=float(size), seed=int(seed)) if size else None


def candidate(parameters: list, current: Parameters, value_of) -> Candidate:
    """
    Return the candidate of a (completed) request; ValueError with the reason if invalid.

    ``value_of(name)`` gives a parameter's value in force (for the one of a pair that the
    request leaves alone, e.g. the perturbation's seed when only its size changes).
    """
    model_changes, settings = {}, {}
    for p in parameters:
        if p.name not in PARAMETERS:
            continue   # qos_overrides.*, use_sim_time: rclpy's own
        value = p.value
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f'{p.name} must be finite, got {value!r}')
        r = _range_of(PARAMETERS[p.name][2])
        if r is not None and not (r.from_value <= value <= r.to_value):
            raise ValueError(range_reason(p.name, value, r))   # the exact bound, no tolerance
        if p.name in MODEL_FIELDS:
            model_changes[p.name] = value
        else:
            settings[p.name] = value
    try:
        # a named law with a conflicting rho or D* is refused here (Parameters says why)
        params = current.replace(**model_changes).validate() if model_changes else current
    except TypeError as exc:
        raise ValueError(str(exc)) from None
    if 'record_path' in settings and not isinstance(settings['record_path'], str):
        raise ValueError('record_path must be a string')
    result = Candidate(params=params, names=tuple(p.name for p in parameters),
                       settings=settings)
    if any(n in settings for n in PERTURBATION_FIELDS):
        result.perturbation = perturbation_of(*(settings.get(n, value_of(n))
                                                for n in PERTURBATION_FIELDS))
        result.perturbation_changed = True
    return result

"""
The one table of parameter ranges (stickslip_ros.rig.ranges): what the rig node declares.

The table holds the model's ranges (stickslip_ros.core.RANGES) and the rig's own settings; the
node's descriptors and its refusals take their bounds from it, and so does the sweep's check
(test_sweep_axes.py).  A child process that narrows and widens entries of the model's table
before anything reads it shows the node and the sweep follow the table, not copies of it.
"""

import json
import subprocess
import sys

from stickslip_ros.core import Parameters, RANGES as MODEL_RANGES
from stickslip_ros.rig.ranges import RANGES
from stickslip_ros.ros import rig_instruments
from stickslip_ros.ros.rig_parameters import candidate, descriptors, PARAMETERS

TIMEOUT = 120.0      # hang guard of the child


def declared_ranges():
    """Return {name: (from, to)} of every parameter the node declares with a range."""
    out = {}
    for name, _, descriptor in descriptors():
        for r in list(descriptor.floating_point_range) + list(descriptor.integer_range):
            out[name] = (r.from_value, r.to_value)
    return out


def test_the_table_holds_the_models_ranges_unchanged():
    assert {name: RANGES[name] for name in MODEL_RANGES} == MODEL_RANGES


def test_the_node_declares_exactly_the_tables_ranges():
    # the instruments' settings have a table of their own (stickslip_ros.ros.rig_instruments)
    declared = {name: r for name, r in declared_ranges().items()
                if name not in rig_instruments.PARAMETERS}
    assert declared == {name: (r.lo, r.hi) for name, r in RANGES.items()}
    # spot checks against the values written out: the paper's model groups, the node's own
    assert declared['D'] == (0.0, 100.0) and declared['a'] == (-1e3, 0.0)
    assert declared['tick_rate'] == (1.0, 5000.0) and declared['foxglove_port'] == (0, 65535)
    # the drive's limits reach as far as the model's drive velocity and deceleration do
    assert declared['drive_velocity_limit'] == (0.0, 1e4)
    assert declared['drive_acceleration_limit'] == (0.0, 1e3)


def test_an_integer_setting_is_declared_with_an_integer_range():
    for name, (default, _, extras) in PARAMETERS.items():
        if name in RANGES:
            kind = 'integer_range' if isinstance(default, int) else 'floating_point_range'
            assert kind in extras, name


CHILD = """
import json
from stickslip_ros.core import model, ParameterRange
# before anything reads the table: D narrowed, v widened
model.RANGES['D'] = ParameterRange(0.0, 0.5, 'internal damping, narrowed')
model.RANGES['v'] = ParameterRange(-1e4, 2e4, 'initial drive velocity, widened')
import numpy as np
from rclpy.parameter import Parameter
from stickslip_ros.core import Parameters
from stickslip_ros.ros.rig_parameters import candidate, descriptors
from stickslip_ros.studies.sweep import check_grid, SweepError


def declared(name):
    for n, _, d in descriptors():
        if n == name:
            r = d.floating_point_range[0]
            return [r.from_value, r.to_value]


def node_takes(name, value):
    try:
        candidate([Parameter(name, value=value)], Parameters(), lambda n: 0.0)
    except ValueError as exc:
        return str(exc)
    return True


def sweep_takes(name, value):
    try:
        check_grid([name], [np.array([value])])
    except SweepError as exc:
        return str(exc)
    return True


print(json.dumps({
    'D': declared('D'), 'v': declared('v'),
    'drive_velocity_limit': declared('drive_velocity_limit'),
    'node D 0.5': node_takes('D', 0.5), 'node D 0.6': node_takes('D', 0.6),
    'sweep D 0.5': sweep_takes('D', 0.5), 'sweep D 0.6': sweep_takes('D', 0.6),
    'sweep eta0 1.5e4': sweep_takes('eta0', 1.5e4), 'sweep eta0 2.5e4': sweep_takes('eta0', 2.5e4),
}))
"""


def test_a_range_changed_in_the_table_is_what_the_node_declares_and_the_sweep_takes():
    proc = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True,
                          timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got['D'] == [0.0, 0.5] and got['v'] == [-1e4, 2e4]
    assert got['drive_velocity_limit'] == [0.0, 2e4]
    assert got['node D 0.5'] is True
    assert got['node D 0.6'] == 'D = 0.6 is out of range [0, 0.5]'
    assert got['sweep D 0.5'] is True
    assert got['sweep D 0.6'] == 'D (internal damping, narrowed) must lie in [0, 0.5], got 0.6'
    # eta0' is a mean drive velocity: it reaches as far as v does
    assert got['sweep eta0 1.5e4'] is True
    assert 'must lie in [0, 20000], got 25000' in got['sweep eta0 2.5e4']


def test_the_shipped_table_refuses_what_the_narrowed_one_took():
    # the same requests against the shipped table, for contrast: D 0.6 is within [0, 100]
    from rclpy.parameter import Parameter
    result = candidate([Parameter('D', value=0.6)], Parameters(), lambda n: 0.0)
    assert result.params.D == 0.6

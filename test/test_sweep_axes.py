"""
The sweep's axes (stickslip_ros.studies.sweep): the ranges of the one table, and what it refuses.

The model's parameters take the range the model validates with (stickslip_ros.core.RANGES, the
one the rig node declares, test_parameter_ranges.py); eta0' takes the drive velocity's.
"""

import math

import numpy as np
import pytest

from stickslip_ros.core import RANGES
from stickslip_ros.studies.sweep import AXES, check_grid, PARAMETERS, SweepError


def refusal(name, value):
    with pytest.raises(SweepError) as error:
        check_grid([name], [np.array([value])])
    return str(error.value)


def test_the_axes_are_the_tables_ranges():
    assert PARAMETERS == ('D', 'D_star', 'a', 'u', 'alpha', 'eta0')
    for name in ('D', 'D_star', 'a', 'u', 'alpha'):
        assert AXES[name] == RANGES[name], name
    assert (AXES['eta0'].lo, AXES['eta0'].hi) == (0.0, RANGES['v'].hi)


@pytest.mark.parametrize('name', ['D', 'D_star', 'u', 'alpha'])
def test_each_bound_of_the_range_is_taken_and_just_beyond_it_refused(name):
    lo, hi = RANGES[name].lo, RANGES[name].hi
    check_grid([name], [np.array([lo, hi])])
    for beyond in (np.nextafter(lo, -math.inf), np.nextafter(hi, math.inf)):
        assert f'must lie in [{lo:g}, {hi:g}]' in refusal(name, beyond)


def test_the_written_out_ranges():
    # the paper's groups (section 3) with the bounds the model validates: D in [0, 100], ...
    assert refusal('D', 200.0) == ('D (internal damping d/(2 m omega0)) must lie in [0, 100], '
                                   'got 200')
    assert 'must lie in [-100, 100], got -101' in refusal('D_star', -101.0)
    assert 'must lie in [-1000, 0], got -1001' in refusal('a', -1001.0)
    assert 'must lie in [0, 10000], got 10001' in refusal('eta0', 10001.0)


def test_a_and_eta0_exclude_the_bound_that_has_no_run():
    # v = -a tau_s: a = 0 has no drive stop; eta0' = 0 is the drive's own stop
    assert refusal('a', 0.0) == 'a must be < 0 (a decelerating drive, eq. 7), got 0'
    assert refusal('eta0', 0.0) == ("eta0 must be > 0 (the mean drive velocity eta0' of the "
                                    'stop), got 0')
    check_grid(['a', 'eta0'], [np.array([-1e3, -1e-3]), np.array([1e-3, 1e4])])

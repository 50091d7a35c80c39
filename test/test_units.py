# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Units of the rig's topics and the checks on external input (stickslip_ros.rig.units)."""

import math

import pytest

from stickslip_ros.core import Scales
from stickslip_ros.rig.units import check_value, Units

# The default rig: m = 1 kg, k = 1e4 N/m, R_S = 10 N: omega0 = 100 rad/s, X0 = 1 mm.
RIG = Scales(m=1.0, k=1e4, R_S=10.0)


def test_si_units_follow_the_papers_scaling():
    u = Units(RIG, 'si')
    # x = xi X0, x_dot = xi' X0 omega0, R = F R_S, t = tau / omega0 (section 3)
    assert u.position(2.0) == pytest.approx(2e-3)
    assert u.velocity(0.3 * math.pi) == pytest.approx(0.3 * math.pi * 0.1)
    assert u.force(-0.75) == pytest.approx(-7.5)
    assert u.seconds(300 * math.pi) == pytest.approx(3 * math.pi)
    assert u.labels == ('m', 'm/s', 'N')


def test_inputs_convert_back_to_dimensionless():
    u = Units(Scales(m=2.0, k=50.0, R_S=3.0), 'si')
    for xi in (-3.5, 0.0, 1e-4, 42.0):
        assert u.to_position(u.position(xi)) == pytest.approx(xi)
        assert u.to_velocity(u.velocity(xi)) == pytest.approx(xi)


def test_dimensionless_units_pass_values_through_but_stamps_stay_seconds():
    u = Units(RIG, 'dimensionless')
    assert (u.position(1.5), u.velocity(1.5), u.force(1.5)) == (1.5, 1.5, 1.5)
    assert u.to_velocity(0.2) == 0.2
    assert u.stamp_ns(100.0) == 1_000_000_000    # tau = 100 is one second at omega0 = 100


def test_unknown_unit_system_is_refused():
    with pytest.raises(ValueError, match='units'):
        Units(RIG, 'imperial')


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf, 1e7, -1e7, 'x', None, True])
def test_bad_input_values_are_named(value):
    reason = check_value('impulse.y', value, limit=1e6)
    assert reason is not None and 'impulse.y' in reason


def test_good_input_values_pass():
    assert check_value('setpoint', -2.5, limit=1e6) is None
    # the limit itself is taken, the next float beyond it refused with the name and the limit
    assert check_value('y', -10.0, limit=10.0) is None
    reason = check_value('y', math.nextafter(-10.0, -math.inf), limit=10.0)
    assert reason is not None and reason.startswith('y = ') and 'limit 10.0' in reason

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

"""
Units of the rig's inputs and outputs, and checks on external input.

No ROS in here.  The paper (section 3) scales time by omega0 = sqrt(k/m)
(tau = omega0 t), lengths by the static spring compression X0 = R_S/k
(xi = x/X0) and forces by the static threshold R_S.  The rig node publishes
either those dimensionless numbers or SI values; stamps are always the
simulation time t = tau/omega0 in seconds.
"""

import math

SYSTEMS = ('si', 'dimensionless')


class Units:
    """
    Conversion between the paper's dimensionless quantities and published values.

    ``scales`` is a :class:`stickslip_ros.core.model.Scales` (anything with
    ``omega0``, ``X0`` and ``R_S``); ``system`` is 'si' or 'dimensionless'.
    """

    def __init__(self, scales, system='si'):
        if system not in SYSTEMS:
            raise ValueError(f'units must be one of {SYSTEMS}, got {system!r}')
        self.omega0 = float(scales.omega0)
        self.x0 = float(scales.X0)
        self.r_s = float(scales.R_S)
        for name, value in (('omega0', self.omega0), ('X0', self.x0), ('R_S', self.r_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')
        self.system = system
        si = system == 'si'
        self._length = self.x0 if si else 1.0                 # xi = x / X0
        self._speed = self.x0 * self.omega0 if si else 1.0    # xi' = x_dot / (X0 omega0)
        self._force = self.r_s if si else 1.0                 # F = R / R_S

    @property
    def labels(self):
        """Return the unit names of position, velocity and force."""
        if self.system == 'si':
            return ('m', 'm/s', 'N')
        return ('1', '1', '1')

    def label(self, kind):
        """Return the unit name of 'position', 'velocity' or 'force'."""
        return self.labels[('position', 'velocity', 'force').index(kind)]

    def position(self, xi):
        """Return the published value of a dimensionless position."""
        return xi * self._length

    def velocity(self, xi_dot):
        """Return the published value of a dimensionless velocity, d xi / d tau."""
        return xi_dot * self._speed

    def force(self, f):
        """Return the published value of a dimensionless force, in multiples of R_S."""
        return f * self._force

    def to_position(self, x):
        """Return the dimensionless position of a value in the published units."""
        return x / self._length

    def to_velocity(self, x_dot):
        """Return the dimensionless velocity of a value in the published units."""
        return x_dot / self._speed

    def seconds(self, tau):
        """Return the simulation time t = tau / omega0 in seconds."""
        return tau / self.omega0

    def stamp_ns(self, tau):
        """Return the simulation time in integer nanoseconds (stamps and /clock)."""
        return round(tau * 1e9 / self.omega0)


def check_value(name, value, limit):
    """
    Return why an external input value is unacceptable, or None if it is fine.

    ``value`` is dimensionless; ``limit`` bounds its magnitude (absurd inputs,
    for example a unit mix-up by a factor 1e6, are refused rather than applied).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f'{name} is not a number: {value!r}'
    if not math.isfinite(value):
        return f'{name} is not finite: {value!r}'
    if abs(value) > limit:
        return f'{name} = {value!r} exceeds the input limit {limit!r} (dimensionless)'
    return None

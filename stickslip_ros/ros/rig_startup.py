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
The rig node's start: its parameters read once and checked, the device's start said.

:func:`configure` turns the declared parameters into what the rig runs with (a
:class:`RigSetup`: the model, its scales and units, the tick step, the instruments, the joints,
the :class:`~stickslip_ros.ros.rig_firmware.RigConfig` the device builds its controller
from), or refuses with a :class:`StartupError` of one line.  No tick has run yet.
"""

from dataclasses import dataclass
import threading
from typing import Callable, Optional

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from stickslip_ros.core import Parameters, Scales
from stickslip_ros.rig import limits, messages
from stickslip_ros.rig.controller import realtime_reason
from stickslip_ros.rig.hardware import Joints
from stickslip_ros.rig.measurement import Measurement
from stickslip_ros.rig.ticks import tick_dtau
from stickslip_ros.rig.units import Units
from stickslip_ros.ros import rig_instruments, rig_parameters as rp
from stickslip_ros.ros.rig_firmware import RigConfig

COMPILE_NOTICE_S = 2.0     # a core not ready by then is compiling: say so
INPUT_SHARE = 0.3          # share of a tick's period for applying inputs


class StartupError(Exception):
    """A parameter the rig cannot start with (one line: the parameter and the reason)."""


def qos_profile(kind):
    """
    Return a new rclpy QoS profile for a topic class (``stickslip_ros.rig.messages.QOS``).

    A new profile per endpoint: QoS overrides modify it.
    """
    qos = messages.QOS[kind]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
                      reliability=ReliabilityPolicy.get_from_short_key(qos.reliability),
                      durability=DurabilityPolicy.get_from_short_key(qos.durability))


@dataclass
class RigSetup:
    """What the rig starts with; ``ready``: seconds the compiled core took (None: numpy)."""

    params: Parameters
    scales: Scales
    units: Units
    joints: Joints
    config: RigConfig       # what the device builds its controller from


def configure(value: Callable[[str], object], info: Callable[[str], None]) -> RigSetup:
    """
    Return the RigSetup of the parameter values ``value(name)``, or raise StartupError.

    ``info(text)`` is told when the core is being compiled (it takes a while).
    """
    try:
        params = Parameters.from_dict({n: value(n) for n in rp.MODEL_FIELDS}).validate()
        scales = Scales(*(value(n) for n in rp.SCALE_FIELDS))
        units = Units(scales, value('units'))
        dtau = tick_dtau(scales.omega0, value('real_time_factor'), value('tick_rate'))
        instruments = Measurement(units, value(rig_instruments.SEED),
                                  rig_instruments.specs(value))
    except (TypeError, ValueError) as exc:
        raise StartupError(str(exc)) from None
    joints = Joints(value('hw_drive_joint'), value('hw_slider_joint'))
    reason = (joints.refusal() or limits.reason({}, params, value)
              or realtime_reason(params, dtau * value('tick_rate')))
    if reason:
        raise StartupError(reason)
    options = {
        'perturbation': rp.perturbation_of(value('perturbation_size'),
                                           value('perturbation_seed')),
        'paused': value('start_paused'), 'input_limit': value('input_limit'),
        'input_share': INPUT_SHARE, 'publish_clock': value('publish_clock'),
        'instruments': instruments, 'velocity_limit': value(limits.VELOCITY_LIMIT),
        'acceleration_limit': value(limits.ACCELERATION_LIMIT)}
    config = RigConfig(params, dtau, value('tick_rate'), units, joints, options,
                       priority=value('realtime_priority'))
    return RigSetup(params, scales, units, joints, config)


def saying_so(start: Callable[[], dict], info: Callable[[str], None]) -> dict:
    """
    Return ``start()``, the device's start-up report; ``info`` is told if it compiles the core.

    Loading the compiled core from its disk cache takes well under COMPILE_NOTICE_S; past it,
    the core is being compiled (no tick compiles: the device has it ready before its first).
    """
    notice = threading.Timer(COMPILE_NOTICE_S, lambda: info(
        'compiling the core with numba: once per install, about half a minute; later '
        'starts load it from disk'))
    notice.daemon = True
    notice.start()
    try:
        return start()
    finally:
        notice.cancel()


def running_line(setup: RigSetup, value: Callable[[str], object],
                 ready: Optional[float]) -> str:
    """Return the log line that says the rig runs, and with what."""
    p, s = setup.params, setup.scales
    return (f'rig running: law {p.law} (rho={p.rho}, D*={p.D_star}), mu={p.mu}, '
            f'sigma={p.sigma}, D={p.D}, v={p.v:.6g}, a={p.a}, u={p.u}, alpha={p.alpha}; '
            f'omega0={s.omega0:.6g} rad/s, X0={s.X0:.6g} m; {value("tick_rate"):g} Hz ticks, '
            f'real_time_factor {value("real_time_factor"):g}, units {setup.units.system}'
            + (', paused' if setup.config.options['paused'] else '')
            + (f'; compiled core ready in {ready:.2f} s' if ready is not None
               else '; numpy core (numba not available)'))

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
The rig's firmware: what the device process (:mod:`stickslip_ros.rig.device`) runs.

No rclpy in here: the device's interpreter ticks the controller, builds and serializes each
tick's messages (:class:`stickslip_ros.ros.rig_fanout.TickFanout`) and hands the bytes to its
driver over the link, while the driver alone talks to DDS.  :class:`RigConfig` is what the
driver hands the device: the controller's arguments, the units and the joints, picklable.

The device's items to the driver: ``tick`` ``(index, tau, [(topic name, CDR bytes), ...],
applied, event kinds)`` for the topics the driver reads (``read``; ``applied``: the tick's
(Source, tau) pairs), and ``log`` lines, the narration of each tick's events among them.
Calls: ``start()`` (the first tick; the device waits for it), ``read(names)`` (None: every
topic), ``step()``, ``pause(bool)``, ``reset()`` (its
answer: tau and the start setpoint), each answered after its tick's items,
``set_input_limit(limit)``, ``status()``, ``stats()`` (the tick loop's TickSummary since
its start) and ``diagnostics()``.
"""

from dataclasses import dataclass, field
import sys
from typing import Optional

from stickslip_ros.core import Parameters, Setpoint, warm_up
from stickslip_ros.rig import link as wire
from stickslip_ros.rig.controller import RigController
from stickslip_ros.rig.hardware import Joints
from stickslip_ros.rig.inputs import Disturb, Pause, Reset
from stickslip_ros.rig.messages import MessageBuilder
from stickslip_ros.rig.units import Units
from stickslip_ros.ros.rig_fanout import LogSink, OUTPUTS, TickFanout

NAMES = {t.name: t for t in OUTPUTS}
BUSY_S = 0.5        # longest a call waits for the tick that holds the rig


class RigBusy(Exception):
    """A tick has held the rig too long for a call to tick it (the call may be tried again)."""


@dataclass
class RigConfig:
    """The controller's arguments (``options``: its keywords), the units and the joints."""

    params: Parameters
    dtau: float
    tick_rate: float
    units: Units
    joints: Joints
    options: dict = field(default_factory=dict)
    priority: int = 0

    def controller(self) -> RigController:
        """Return a new RigController of this configuration."""
        return RigController(self.params, self.dtau, self.tick_rate, **self.options)


class LinkSink:
    """The tick sink of the device: a tick's bytes to the driver (the topics it reads)."""

    def __init__(self, device):
        self._out = device.out
        self.topics: Optional[frozenset] = frozenset()

    def read(self, result):
        """Return the topics the driver reads (None: all)."""
        return self.topics

    def tick(self, result, wire_items: list) -> None:
        """Queue the tick's bytes for the driver (a tick's state may be dropped, events not)."""
        self._out.put(wire.TICK, (result.index, result.tau,
                                  [(w.topic.name, w.data) for w in wire_items],
                                  result.applied, [e.kind for e in result.events]),
                      keep=bool(result.events))

    def publish(self, wire_items: list, tau: float) -> None:
        """Nothing: what is made between ticks is the driver's."""

    def close(self, between_ticks: bool = True) -> None:
        """Nothing to close."""


class RigFirmware:
    """The rig's controller and its tick's messages, in the device."""

    # The driver has the ticks start (``start``) once its recording and readers are set up:
    # a recording then holds every tick from the first (instruments' state depends on them).
    starts_ticking = False

    def __init__(self, config: RigConfig, device):
        ready = warm_up()
        self._device = device
        self.controller = config.controller()
        self.priority = config.priority
        self._link = LinkSink(device)
        self._fanout = TickFanout(
            self.controller, MessageBuilder(config.units, config.joints),
            [self._link, LogSink(config.units, self._log_lines)], retime=lambda rate: None)
        self.ready = {'core_ready_s': ready, 'rclpy_imported': 'rclpy' in sys.modules}

    def _log_lines(self, lines) -> None:
        for level, text in lines:
            self._device.log(level, text)

    def on_tick(self, result) -> None:
        """Build the tick's messages and queue them (the LinkSink); nothing else to return."""
        self._fanout.on_tick(result)

    def submit(self, items: list) -> None:
        """Queue the driver's inputs for the next tick, in order."""
        for item in items:
            self.controller.submit(item)

    def submit_inputs(self, items: list) -> None:
        """Queue the input process's inputs; tell the driver of each setpoint, to show it."""
        for item in items:
            self.controller.submit(item)
            if isinstance(item, Disturb) and isinstance(item.disturbance, Setpoint):
                self._device.out.put(wire.SETPOINT, item.disturbance.velocity)

    def count(self, increments: dict) -> None:
        """Add the input process's counts (inputs malformed, lost in transport)."""
        self.controller.counts.update(increments)

    def call(self, name: str, args: tuple):
        """Carry out one of the calls of the module docstring."""
        return getattr(self, '_call_' + name)(*args)

    def _tick_now(self, steps: int = 0, while_paused: bool = False):
        """Tick now for a call; RigBusy if a tick holds the rig for over BUSY_S."""
        lock = self.controller.lock
        if not lock.acquire(timeout=BUSY_S):
            raise RigBusy(f'rig busy: a tick has held it for over {BUSY_S} seconds; try again')
        try:
            result = self.controller.tick(steps, while_paused=while_paused, all_queued=True)
            self._device.emit(result)
        finally:
            lock.release()
        return result

    def _call_start(self) -> None:
        self._device.loop.start()

    def _call_set_input_limit(self, limit: float) -> None:
        self.controller.input_limit = float(limit)

    def _call_read(self, names) -> None:
        self._link.topics = None if names is None else frozenset(NAMES[n] for n in names)

    def _call_step(self):
        if not self.controller.paused:
            return False, 'not paused: ~/step advances one tick only while paused'
        result = self._tick_now(1, while_paused=True)
        return result.snapshot is not None, result.tau

    def _call_pause(self, paused: bool):
        self.controller.submit(Pause(bool(paused)))
        result = self._tick_now()
        return self.controller.paused == paused, result.tau

    def _call_reset(self):
        runs = self.controller.runs
        self.controller.submit(Reset())
        result = self._tick_now()
        return self.controller.runs > runs, (result.tau, self.controller.start_setpoint)

    def _call_stats(self):
        loop = self._device.loop
        return loop.stats.total() if loop is not None else None

    def _call_diagnostics(self) -> dict:
        """Return what /diagnostics reports of the device, its window of ticks restarted."""
        controller, loop = self.controller, self._device.loop
        snapshot = self._fanout.last_snapshot
        return {'window': loop.stats.window(), 'total': loop.stats.total(),
                'last_tick_ns': loop.last_tick_ns, 'tau_advanced': controller.tau_advanced,
                'tick_rate': controller.tick_rate, 'paused': controller.paused,
                'tau': controller.tau, 'stick_count': controller.stick_count,
                'queued': controller.queued, 'fault': controller.fault,
                'mode': snapshot.mode if snapshot is not None else None,
                'counts': dict(controller.counts), 'items_dropped': self._device.out.dropped}

    def _call_status(self) -> dict:
        controller, loop = self.controller, self._device.loop
        topics = self._link.topics
        return {'read': None if topics is None else sorted(t.name for t in topics),
                'tau': controller.tau, 'paused': controller.paused,
                'params': controller.params.as_dict(),
                'counts': dict(controller.counts), 'fault': controller.fault,
                'ticks': loop.stats.total().ticks if loop is not None else 0}

    def close(self) -> dict:
        """Return the controller's counts."""
        return dict(self.controller.counts)


def firmware(config: RigConfig, device) -> RigFirmware:
    """Return a RigFirmware of ``config`` for ``device`` (the name the driver hands on)."""
    return RigFirmware(config, device)

"""
The rig's firmware with the faults a test makes, run in the device process.

:class:`FaultyFirmware` is :class:`stickslip_ros.ros.rig_firmware.RigFirmware` with calls a
test uses to hold the rig as a long tick would (``hold``, ``release``), to stop its ticks
(``stop_ticks``), to set a controller attribute (``set``) and to read its law (``law``).
With the environment variable ``STUCK_FLAG`` naming a file, each tick sticks once that file
exists (it sleeps 600 s holding the rig, as a stiff integration would); the first to stick
writes the file ``<flag>.stuck``.  A test selects it with ``rig_node.FIRMWARE = NAME``.
"""

import os
from pathlib import Path
import threading
import time

from stickslip_ros.ros.rig_firmware import RigFirmware

NAME = 'rig_test_firmware:FaultyFirmware'
STUCK_FLAG = 'STICKSLIP_TEST_STUCK_FLAG'


class FaultyFirmware(RigFirmware):
    """The rig's firmware, and calls that make faults."""

    def __init__(self, config, device):
        super().__init__(config, device)
        self._release = threading.Event()
        flag = os.environ.get(STUCK_FLAG)
        if flag:
            self._stick_once(flag)

    def _stick_once(self, flag):
        advance, marker = self.controller._advance, Path(flag + '.stuck')

        def stuck_once_told(target, result):
            if os.path.exists(flag):
                marker.write_text('')
                time.sleep(600)
            return advance(target, result)
        self.controller._advance = stuck_once_told

    def _call_hold(self):
        """Hold the rig (its lock) until ``release``; return once it is held."""
        held = threading.Event()

        def hold():
            with self.controller.lock:
                held.set()
                self._release.wait(60.0)
        threading.Thread(target=hold, daemon=True).start()
        return held.wait(10.0)

    def _call_release(self):
        self._release.set()

    def _call_stop_ticks(self):
        return self._device.loop.stop(timeout=10.0)

    def _call_set(self, name, value):
        setattr(self.controller, name, value)

    def _call_law(self):
        return self.controller.params.law, self.controller.fault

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
The console scripts ``rig``, ``replay`` and ``rigctl`` (setup.py's entry points).

Each imports its module (rclpy, numpy, the message packages: a while) inside the handling of
Ctrl-C, so that a Ctrl-C while the command starts is one line and exit code 130, as it is
later; this module itself imports nothing that takes time.
"""

import importlib
import sys

EXIT_INTERRUPTED = 130      # 128 + SIGINT, as a shell reports it


def _start(module: str, prog: str) -> int:
    try:
        return importlib.import_module(module).main()
    except KeyboardInterrupt:
        print(f'{prog}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


def rig() -> int:
    """Run ``stickslip_ros.ros.rig_main.main``."""
    return _start('stickslip_ros.ros.rig_main', 'rig')


def replay() -> int:
    """Run ``stickslip_ros.ros.replay.main``."""
    return _start('stickslip_ros.ros.replay', 'replay')


def rigctl() -> int:
    """Run ``stickslip_ros.ros.rigctl.main``."""
    return _start('stickslip_ros.ros.rigctl', 'rigctl')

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
A Ctrl-C while a command starts (inside an import) is one line on stderr and exit code 130.

Each console script of setup.py is run as pip's wrapper runs it (import the entry point, call
it) in a child whose ``sitecustomize`` raises SIGINT when a chosen module is first imported:
the Ctrl-C arrives inside that import, every time, with no race.
"""

import os
from pathlib import Path
import re
import subprocess
import sys

import pytest

# The rig, replay and rigctl commands start rclpy in their child process.
pytestmark = pytest.mark.ros

REPO_ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 120.0          # hang guard of a child
SITECUSTOMIZE = '''\
import os
import signal
import sys

signal.signal(signal.SIGINT, signal.default_int_handler)   # a terminal's Ctrl-C


class _CtrlC:
    """Raise SIGINT when the module named by STICKSLIP_TEST_SIGINT_AT is first imported."""

    def find_spec(self, name, path=None, target=None):
        if name == os.environ['STICKSLIP_TEST_SIGINT_AT']:
            sys.meta_path.remove(self)
            signal.raise_signal(signal.SIGINT)
        return None


sys.meta_path.insert(0, _CtrlC())
'''


def console_scripts():
    """Return name -> (module, function) of setup.py's console_scripts."""
    text = (REPO_ROOT / 'setup.py').read_text()
    return {name: (module, function) for name, module, function in
            re.findall(r"'(\w+) = ([\w.]+):(\w+)'", text)}


def test_every_console_script_is_covered():
    assert set(console_scripts()) == {'rig', 'replay', 'rigctl', 'stickslip'}


@pytest.mark.parametrize('script, args, module', [
    ('stickslip', ['info', 'missing.mcap'], 'yaml'),
    ('stickslip', ['info', 'missing.mcap'], 'numpy'),
    ('stickslip', ['info', 'missing.mcap'], 'mcap'),
    ('stickslip', ['stability', '--out', 'out'], 'matplotlib'),
    ('replay', ['missing.mcap'], 'rclpy'),
    ('replay', ['missing.mcap'], 'numpy'),
    ('rigctl', ['get', 'rho'], 'rclpy'),
    ('rigctl', ['get', 'rho'], 'rich'),
    ('rig', [], 'rclpy'),
    ('rig', [], 'numpy'),
])
def test_a_ctrl_c_inside_a_start_up_import_is_one_line_and_exit_130(
        tmp_path, script, args, module):
    (tmp_path / 'sitecustomize.py').write_text(SITECUSTOMIZE)
    entry_module, function = console_scripts()[script]
    wrapper = f'import sys; from {entry_module} import {function}; sys.exit({function}())'
    env = dict(os.environ, STICKSLIP_TEST_SIGINT_AT=module, PYTHONPATH=os.pathsep.join(
        [str(tmp_path)] + [p for p in [os.environ.get('PYTHONPATH')] if p]))
    proc = subprocess.run([sys.executable, '-c', wrapper, *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.stderr.splitlines() == [f'{script}: interrupted'], proc.stderr
    assert proc.returncode == 130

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
The ``rig`` executable: the rig node until SIGINT, SIGTERM or SIGHUP.

``ros2 run stickslip_ros rig --ros-args --params-file config/rig.yaml [-- --record [PATH]]``.
"""

import argparse
import re
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from stickslip_ros.ros import shutdown
from stickslip_ros.ros.rig_node import RigNode, StartupError

# The executor's longest wait.  A signal ends a wait at once (shutdown.wake_on_signals); this
# only bounds it should that wake be lost.
SIGNAL_POLL_S = 1.0


def parse_arguments(args=None):
    """
    Parse the node's own (non-ROS) command line flags.

    ``--record [PATH]`` switches recording on from the start (the ``record`` parameter),
    optionally to PATH (``record_path``).  Returns the parameter overrides.
    """
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    parser = argparse.ArgumentParser(prog='rig', description='The stickslip_ros rig node.')
    parser.add_argument('--record', nargs='?', const='', default=None, metavar='PATH',
                        help='record the session to MCAP (default path '
                             'sessions/<UTC timestamp>.mcap)')
    options = parser.parse_args(argv)
    overrides = []
    if options.record is not None:
        overrides.append(Parameter('record', value=True))
        if options.record:
            overrides.append(Parameter('record_path', value=options.record))
    return overrides


def startup_error(exc) -> str:
    """Return a startup failure as one line: the parameter or file, and the reason."""
    text = str(exc)
    if isinstance(exc, ParameterException):
        # rclpy's text is '<message>: <name>', the message perhaps '... Reason: <reason>'
        message, _, name = text.rpartition(': ')
        text = f'parameter {name}: {message.split("Reason: ", 1)[-1]}'
    elif 'params file' in text:
        text = text.replace('Failed to parse ROS arguments: ', '')
    # rcl appends where in its C sources an error arose: not the user's business
    text = re.sub(r',? at /[^,]*:\d+', '', ' '.join(text.split()))
    return text or type(exc).__name__


def main(args=None):
    """
    Run the rig node until SIGINT, SIGTERM or SIGHUP (each finalizes a recording).

    A signal only asks for shutdown (``stickslip_ros.ros.shutdown``); the main thread then stops
    the tick thread, finalizes the recording, destroys the node and shuts down, in that order.
    A parameter the rig cannot start with is one line on stderr and exit code 2.
    """
    # A second signal never cuts the shutdown short: the recording is finalized whatever comes,
    # and the exit code is 0 (the signals are ignored after: the process ends with main).
    with shutdown.requested_by_signals(
            insist=False, notice='rig: already shutting down (a recording is finalized first)',
            restore=False) as stop:
        node = executor = None
        spinning = False
        try:
            overrides = parse_arguments(args)
            shutdown.init(args)
            if not stop.is_set():
                node = RigNode(parameter_overrides=overrides)
                executor = SingleThreadedExecutor()
                executor.add_node(node)
                # A signal ends the executor's wait (each wait costs a wait set built in
                # Python over every entity of the node: no polling); SIGNAL_POLL_S is the
                # fallback.
                woken = node.create_guard_condition(lambda: None)
                spinning = True
                with shutdown.wake_on_signals(woken.trigger):
                    while not stop.is_set() and rclpy.ok():
                        executor.spin_once(timeout_sec=SIGNAL_POLL_S)
        except ExternalShutdownException:
            pass
        except (StartupError, ParameterException, RuntimeError) as exc:
            # rcl's errors (ROS arguments, a params file) are RuntimeErrors; once the rig
            # spins, one is no startup error
            if spinning:
                raise
            print(f'rig: {startup_error(exc)}', file=sys.stderr)
            return 2
        finally:
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

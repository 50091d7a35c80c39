"""
Shared test setup: ROS 2 isolation and fixtures.

pytest imports this file before any test module, so the environment below is in place
before anything imports rclpy (the RMW reads it when a context is initialised, and
subprocesses started by tests inherit it):

* ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: DDS traffic never leaves this machine.
* ROS_DOMAIN_ID: one per test process, derived from the run's pid and the pytest-xdist
  worker, so two workers, two suites running at once (or a rig someone left running) do not
  see each other's topics.
* AMENT_PREFIX_PATH: the venv prefix when unset, where the ROS 2 Jazzy wheels install
  their ament index (rclpy looks up the RMW implementation there).
"""

import os
from pathlib import Path
import signal
import sys

from hypothesis import settings
import pytest

# Every run draws the same examples (derandomized per test), so that a result is one that can
# be repeated; HYPOTHESIS_PROFILE=explore draws new ones each run.
settings.register_profile('repeatable', derandomize=True)
settings.register_profile('explore', derandomize=False)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'repeatable'))

# Fast DDS maps a domain id to UDP ports 7400 + 250 * id + ...; 1..100 keeps them below
# Linux's ephemeral port range and off the default domain 0.  Workers of one run (gw0, gw1,
# ...) are children of the run's controller and take consecutive ids from its pid.
_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')
if _WORKER.startswith('gw'):
    TEST_DOMAIN_ID = 1 + (os.getppid() + int(_WORKER[2:]) + 1) % 100
else:
    TEST_DOMAIN_ID = 1 + os.getpid() % 100

# A suite started as a background job (CI runners, nohup, `cmd &` in a script) inherits
# SIGINT ignored, and so would every child it starts: the tests that Ctrl-C a child would then
# interrupt nothing.  Python's own handler here means children start with the default
# disposition (a handler is reset at exec, an ignored signal is not).
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(TEST_DOMAIN_ID)
os.environ.pop('ROS_STATIC_PEERS', None)
if not os.environ.get('AMENT_PREFIX_PATH'):
    os.environ['AMENT_PREFIX_PATH'] = sys.prefix
# One BLAS thread: the machine has two cores and the suite runs processes side by side.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

REPO_ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config):
    """Register the markers that ament_lint's pytest plugin would register."""
    config.addinivalue_line('markers', 'linter: marks tests running a code linter')
    config.addinivalue_line('markers', 'ros: runs ROS in a child process (.ci/ros_free_tests.py '
                            'leaves such a file out of the ROS route run)')


def pytest_report_header(config):
    """Show the ROS isolation settings at the top of the run."""
    return ('ROS_DOMAIN_ID={} ROS_AUTOMATIC_DISCOVERY_RANGE={} AMENT_PREFIX_PATH={}'.format(
        os.environ['ROS_DOMAIN_ID'], os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'],
        os.environ['AMENT_PREFIX_PATH']))


@pytest.fixture(scope='session')
def repo_root():
    """Return the source tree's root (the folder holding package.xml)."""
    return REPO_ROOT


@pytest.fixture
def rclpy_context():
    """
    Yield an initialised rclpy Context of the test's own, shut down afterwards.

    rclpy.init(context=ctx) returns None in Jazzy, so this is not a context manager;
    nodes created on the context must be destroyed by the test (or its own fixtures)
    before this fixture's teardown runs.
    """
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def make_rig(rclpy_context):
    """Build Harnesses on the test's context; destroy them afterwards."""
    from rig_harness import Harness     # imports rclpy: after the environment above is set
    made = []

    def make(**overrides):
        harness = Harness(rclpy_context, **overrides)
        made.append(harness)
        return harness
    yield make
    for harness in made:
        harness.destroy()

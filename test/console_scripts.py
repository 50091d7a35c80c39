"""Where the tests find this package's executables, on the venv route and the colcon route."""

import os
import shutil
import sys

from ament_index_python.packages import get_package_prefix, PackageNotFoundError
import pytest


def console_script(name: str) -> str:
    """
    Return the path of the installed executable ``name``, or skip the test.

    A pip install (the venv route) puts it beside the interpreter; a colcon build puts it in
    ``<prefix>/lib/stickslip_ros``, where ``ros2 run`` looks it up through the ament index.
    """
    exe = shutil.which(name, path=os.path.dirname(sys.executable))
    if exe is not None:
        return exe
    try:
        candidate = os.path.join(get_package_prefix('stickslip_ros'), 'lib', 'stickslip_ros',
                                 name)
    except PackageNotFoundError:
        candidate = ''
    if os.access(candidate, os.X_OK):
        return candidate
    pytest.skip(f'{name} is installed neither beside {sys.executable} nor in an ament prefix')

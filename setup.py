"""ament_python build script for stickslip_ros (used by colcon and by pip)."""

from glob import glob
import os
import subprocess
import sys

from setuptools import find_packages, setup
from setuptools.command.install_lib import install_lib

package_name = 'stickslip_ros'


class InstallLibWarmUp(install_lib):
    """install_lib, then the compiled core's numba cache filled in the installed tree."""

    def run(self):
        """Install the modules, then compile the kernel once into their ``__pycache__``."""
        super().run()
        # A staged install (a wheel, a DESTDIR) is not the tree that runs: its cache would be
        # machine code for the build machine, in the wrong place.
        if self.get_finalized_command('install').root or self.dry_run:
            return
        self.announce('compiling the core with numba into the installed tree', level=2)
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            [self.install_dir] + [p for p in [env.get('PYTHONPATH')] if p])
        # The installed copy, not this source tree: run from the install directory.
        result = subprocess.run(
            [sys.executable, '-c', 'from stickslip_ros.core import warm_up; warm_up()'],
            cwd=self.install_dir, env=env)
        if result.returncode != 0:
            self.warn('the compiled core could not be cached at install: the first start '
                      'of the rig compiles it')


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=[package_name, package_name + '.*']),
    data_files=[
        # The ament index marker: lets `ros2 run` / ament_index_python find the package.
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'),
         sorted(glob('config/*.yaml') + glob('config/*.json'))),
        # ros2_control: the hardware tag and the robot description (docs/ros2_control.md)
        (os.path.join('share', package_name, 'config'), sorted(glob('config/*.xacro'))),
        (os.path.join('share', package_name, 'config', 'scenarios'),
         sorted(glob('config/scenarios/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    # The compiled core cached at install, so that the first `ros2 run` starts at once.
    cmdclass={'install_lib': InstallLibWarmUp},
    maintainer='stickslip_ros maintainers',
    maintainer_email='maintainer@example.com',
    description='A friction test rig as a virtual ROS 2 device: the exact hybrid '
                'stick-slip model of "Stick-slip instability of decelerative sliding".',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            # Thin entry functions: a Ctrl-C during the imports is one line, exit code 130.
            'rig = stickslip_ros.ros.entry_points:rig',
            'replay = stickslip_ros.ros.entry_points:replay',
            'rigctl = stickslip_ros.ros.entry_points:rigctl',
            'stickslip = stickslip_ros.studies.cli:main',
        ],
    },
)

"""ament_python build script for stickslip_ros (used by colcon and by pip)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'stickslip_ros'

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

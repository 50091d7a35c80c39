"""
The package as ROS 2 sees it: built with colcon, found through the ament index, runnable.

One colcon build into a temporary workspace (shared by the tests of this module) stands in
for `colcon build` on a ROS 2 Jazzy machine; `ros2 run stickslip_ros rig` needs exactly the
layout checked here: the executables in lib/stickslip_ros, the ament index marker, and the
package's share folder.
"""

import ast
import importlib.metadata
import os
from pathlib import Path
import queue
import shutil
import signal
import subprocess
import sys
import sysconfig
import threading
import time
import xml.etree.ElementTree as ET

import pytest
import yaml

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'stickslip_ros'
EXECUTABLES = ('rig', 'replay', 'rigctl', 'stickslip')


def find_colcon():
    """Return the colcon next to this interpreter (the venv's), else the one on PATH."""
    beside = Path(sys.executable).parent / 'colcon'
    if beside.exists():
        return str(beside)
    return shutil.which('colcon')


class Workspace:
    """Paths of the temporary colcon workspace."""

    def __init__(self, root):
        self.root = root
        self.install_base = root / 'install'
        self.prefix = self.install_base / PACKAGE
        self.share = self.prefix / 'share' / PACKAGE
        self.lib = self.prefix / 'lib' / PACKAGE
        self.site_packages = self.prefix / 'lib' / 'python{}.{}'.format(
            *sys.version_info[:2]) / 'site-packages'

    def env(self):
        """Return the environment `source install/setup.bash` would give, on top of ours."""
        env = dict(os.environ)
        venv_prefix = os.environ.get('AMENT_PREFIX_PATH') or sys.prefix
        env['AMENT_PREFIX_PATH'] = os.pathsep.join([str(self.prefix), venv_prefix])
        env['PYTHONPATH'] = os.pathsep.join(
            [str(self.site_packages)] + [p for p in [os.environ.get('PYTHONPATH')] if p])
        env['PYTHONUNBUFFERED'] = '1'
        return env


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build the package from this source tree with colcon into a fresh workspace."""
    colcon = find_colcon()
    assert colcon, 'colcon not found: install requirements.txt (colcon-common-extensions)'
    ws = Workspace(tmp_path_factory.mktemp('colcon_ws'))
    cmd = [
        colcon, '--log-base', str(ws.root / 'log'),
        'build', '--base-paths', str(REPO_ROOT),
        '--build-base', str(ws.root / 'build'),
        '--install-base', str(ws.install_base),
        '--packages-select', PACKAGE,
        '--event-handlers', 'console_direct+',
    ]
    result = subprocess.run(cmd, cwd=ws.root, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, 'colcon build failed:\n{}\n{}'.format(
        result.stdout, result.stderr)
    return ws


def test_executables_installed_where_ros2_run_looks(workspace):
    for name in EXECUTABLES:
        path = workspace.lib / name
        assert path.is_file(), '{} missing (setup.cfg install_scripts?)'.format(path)
        assert os.access(path, os.X_OK), '{} is not executable'.format(path)
    # Nothing may land in bin/: `ros2 run` only searches lib/<package>.
    assert not (workspace.prefix / 'bin').exists()


def test_ament_index_marker_and_share_files(workspace):
    marker = (workspace.prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' /
              PACKAGE)
    assert marker.is_file()
    assert (workspace.share / 'package.xml').is_file()
    config = REPO_ROOT / 'config'
    for source in sorted([*config.glob('**/*.yaml'), *config.glob('*.json')]):
        installed = workspace.share / 'config' / source.relative_to(config)
        assert installed.is_file(), '{} not installed'.format(source)
    assert (workspace.share / 'config' / 'rig.yaml').is_file()


def test_installed_package_xml_describes_an_ament_python_package(workspace):
    root = ET.parse(workspace.share / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('export/build_type') == 'ament_python'
    # One version: package.xml's must be the one setup.py gave the installed distribution.
    installed = [d for d in importlib.metadata.distributions(path=[str(workspace.site_packages)])
                 if d.metadata['Name'].replace('-', '_') == PACKAGE]
    assert len(installed) == 1
    assert root.findtext('version') == installed[0].version
    exec_depends = {e.text for e in root.findall('exec_depend')}
    assert {'rclpy', 'std_msgs', 'python3-numpy', 'python3-scipy'} <= exec_depends


def test_installed_rig_yaml_is_a_params_file_for_the_rig_node(workspace):
    params = yaml.safe_load((workspace.share / 'config' / 'rig.yaml').read_text())
    assert isinstance(params, dict) and 'rig' in params
    assert isinstance(params['rig'].get('ros__parameters'), dict)


def test_ament_index_finds_the_install_prefix_first(workspace, monkeypatch):
    from ament_index_python.packages import get_package_prefix
    from ament_index_python.packages import get_package_share_directory

    env = workspace.env()
    monkeypatch.setenv('AMENT_PREFIX_PATH', env['AMENT_PREFIX_PATH'])
    assert Path(get_package_prefix(PACKAGE)) == workspace.prefix
    assert Path(get_package_share_directory(PACKAGE)) == workspace.share


def test_installed_python_package_is_the_one_imported(workspace):
    # With install/ on PYTHONPATH (as setup.bash puts it) the installed copy wins over
    # any editable install of the source tree.
    result = subprocess.run(
        [sys.executable, '-c', 'import stickslip_ros; print(stickslip_ros.__file__)'],
        cwd=workspace.root, env=workspace.env(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()).is_relative_to(workspace.site_packages)


def _compiled_functions(directory):
    """Return (module, name, first line) of every ``@compiled`` function in ``directory``."""
    found = []
    for source in sorted(directory.glob('*.py')):
        for node in ast.walk(ast.parse(source.read_text())):
            if isinstance(node, ast.FunctionDef) and any(
                    isinstance(d, ast.Name) and d.id == 'compiled'
                    for d in node.decorator_list):
                # numba's line number is the function's first line, its decorators included.
                found.append((source.stem, node.name, node.decorator_list[0].lineno))
    return found


def test_install_filled_the_compiled_cores_cache(workspace):
    # The install ran warm_up on the installed tree (setup.py's install_lib), so numba's
    # cache of every compiled function lies beside its installed source, in the directory of
    # the core's source stamp (core.jit): an index <module>.<function>-<line>.py<XY>.nbi and
    # at least one data file .nbc.
    kernel = workspace.site_packages / PACKAGE / 'core' / 'kernel'
    functions = _compiled_functions(kernel)
    assert len(functions) >= 30, functions   # phases, search and outputs: dozens of them
    cache = kernel / '__pycache__'
    tag = 'py{}{}'.format(*sys.version_info[:2])
    missing = []
    for module, name, line in functions:
        base = '{}.{}-{}.{}'.format(module, name, line, tag)
        if not list(cache.rglob(base + '.nbi')) or not list(cache.rglob(base + '.*.nbc')):
            missing.append(base)
    assert not missing, 'not cached at install: {}'.format(missing)


def _distribution_in_interpreter():
    """Return the distribution pip installed into this interpreter's prefix, else None."""
    try:
        dist = importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError:
        return None
    # On the colcon route the package is found through install/ on PYTHONPATH, outside the
    # interpreter's prefix, and its executables are in lib/stickslip_ros, not in bin/.
    location = Path(str(dist.locate_file(''))).resolve()
    return dist if location.is_relative_to(Path(sys.prefix).resolve()) else None


@pytest.mark.skipif(_distribution_in_interpreter() is None,
                    reason='the venv route only: stickslip_ros is not pip-installed into this '
                           "interpreter's prefix (colcon route: see the workspace tests above)")
def test_venv_route_console_scripts():
    # The venv route (`make run`): pip ignores setup.cfg's script dir, so the same entry
    # points must be console scripts beside the interpreter.
    points = {e.name: e.value for e in _distribution_in_interpreter().entry_points
              if e.group == 'console_scripts'}
    assert points == {
        'rig': 'stickslip_ros.ros.entry_points:rig',
        'replay': 'stickslip_ros.ros.entry_points:replay',
        'rigctl': 'stickslip_ros.ros.entry_points:rigctl',
        'stickslip': 'stickslip_ros.studies.cli:main',
    }
    scripts = Path(sysconfig.get_path('scripts'))
    for name in EXECUTABLES:
        assert os.access(scripts / name, os.X_OK), '{} missing'.format(scripts / name)


def _read_lines(stream, lines):
    for line in iter(stream.readline, ''):
        lines.put(line)
    lines.put(None)


def test_installed_rig_starts_and_stops_on_sigint(workspace):
    params_file = workspace.share / 'config' / 'rig.yaml'
    process = subprocess.Popen(
        # Foxglove on as configured, on a free port: suites side by side never collide.
        [str(workspace.lib / 'rig'), '--ros-args', '--params-file', str(params_file),
         '-p', 'foxglove_port:=0'],
        env=workspace.env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = queue.Queue()
    reader = threading.Thread(target=_read_lines, args=(process.stdout, lines), daemon=True)
    reader.start()
    output = []
    try:
        # A hang guard: the install filled the compiled core's cache, so the rig loads it; a
        # start that compiled instead (the assertion below) takes half a minute or more.
        deadline = time.monotonic() + 180.0
        running = False
        while not running and time.monotonic() < deadline:
            try:
                line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            output.append(line)
            running = 'rig running' in line
        assert running, 'rig never logged "rig running":\n' + ''.join(output)
        # The install filled the compiled core's cache: this first start loads it.
        assert not any('compiling the core with numba' in line for line in output), output

        process.send_signal(signal.SIGINT)
        returncode = process.wait(timeout=10.0)
        reader.join(timeout=5.0)
        while not lines.empty():
            output.append(lines.get() or '')
        assert returncode == 0, 'rig exited with {} after SIGINT:\n{}'.format(
            returncode, ''.join(output))
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_package_xml_minimums_are_the_ros_route_pins():
    # package.xml's version_gte are the versions .ci/ros_route tests the code with.
    pins = {}
    for line in (REPO_ROOT / 'requirements-ros-route.txt').read_text().splitlines():
        if '==' in line and not line.startswith('#'):
            name, version = line.split('==')
            pins[name.strip().lower()] = version.strip()
    root = ET.parse(REPO_ROOT / 'package.xml').getroot()
    minimums = {e.text: e.get('version_gte') for e in root.findall('exec_depend')}
    assert minimums['python3-numpy'] == pins['numpy'] == '1.26.4'
    assert minimums['python3-scipy'] == pins['scipy'] == '1.11.4'
    assert minimums['python3-numba'] == pins['numba'] == '0.59.1'

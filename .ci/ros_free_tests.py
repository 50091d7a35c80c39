"""
Print the test files that need no ROS: neither rclpy nor a ROS message package.

ROS here is rclpy, the message packages and what goes with the ROS front ends (the ament
linters, ament_index, foxglove, websockets), none of which the ROS route's venv installs.
A test file needs ROS when it imports a ROS module anywhere (a test may import rclpy inside
its body), uses a fixture of ``test/conftest.py`` that does, imports, at module level and
transitively, a module of this package or a test helper that does, or is marked
``pytest.mark.ros`` (it starts ROS in a child process: the ``rig`` or ``replay`` command).
Imports inside the package's own functions are not followed: there they are fallbacks or
paths only the ROS front ends take.  The files printed are the ones `.ci/ros_route` runs on
the ROS route's versions (requirements-ros-route.txt), where no ROS is installed.
"""

import ast
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROS_MODULES = {
    'ament_flake8', 'ament_index_python', 'ament_pep257', 'builtin_interfaces', 'diagnostic_msgs',
    'foxglove', 'geometry_msgs', 'launch', 'launch_ros', 'mcap_ros2', 'rcl_interfaces', 'rclpy',
    'rosgraph_msgs', 'rosidl_runtime_py', 'sensor_msgs', 'std_msgs', 'std_srvs', 'websockets',
}
# Fixtures of test/conftest.py that start rclpy.
ROS_FIXTURES = {'rclpy_context', 'make_rig'}


def _imports(path, top_level_only):
    """Return the module names ``path`` imports (relative imports resolved in the package)."""
    with open(path, encoding='utf-8') as f:
        tree = ast.parse(f.read(), path)
    nodes = tree.body if top_level_only else ast.walk(tree)
    package = os.path.relpath(os.path.dirname(path), ROOT).replace(os.sep, '.')
    names = []
    for node in nodes:
        if isinstance(node, ast.Import):
            names.extend(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')
                parts = parts[:len(parts) - node.level + 1]
                base = '.'.join(parts + ([base] if base else []))
            names.append(base)
            names.extend(f'{base}.{a.name}' for a in node.names)
        elif top_level_only and isinstance(node, (ast.Try, ast.If)):
            for inner in ast.walk(node):
                if isinstance(inner, (ast.Import, ast.ImportFrom)):
                    names.extend(_imports_of_node(inner))
    return names


def _imports_of_node(node):
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    return [node.module or '']


def _local_file(name):
    """Return the file of a module of this package or of test/, else None."""
    parts = name.split('.')
    if parts[0] == 'stickslip_ros':
        base = os.path.join(ROOT, *parts)
    elif len(parts) == 1:
        base = os.path.join(ROOT, 'test', name)
    else:
        return None
    for candidate in (base + '.py', os.path.join(base, '__init__.py')):
        if os.path.isfile(candidate):
            return candidate
    return None


def needs_ros(path, seen=None, top_level_only=False):
    """Whether the module at ``path`` reaches a ROS module (see the module's docstring)."""
    seen = set() if seen is None else seen
    if path in seen:
        return False
    seen.add(path)
    for name in _imports(path, top_level_only):
        if name.split('.')[0] in ROS_MODULES:
            return True
        parts = name.split('.')
        # A package's __init__ runs before any of its modules.
        for n in range(1, len(parts) + 1):
            local = _local_file('.'.join(parts[:n]))
            if local and needs_ros(local, seen, top_level_only=True):
                return True
    return False


def uses_ros_fixture(path):
    """Whether a test function of ``path`` asks for a conftest fixture that starts rclpy."""
    with open(path, encoding='utf-8') as f:
        tree = ast.parse(f.read(), path)
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if ROS_FIXTURES & {a.arg for a in node.args.args}:
                return True
    return False


def marked_ros(path):
    """Whether ``path`` marks its tests ``ros``: they run ROS in a child process."""
    with open(path, encoding='utf-8') as f:
        return 'pytest.mark.ros' in f.read()


def main():
    """Print the ROS-free test files, one per line, relative to the repository."""
    test_dir = os.path.join(ROOT, 'test')
    for name in sorted(os.listdir(test_dir)):
        path = os.path.join(test_dir, name)
        if not (name.startswith('test_') and name.endswith('.py')):
            continue
        if not needs_ros(path) and not uses_ros_fixture(path) and not marked_ros(path):
            print(os.path.relpath(path, ROOT))
    return 0


if __name__ == '__main__':
    sys.exit(main())

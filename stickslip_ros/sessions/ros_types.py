"""
ROS 2 message types as rosbag2 stores them per topic: names, classes, definitions, hashes.

A schema record carries the type name 'pkg/msg/Type', the full ros2msg definition text
(the type's .msg file and each dependency, as rosbag2_cpp's LocalMessageDefinitionSource
builds it) and the channel the RIHS01 type hash rosidl generated.  The .msg and .json files
are found through the ament index (or the interpreter prefix, where the ROS wheels put them).
"""

import functools
import importlib
import json
import os
import re
import sys
from typing import Any, Optional


def type_name(msg_type: Any) -> str:
    """Return 'pkg/msg/Type' for a message class, instance or name ('pkg/Type' is accepted)."""
    if isinstance(msg_type, str):
        parts = msg_type.split('/')
        if len(parts) == 2:
            return f'{parts[0]}/msg/{parts[1]}'
        if len(parts) == 3:
            return msg_type
        raise ValueError(f'not a ROS message type name: {msg_type!r}')
    cls = msg_type if isinstance(msg_type, type) else type(msg_type)
    module = cls.__module__.split('.')
    if len(module) < 2 or not hasattr(cls, 'get_fields_and_field_types'):
        raise TypeError(f'not a ROS 2 message type: {cls!r}')
    return f'{module[0]}/{module[1]}/{cls.__name__}'


@functools.lru_cache(maxsize=None)
def message_class(name: str) -> Optional[type]:
    """Import the Python class of 'pkg/msg/Type'; None when the package is not installed."""
    pkg, ns, cls = type_name(name).split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.{ns}'), cls)
    except (ImportError, AttributeError):
        return None


def _share_directory(package: str) -> str:
    try:
        from ament_index_python.packages import get_package_share_directory
        return get_package_share_directory(package)
    except Exception:  # noqa: B902 - PackageNotFoundError, or no ament index in the env
        # The ROS wheels install share/ into the interpreter prefix; look there too.
        candidate = os.path.join(sys.prefix, 'share', package)
        if os.path.isdir(candidate):
            return candidate
        raise LookupError(f'package {package!r} not found (is AMENT_PREFIX_PATH set?)')


# rosbag2_cpp's LocalMessageDefinitionSource: field types are the first word of a line,
# with an optional array suffix; types without a package are in the including package.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))
_DELIMITER = '=' * 80 + '\n'


def _msg_path(name):
    pkg, ns, cls = type_name(name).split('/')
    return pkg, os.path.join(_share_directory(pkg), ns, cls)


@functools.lru_cache(maxsize=None)
def _msg_text(name):
    pkg, path = _msg_path(name)
    try:
        with open(path + '.msg', encoding='utf-8') as f:
            return pkg, f.read()
    except OSError:
        raise LookupError(f'no .msg definition for {name} at {path}.msg') from None


def _dependencies(text, package):
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        dep = match.group(1)
        if dep in _PRIMITIVES:
            continue
        deps.add(dep if '/' in dep else f'{package}/{dep}')
    return sorted(deps)      # rosbag2 keeps them in a std::set: byte order


@functools.lru_cache(maxsize=None)
def message_definition(msg_type: Any) -> str:
    """
    Return the full ros2msg definition text of a type, byte for byte as rosbag2 builds it.

    The type's .msg text, then depth first, each dependency not seen before: a newline, 80 '=',
    ``MSG: pkg/Type`` and that type's text (rosbag2_cpp LocalMessageDefinitionSource).
    """
    seen = set()

    def append(name, depth):
        if depth <= 0:
            raise LookupError(f'recursion too deep resolving {msg_type}')
        package, text = _msg_text(name)
        result = text
        for dep in _dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                result += '\n' + _DELIMITER + f'MSG: {dep}\n' + append(dep, depth - 1)
        return result

    return append(type_name(msg_type), 50)


@functools.lru_cache(maxsize=None)
def type_hash(msg_type: Any) -> Optional[str]:
    """Return the RIHS01 type hash rosidl generated for the type, or None if unknown."""
    name = type_name(msg_type)
    try:
        _, path = _msg_path(name)
        with open(path + '.json', encoding='utf-8') as f:
            description = json.load(f)
    except (OSError, LookupError, ValueError):
        return None
    for entry in description.get('type_hashes', ()):
        if entry.get('type_name') == name:
            return entry.get('hash_string')
    return None


__all__ = ['message_class', 'message_definition', 'type_hash', 'type_name']

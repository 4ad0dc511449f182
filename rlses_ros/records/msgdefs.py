"""
Message types of a record: names, ``.msg`` definitions as rosbag2 writes them, classes.

A ``ros2msg`` schema is the type's ``.msg`` text, then for each dependency (recursively,
sorted, each once) a line of 80 ``=``, a line ``MSG: pkg/Type`` and its text.  The text is
found in the ``share`` folders of the installed message packages, else in the definitions
embedded here for the types rlses_ros records.  The type's RIHS01 hash (what rclpy reports as
``topic_type_hash`` and rosbag2 writes into the channel metadata) comes from the
``<pkg>/msg/<Type>.json`` type description beside the ``.msg`` file.
"""

import importlib
import importlib.util
import json
import os
import re
import sys
from typing import List, Tuple

from rlses_ros.core.errors import RecordError, TypeNotFoundError

__all__ = ['split_type_name', 'find_msg_text', 'message_definition', 'message_class',
           'type_hash']

_DELIMITER = '=' * 80
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
# field types in .msg text, as rosbag2 matches them (local_message_definition_source.cpp)
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')

# Definitions of the types rlses_ros records, used when no .msg file is found (field lines
# of common_interfaces / rcl_interfaces, comments left out).
_EMBEDDED_MSG = {
    'builtin_interfaces/Time': 'int32 sec\nuint32 nanosec\n',
    'std_msgs/Header': 'builtin_interfaces/Time stamp\nstring frame_id\n',
    'std_msgs/String': 'string data\n',
    'sensor_msgs/JointState': (
        'std_msgs/Header header\n\nstring[] name\nfloat64[] position\n'
        'float64[] velocity\nfloat64[] effort\n'),
    'rosgraph_msgs/Clock': 'builtin_interfaces/Time clock\n',
    'diagnostic_msgs/DiagnosticArray': (
        'std_msgs/Header header\nDiagnosticStatus[] status\n'),
    'diagnostic_msgs/DiagnosticStatus': (
        'byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n\nbyte level\nstring name\n'
        'string message\nstring hardware_id\nKeyValue[] values\n'),
    'diagnostic_msgs/KeyValue': 'string key\nstring value\n',
}


def split_type_name(type_name: str) -> Tuple[str, str, str]:
    """
    Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, 'msg', Type)``.

    Parameters
    ----------
    type_name : str
        ROS type name, with or without the ``msg`` interface namespace.

    Returns
    -------
    tuple of str
        Package, interface namespace and type name.

    """
    parts = type_name.strip('/').split('/')
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise TypeNotFoundError(f'type name {type_name!r} must be pkg/msg/Type or pkg/Type')


def _share_dirs(package: str) -> List[str]:
    """Return the directories that may hold ``<package>/msg/*.msg`` (share folders)."""
    dirs = [os.path.join(prefix, 'share')
            for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if prefix]
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py -> <prefix>/share
        site = os.path.dirname(os.path.dirname(spec.origin))
        dirs.append(os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(site))),
                                 'share'))
        dirs.append(site)
    dirs.append(os.path.join(sys.prefix, 'share'))
    return dirs


def find_msg_text(type_name: str) -> str:
    """
    Return the ``.msg`` text of one type (without its dependencies).

    Searches ``AMENT_PREFIX_PATH``, the installation prefix of the message's Python package
    (the PyPI wheels put ``.msg`` files in ``<venv>/share/<pkg>/msg/``) and ``sys.prefix``,
    then falls back to embedded definitions of the types rlses_ros records.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    str
        The definition text.

    """
    package, namespace, name = split_type_name(type_name)
    for share in _share_dirs(package):
        path = os.path.join(share, package, namespace, name + '.msg')
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as stream:
                return stream.read()
    try:
        return _EMBEDDED_MSG[f'{package}/{name}']
    except KeyError:
        raise TypeNotFoundError(f'no .msg definition found for {type_name}') from None


def _msg_dependencies(text: str, package: str) -> List[str]:
    """Return the sorted non-primitive field types of a ``.msg`` text as ``pkg/Type``."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """
    Return the complete ``ros2msg`` definition of a type, as rosbag2 writes it.

    The type's ``.msg`` text comes first; then, depth first in sorted order and each type
    once, every dependency preceded by a newline, a line of 80 ``=`` and ``MSG: pkg/Type``.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    str
        The schema text.

    """
    seen = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecordError(f'message definition of {type_name} nests too deeply')
        text = find_msg_text(name)
        package = split_type_name(name)[0]
        for dep in _msg_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                text += f'\n{_DELIMITER}\nMSG: {dep}\n' + append(dep, depth - 1)
        return text

    return append(type_name, 50)


def message_class(type_name: str) -> type:
    """
    Import and return the Python class of a message type.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    type
        The rosidl-generated message class.

    """
    package, namespace, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.{namespace}'), name)
    except (ImportError, AttributeError):
        raise TypeNotFoundError(f'message type {type_name} cannot be imported') from None


def type_hash(type_name: str) -> str:
    """
    Return the RIHS01 type hash of a message type ('' when no type description is found).

    The hash is read from the ``<pkg>/msg/<Type>.json`` type description that rosidl installs
    beside the ``.msg`` file: the same string that rclpy reports for a topic of that type
    (``get_publishers_info_by_topic(...)[i].topic_type_hash``).

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    str
        ``RIHS01_<64 hex digits>``, or '' if unknown.

    """
    package, namespace, name = split_type_name(type_name)
    full = f'{package}/{namespace}/{name}'
    for share in _share_dirs(package):
        path = os.path.join(share, package, namespace, name + '.json')
        if not os.path.isfile(path):
            continue
        try:
            with open(path, encoding='utf-8') as stream:
                hashes = json.load(stream).get('type_hashes', [])
        except (OSError, ValueError, AttributeError):
            continue
        for entry in hashes:
            if isinstance(entry, dict) and entry.get('type_name') == full:
                return str(entry.get('hash_string', ''))
    return ''

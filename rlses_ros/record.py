"""
Run records: MCAP files written and read the way rosbag2 does.

A run is one MCAP file with profile ``ros2``: one ``ros2msg`` schema per message type (the
``.msg`` text with every dependency appended in rosbag2's format), one channel per topic with
the ``offered_qos_profiles`` metadata, CDR messages, and a metadata record ``rlses_run`` that
holds the scenario text, every node's parameters, the seed, the package version, the mode
and the plant description.

Crash safety
------------
The writer groups messages in small uncompressed chunks (:data:`DEFAULT_CHUNK_SIZE`) and
*flushes* at least every :data:`DEFAULT_FLUSH_INTERVAL` seconds: the chunk in progress is
closed and written to the operating system, so a writer killed with SIGKILL loses at most
the data of the last flush interval (the kernel keeps what was written).  Chunks (rather
than an unchunked file) keep the per-chunk message index, which rosbags needs to read
messages whose log times are not in arrival order.

A file that was cut short or never finished is read with a stream reader that stops at the
first incomplete record; :func:`read_run` reports it with ``truncated=True``.

Reading needs rclpy only to decode messages (:func:`read_run` with ``decode=True``), and
the module imports nothing from ROS at import time.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import json
import os
import re
import struct
import sys
import time
from typing import Any, BinaryIO, Dict, Iterable, List, Optional, Tuple

from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Channel, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
import numpy as np

__all__ = [
    'DEFAULT_CHUNK_SIZE', 'DEFAULT_FLUSH_INTERVAL', 'RUN_METADATA_NAME', 'RecordError',
    'RunArrays', 'RunRecord', 'RunWriter', 'TypeNotFoundError', 'cdr_size', 'cdr_stamp_ns',
    'find_msg_text', 'message_class', 'message_definition', 'package_version', 'read_run',
    'run_arrays', 'serialize', 'split_type_name',
]

#: bytes after which a chunk is closed even if the flush interval has not passed
DEFAULT_CHUNK_SIZE = 64 * 1024
#: seconds between flushes (chunk closed and written to the OS): the most a SIGKILL loses
DEFAULT_FLUSH_INTERVAL = 0.25
#: name of the metadata record that describes the run
RUN_METADATA_NAME = 'rlses_run'
#: library string written into the MCAP header
LIBRARY = 'rlses_ros'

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


class RecordError(Exception):
    """A run record cannot be written or read."""


class TypeNotFoundError(RecordError, LookupError):
    """A message type (class or ``.msg`` definition) cannot be found."""


# -- message types ------------------------------------------------------------------------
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


def cdr_stamp_ns(data: bytes) -> int:
    """
    Return the time at the start of a CDR message (header stamp or Clock) in ns.

    The serialised message starts with a 4-byte encapsulation header (its second byte is
    odd for little endian), then ``int32 sec`` and ``uint32 nanosec``: the layout of every
    message whose first field is ``std_msgs/Header`` or ``builtin_interfaces/Time``
    (JointState, DiagnosticArray, Clock).

    Parameters
    ----------
    data : bytes
        Serialised message.

    Returns
    -------
    int
        ``sec * 1e9 + nanosec``, clamped at 0 (MCAP times are unsigned).

    """
    if len(data) < 12:
        raise RecordError(f'CDR message of {len(data)} bytes is too short for a stamp')
    sec, nanosec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return max(0, sec * 1_000_000_000 + nanosec)


_CDR_PRIMITIVE_SIZE = {
    'boolean': 1, 'octet': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2, 'uint16': 2,
    'int32': 4, 'uint32': 4, 'float': 4, 'int64': 8, 'uint64': 8, 'double': 8}
_FIXED_ARRAY = re.compile(r'(.+)\[(\d+)\]')


def _cdr_align(offset: int, size: int) -> int:
    """Round an offset (from the end of the encapsulation header) up to a multiple."""
    return (offset + size - 1) // size * size


def _cdr_items_end(values: Any, item_type: str, offset: int) -> int:
    """Return the CDR end offset of the elements of an array or sequence."""
    size = _CDR_PRIMITIVE_SIZE.get(item_type)
    if size is not None:
        # Fast CDR aligns a primitive array only when it has elements
        return _cdr_align(offset, size) + size * len(values) if len(values) else offset
    for value in values:
        offset = _cdr_value_end(value, item_type, offset)
    return offset


def _cdr_value_end(value: Any, field_type: str, offset: int) -> int:
    """Return the CDR end offset of one field value of a rosidl type string."""
    if field_type.startswith('sequence<'):
        item_type = field_type[len('sequence<'):-1].split(',')[0].strip()
        return _cdr_items_end(value, item_type, _cdr_align(offset, 4) + 4)
    fixed = _FIXED_ARRAY.fullmatch(field_type)
    if fixed:
        return _cdr_items_end(value, fixed.group(1), offset)
    size = _CDR_PRIMITIVE_SIZE.get(field_type)
    if size is not None:
        return _cdr_align(offset, size) + size
    if field_type.startswith('wstring'):
        raise RecordError('wstring fields are not supported by cdr_size')
    if field_type.startswith('string'):
        return _cdr_align(offset, 4) + 4 + len(value.encode('utf-8')) + 1
    return _cdr_struct_end(value, offset)


def _cdr_struct_end(msg: Any, offset: int) -> int:
    """Return the CDR end offset of a message (its fields in order)."""
    fields = msg.get_fields_and_field_types()
    if not fields:
        return offset + 1  # rosidl gives an empty message one uint8 member
    for name, member_type in fields.items():
        offset = _cdr_value_end(getattr(msg, name), member_type, offset)
    return offset


def cdr_size(msg: Any) -> int:
    """
    Return the exact size in bytes of a message in CDR, encapsulation header included.

    ``rclpy.serialization.serialize_message`` of these wheels returns a buffer of the
    *estimated* size, with up to 8 bytes of uninitialised memory after the message (e.g.
    for JointState); rosbags rejects such records.  A DDS sample (what a raw subscription
    receives) has the exact size.

    Parameters
    ----------
    msg : object
        rosidl message.

    Returns
    -------
    int
        4 + the CDR (XCDR1) payload length.

    """
    return 4 + _cdr_struct_end(msg, 0)


def serialize(msg: Any) -> bytes:
    """
    Serialise a message to CDR with rclpy, cut to its exact size (see :func:`cdr_size`).

    Parameters
    ----------
    msg : object
        rosidl message.

    Returns
    -------
    bytes
        CDR bytes as a DDS sample carries them.

    """
    from rclpy.serialization import serialize_message

    data = serialize_message(msg)
    return data[:cdr_size(msg)]


def package_version() -> str:
    """Return ``rlses_ros.__version__`` or ``'0.1.0'`` when it is not defined."""
    try:
        module = importlib.import_module('rlses_ros')
    except ImportError:
        return '0.1.0'
    return str(getattr(module, '__version__', '0.1.0'))


# -- writing --------------------------------------------------------------------------------
class RunWriter:
    """
    Write a run to an MCAP file in rosbag2's ``ros2`` profile; a context manager.

    Parameters
    ----------
    path : str
        Output file (overwritten).
    chunk_size : int
        Bytes after which a chunk is closed.
    flush_interval : float
        Seconds of wall time after which :meth:`write` flushes (closes the chunk and hands
        the bytes to the OS); also call :meth:`flush` from a timer when writes may pause.
    library : str
        Library string of the MCAP header.

    Examples
    --------
    >>> with RunWriter('run.mcap') as writer:                        # doctest: +SKIP
    ...     writer.add_channel('/y', 'sensor_msgs/msg/JointState')
    ...     writer.write('/y', serialize(msg), log_time=stamp_ns)

    """

    def __init__(self, path: str, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval: float = DEFAULT_FLUSH_INTERVAL,
                 library: Optional[str] = None) -> None:
        if chunk_size <= 0:
            raise ValueError(f'chunk_size: {chunk_size!r} is out of range: must be > 0')
        if not flush_interval > 0.0:
            raise ValueError(
                f'flush_interval: {flush_interval!r} is out of range: must be > 0')
        self.path = str(path)
        self.flush_interval = float(flush_interval)
        self._stream: BinaryIO = open(self.path, 'wb')
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=CompressionType.NONE)
        self._writer.start(profile='ros2',
                           library=library or f'{LIBRARY} {package_version()}')
        self._stream.flush()   # a valid (empty) MCAP from the start
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self._sequence: Dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._pending = False
        self._finished = False
        self.metadata: Dict[str, str] = {}
        self.metadata_written: Optional[Dict[str, str]] = None

    def __enter__(self) -> 'RunWriter':
        """Return the writer."""
        return self

    def __exit__(self, *exc_info: Any) -> None:
        """Finish the file."""
        self.finish()

    @property
    def finished(self) -> bool:
        """Return True once :meth:`finish` has run."""
        return self._finished

    @property
    def topics(self) -> List[str]:
        """Return the topics that have a channel."""
        return list(self._channels)

    def _check_open(self) -> None:
        if self._finished:
            raise RecordError(f'{self.path}: writer is finished')

    def add_channel(self, topic: str, type_name: str, qos_yaml: str = '') -> int:
        """
        Register a topic (and its type's schema); return the channel id.

        Parameters
        ----------
        topic : str
            Topic name as recorded (rosbag2 records fully qualified names, e.g. ``/y``).
        type_name : str
            ``pkg/msg/Type``.
        qos_yaml : str
            ``offered_qos_profiles`` metadata (see :func:`rlses_ros.qos.qos_to_yaml`).

        Returns
        -------
        int
            Channel id; a topic registered before keeps its id.

        """
        self._check_open()
        if topic in self._channels:
            return self._channels[topic]
        package, namespace, name = split_type_name(type_name)
        full_type = f'{package}/{namespace}/{name}'
        if full_type not in self._schemas:
            self._schemas[full_type] = self._writer.register_schema(
                name=full_type, encoding='ros2msg',
                data=message_definition(full_type).encode('utf-8'))
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[full_type],
            metadata={'offered_qos_profiles': qos_yaml})
        self._sequence[topic] = 0
        return self._channels[topic]

    def write(self, topic: str, data: bytes, log_time: int,
              publish_time: Optional[int] = None) -> None:
        """
        Write one serialised (CDR) message of a registered topic.

        Parameters
        ----------
        topic : str
            Topic registered with :meth:`add_channel`.
        data : bytes
            CDR bytes of a raw subscription or from :func:`serialize` (bytes straight from
            ``rclpy.serialization.serialize_message`` may end in padding that rosbags
            rejects).
        log_time : int
            Nanoseconds; rlses_ros uses the simulation time of the step (header stamp).
        publish_time : int, optional
            Nanoseconds; defaults to ``log_time``.

        """
        self._check_open()
        try:
            channel_id = self._channels[topic]
        except KeyError:
            raise RecordError(f'topic {topic!r} has no channel: call add_channel') from None
        self._sequence[topic] += 1
        self._writer.add_message(
            channel_id=channel_id, log_time=int(log_time), data=bytes(data),
            publish_time=int(log_time if publish_time is None else publish_time),
            sequence=self._sequence[topic])
        self._pending = True
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def write_message(self, topic: str, msg: Any, log_time: Optional[int] = None,
                      publish_time: Optional[int] = None) -> None:
        """
        Serialise a message object with rclpy and write it.

        Parameters
        ----------
        topic : str
            Topic; registered with the message's type on first use.
        msg : object
            rosidl message.
        log_time : int, optional
            Nanoseconds; default: the message's header stamp (or Clock time).
        publish_time : int, optional
            Nanoseconds; defaults to ``log_time``.

        """
        if topic not in self._channels:
            module = type(msg).__module__.split('.')
            self.add_channel(topic, f'{module[0]}/{module[1]}/{type(msg).__name__}')
        data = serialize(msg)
        self.write(topic, data, cdr_stamp_ns(data) if log_time is None else log_time,
                   publish_time)

    def update_metadata(self, **values: Any) -> None:
        """
        Set fields of the ``rlses_run`` metadata record (written by :meth:`write_metadata`).

        Strings are kept; dicts and lists become JSON; other values become ``str``.
        """
        for key, value in values.items():
            if value is None:
                continue
            if isinstance(value, (dict, list, tuple)):
                value = json.dumps(value, sort_keys=True)
            self.metadata[key] = value if isinstance(value, str) else str(value)

    def write_metadata(self) -> bool:
        """
        Write the ``rlses_run`` record unless the same content was already written.

        Returns
        -------
        bool
            True if a record was written.  Readers take the last record of a name.

        """
        self._check_open()
        content = dict(self.metadata)
        content.setdefault('version', package_version())
        if content == self.metadata_written:
            return False
        self._writer.add_metadata(RUN_METADATA_NAME, content)
        self.metadata_written = content
        self._pending = True
        return True

    def flush(self) -> None:
        """Close the chunk in progress and hand everything written so far to the OS."""
        if self._finished:
            return
        if self._pending:
            self._writer.flush()
            self._pending = False
        self._last_flush = time.monotonic()

    def finish(self) -> None:
        """
        Write the metadata (if not yet written), the summary and the footer; close.

        Safe to call more than once.
        """
        if self._finished:
            return
        try:
            if self.metadata_written is None:
                self.write_metadata()
            self._writer.finish()
        finally:
            self._finished = True
            self._stream.close()


# -- reading --------------------------------------------------------------------------------
class _StrictStream:
    """
    A read-only stream that raises EOFError instead of returning fewer bytes than asked.

    mcap's stream reader otherwise takes a short read at the end of a cut file for a
    record (it only stops at an empty read).
    """

    def __init__(self, raw: BinaryIO) -> None:
        self._raw = raw

    def read(self, size: int = -1) -> bytes:
        """Read exactly ``size`` bytes (all with a negative size)."""
        data = self._raw.read(size)
        if size is not None and 0 <= size != len(data):
            if not data:
                raise EOFError('the file ends here')
            raise EOFError(f'a record is cut short ({len(data)} of {size} bytes)')
        return data


@dataclasses.dataclass
class RunRecord:
    """
    Everything read from a run file.

    Attributes
    ----------
    path : str
        File read.
    types : dict
        Topic -> type name (``pkg/msg/Type``).
    messages : dict
        Topic -> list of messages in file order (decoded objects, or CDR bytes when read
        with ``decode=False``).
    log_times : dict
        Topic -> int64 array of log times (ns), same order.
    publish_times : dict
        Topic -> int64 array of publish times (ns).
    qos : dict
        Topic -> ``offered_qos_profiles`` text.
    metadata : dict
        Metadata record name -> dict of strings (the last record of each name).
    profile, library : str
        MCAP header fields.
    truncated : bool
        True if the file ended before its footer (cut short or never finished).
    message : str
        Human-readable account of the read, e.g. why it is truncated.

    """

    path: str
    types: Dict[str, str] = dataclasses.field(default_factory=dict)
    messages: Dict[str, List[Any]] = dataclasses.field(default_factory=dict)
    log_times: Dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    publish_times: Dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    qos: Dict[str, str] = dataclasses.field(default_factory=dict)
    metadata: Dict[str, Dict[str, str]] = dataclasses.field(default_factory=dict)
    profile: str = ''
    library: str = ''
    truncated: bool = False
    message: str = ''

    @property
    def run_info(self) -> Dict[str, Any]:
        """Return the ``rlses_run`` metadata, its JSON (parameters, plant_info) decoded."""
        info: Dict[str, Any] = dict(self.metadata.get(RUN_METADATA_NAME, {}))
        for key in ('parameters', 'plant_info'):
            if key in info:
                try:
                    info[key] = json.loads(info[key])
                except ValueError:
                    pass
        return info

    def find_topic(self, name: str) -> Optional[str]:
        """Return the recorded topic for a name given with or without namespace."""
        if name in self.messages:
            return name
        bare = name.strip('/')
        for topic in self.messages:
            if topic.strip('/') == bare:
                return topic
        for topic in self.messages:
            if topic.endswith('/' + bare):
                return topic
        return None

    def count(self, name: str) -> int:
        """Return the number of messages of a topic (0 if not recorded)."""
        topic = self.find_topic(name)
        return 0 if topic is None else len(self.messages[topic])


def read_run(path: str, *, decode: bool = True,
             topics: Optional[Iterable[str]] = None) -> RunRecord:
    """
    Read a run file, also one cut short or never finished.

    Records are read in file order with a non-seeking stream reader; the first incomplete
    or corrupt record ends the read and the record is marked ``truncated``.

    Parameters
    ----------
    path : str
        MCAP file.
    decode : bool
        Decode messages with ``rclpy.serialization.deserialize_message`` (True) or keep
        their CDR bytes (False).
    topics : iterable of str, optional
        Keep only these topics (names as recorded, e.g. ``/y``); default all.

    Returns
    -------
    RunRecord
        Messages, times, metadata and the truncation status.

    """
    record = RunRecord(path=str(path))
    wanted = None if topics is None else set(topics)
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    columns: Dict[str, Tuple[List[Any], List[int], List[int]]] = {}
    classes: Dict[str, Any] = {}
    deserialize = None
    if decode:
        from rclpy.serialization import deserialize_message as deserialize
    footer = False
    problem = ''
    with open(record.path, 'rb') as raw:
        reader = StreamReader(_StrictStream(raw), validate_crcs=True)
        try:
            for item in reader.records:
                if isinstance(item, Header):
                    record.profile, record.library = item.profile, item.library
                elif isinstance(item, Schema):
                    schemas[item.id] = item
                elif isinstance(item, Channel):
                    channels[item.id] = item
                elif isinstance(item, Message):
                    channel = channels.get(item.channel_id)
                    if channel is None or (wanted is not None and channel.topic not in wanted):
                        continue
                    topic = channel.topic
                    if topic not in columns:
                        schema = schemas.get(channel.schema_id)
                        record.types[topic] = schema.name if schema else ''
                        record.qos[topic] = channel.metadata.get('offered_qos_profiles', '')
                        columns[topic] = ([], [], [])
                    data = item.data
                    if deserialize is not None:
                        data = _decode(deserialize, classes, record.types[topic], data)
                    column = columns[topic]
                    column[0].append(data)
                    column[1].append(item.log_time)
                    column[2].append(item.publish_time)
                elif isinstance(item, Metadata):
                    record.metadata[item.name] = dict(item.metadata)
                elif isinstance(item, (DataEnd, Footer)):
                    footer = footer or isinstance(item, Footer)
        except InvalidMagic:
            raise RecordError(f'{record.path}: not an MCAP file') from None
        except (EOFError, McapError, struct.error, ValueError) as err:
            problem = f'{type(err).__name__}: {err}'
    for topic, (values, log_times, publish_times) in columns.items():
        record.messages[topic] = values
        record.log_times[topic] = np.asarray(log_times, dtype=np.int64)
        record.publish_times[topic] = np.asarray(publish_times, dtype=np.int64)
    total = sum(len(v) for v in record.messages.values())
    record.truncated = not footer
    if record.truncated:
        reason = problem or 'the file ends without a footer'
        record.message = (f'{record.path}: truncated ({reason}); read the {total} messages '
                          f'of the intact part')
    else:
        record.message = f'{record.path}: complete, {total} messages'
    return record


def _decode(deserialize: Any, classes: Dict[str, Any], type_name: str, data: bytes) -> Any:
    """Decode CDR bytes, keeping the bytes when the type cannot be imported."""
    if type_name not in classes:
        try:
            classes[type_name] = message_class(type_name)
        except TypeNotFoundError:
            classes[type_name] = None
    cls = classes[type_name]
    return data if cls is None else deserialize(data, cls)


# -- per-step arrays ------------------------------------------------------------------------
@dataclasses.dataclass
class RunArrays:
    """
    Per-step arrays of one run, aligned by header stamp.

    Rows are the plant steps: the stamps of ``y`` and ``plant_state`` (their union, sorted).
    A topic without a sample at a step has NaN there (NaN-filled, not trimmed); samples of
    other topics at stamps that are not plant steps (e.g. the controller's next theta after
    the last plant step) are dropped.  When a topic has several samples with one stamp, the
    last one received counts.  Real-time runs (metadata ``mode: realtime``), where each node
    stamps with its own clock: theta, theta_hat and gradient at a plant step are the newest
    sample stamped at or before it (zero-order hold), so settle_time and final_error are
    defined there too.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Step time in seconds.
    stamps : ndarray of int64, shape (K,)
        Step stamps in nanoseconds.
    y, y_true : ndarray, shape (K,)
        Measured and noise-free output.
    theta, theta_hat, gradient : ndarray, shape (K, N)
        Applied parameter, estimate and gradient estimate.
    plant : dict
        Plant field name (``plant_state`` names except ``y_true``) -> array (K,).
    plant_info : dict
        Decoded ``plant_info`` JSON (last message), or the metadata's ``plant_info``.
    run_info : dict
        Decoded ``rlses_run`` metadata.
    names : list of str
        Component names of theta.

    """

    t: np.ndarray
    stamps: np.ndarray
    y: np.ndarray
    y_true: np.ndarray
    theta: np.ndarray
    theta_hat: np.ndarray
    gradient: np.ndarray
    plant: Dict[str, np.ndarray]
    plant_info: Dict[str, Any]
    run_info: Dict[str, Any]
    names: List[str]

    def __len__(self) -> int:
        """Return the number of steps."""
        return len(self.t)

    @property
    def dimension(self) -> int:
        """Return N, the number of components of theta."""
        return self.theta.shape[1]


def _joint_states(record: RunRecord, name: str) -> Dict[int, Tuple[List[str], List[float]]]:
    """Return stamp (ns) -> (names, positions) of a JointState topic; later samples win."""
    topic = record.find_topic(name)
    if topic is None:
        return {}
    samples = {}
    for msg in record.messages[topic]:
        if isinstance(msg, (bytes, bytearray, memoryview)):
            raise RecordError('run_arrays needs a record read with decode=True')
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        samples[stamp] = (list(msg.name), list(msg.position))
    return samples


def _vector_column(samples: Dict[int, Tuple[List[str], List[float]]],
                   stamps: np.ndarray, width: int, hold: bool = False) -> np.ndarray:
    """
    Return a (K, width) array of positions at the given stamps, NaN where missing.

    ``hold`` (real-time runs, where every node stamps with its own clock): a stamp without
    its own sample takes the newest sample stamped at or before it (zero-order hold), as
    the plant saw it; NaN before the first sample.
    """
    out = np.full((len(stamps), width), np.nan)
    own = np.array(sorted(samples), dtype=np.int64) if hold else None
    for row, stamp in enumerate(stamps):
        sample = samples.get(int(stamp))
        if sample is None and hold and own.size:
            index = int(np.searchsorted(own, stamp, side='right')) - 1
            sample = samples[int(own[index])] if index >= 0 else None
        if sample is not None:
            values = sample[1][:width]
            out[row, :len(values)] = values
    return out


def _latest_plant_info(record: RunRecord) -> Dict[str, Any]:
    """Return the last decodable ``plant_info`` JSON, or the metadata's copy, or {}."""
    topic = record.find_topic('plant_info')
    for msg in reversed(record.messages.get(topic, []) if topic else []):
        try:
            info = json.loads(getattr(msg, 'data', ''))
        except (TypeError, ValueError):
            continue
        if isinstance(info, dict):
            return info
    info = record.run_info.get('plant_info')
    return info if isinstance(info, dict) else {}


def run_arrays(record: RunRecord) -> RunArrays:
    """
    Align the ES topics of a run by header stamp.

    Parameters
    ----------
    record : RunRecord
        Read with ``decode=True``.

    Returns
    -------
    RunArrays
        One row per plant step (see :class:`RunArrays` for the alignment rules).

    """
    signals = {name: _joint_states(record, name)
               for name in ('y', 'theta', 'theta_hat', 'gradient', 'plant_state')}
    step_stamps = set(signals['y']) | set(signals['plant_state'])
    if not step_stamps:
        step_stamps = set().union(*(set(s) for s in signals.values()))
    stamps = np.array(sorted(step_stamps), dtype=np.int64)
    vectors = [signals[name] for name in ('theta', 'theta_hat', 'gradient')]
    width = max([len(v[1]) for samples in vectors for v in samples.values()] or [0])
    names: List[str] = []
    for samples in vectors:
        for sample_names, values in samples.values():
            if len(values) == width:
                names = sample_names[:width]
                break
        if names:
            break
    plant_names: List[str] = []
    for sample_names, _ in signals['plant_state'].values():
        plant_names.extend(n for n in sample_names if n not in plant_names)
    plant_columns = {}
    for field in plant_names:
        column = np.full(len(stamps), np.nan)
        for row, stamp in enumerate(stamps):
            sample = signals['plant_state'].get(int(stamp))
            if sample is not None and field in sample[0]:
                index = sample[0].index(field)
                if index < len(sample[1]):
                    column[row] = sample[1][index]
        plant_columns[field] = column
    y_true = plant_columns.pop('y_true', np.full(len(stamps), np.nan))
    hold = record.run_info.get('mode') == 'realtime'
    return RunArrays(
        t=stamps / 1e9,  # as timebase.ns_to_time, bit for bit
        stamps=stamps,
        y=_vector_column(signals['y'], stamps, 1)[:, 0],
        y_true=y_true,
        theta=_vector_column(signals['theta'], stamps, width, hold),
        theta_hat=_vector_column(signals['theta_hat'], stamps, width, hold),
        gradient=_vector_column(signals['gradient'], stamps, width, hold),
        plant=plant_columns,
        plant_info=_latest_plant_info(record),
        run_info=record.run_info,
        names=names or [f'theta_{i}' for i in range(width)],
    )

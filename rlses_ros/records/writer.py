"""
Writing a run: an MCAP file in rosbag2's ``ros2`` profile, crash safe.

What rosbag2 (Jazzy, MCAP storage) writes: one ``ros2msg`` schema per message type, one
channel per topic with the metadata ``offered_qos_profiles`` and ``topic_type_hash`` (the
RIHS01 hash of the type), CDR messages, a metadata record ``rosbag2`` with ``ROS_DISTRO``,
and a summary with the statistics record (message counts per channel, first and last log
time) that rosbag2's reader takes its topic list from.  Besides, a metadata record
``rlses_run`` holds the scenario text, every node's parameters, the seed, the package
version, the mode and the plant description.

Crash safety: the writer groups messages in small uncompressed chunks
(:data:`DEFAULT_CHUNK_SIZE`) and *flushes* at least every :data:`DEFAULT_FLUSH_INTERVAL`
seconds: the chunk in progress is closed and written to the operating system, so a writer
killed with SIGKILL loses at most the data of the last flush interval (the kernel keeps what
was written).  Chunks (rather than an unchunked file) keep the per-chunk message index,
which rosbags needs to read messages whose log times are not in arrival order.
"""

import contextlib
import importlib
import json
import os
import time
from typing import Any, BinaryIO, Dict, Iterator, List, Optional

from mcap.writer import CompressionType, Writer
from rlses_ros.core.errors import RecordError

from .cdr import cdr_stamp_ns, serialize
from .msgdefs import message_definition, split_type_name, type_hash

__all__ = ['DEFAULT_CHUNK_SIZE', 'DEFAULT_FLUSH_INTERVAL', 'RUN_METADATA_NAME', 'LIBRARY',
           'ROSBAG2_METADATA_NAME', 'RunWriter', 'package_version', 'ros_distro']

#: bytes after which a chunk is closed even if the flush interval has not passed
DEFAULT_CHUNK_SIZE = 64 * 1024
#: seconds between flushes (chunk closed and written to the OS): the most a SIGKILL loses
DEFAULT_FLUSH_INTERVAL = 0.25
#: name of the metadata record that describes the run
RUN_METADATA_NAME = 'rlses_run'
#: library string written into the MCAP header
LIBRARY = 'rlses_ros'
#: name of rosbag2's metadata record (key ``ROS_DISTRO``)
ROSBAG2_METADATA_NAME = 'rosbag2'


def ros_distro() -> str:
    """Return ``ROS_DISTRO`` of the environment, else ``'jazzy'`` (the distribution targeted)."""
    return os.environ.get('ROS_DISTRO') or 'jazzy'


def package_version() -> str:
    """Return ``rlses_ros.__version__`` or ``'0.1.0'`` when it is not defined."""
    try:
        module = importlib.import_module('rlses_ros')
    except ImportError:
        return '0.1.0'
    return str(getattr(module, '__version__', '0.1.0'))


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
        self._finished = False
        try:
            self._stream: BinaryIO = open(self.path, 'wb')
        except OSError as err:
            raise RecordError(f'{self.path}: cannot be written: {err.strerror}') from None
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=CompressionType.NONE, use_statistics=True)
        with self._disk():
            self._writer.start(profile='ros2',
                               library=library or f'{LIBRARY} {package_version()}')
            # rosbag2 writes this record when it closes the bag; here it comes first, so that
            # a file cut short has it too
            self._writer.add_metadata(ROSBAG2_METADATA_NAME, {'ROS_DISTRO': ros_distro()})
            self._stream.flush()   # a valid (empty) MCAP from the start
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self._sequence: Dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._pending = False
        self.metadata: Dict[str, str] = {}
        self.metadata_written: Optional[Dict[str, str]] = None

    @contextlib.contextmanager
    def _disk(self) -> Iterator[None]:
        """
        Turn a failed write (a full disk, a vanished folder) into RecordError.

        The file then stays as it is (readable up to the last flush) and the writer is
        finished: nothing more is written, :meth:`finish` only closes the file.
        """
        try:
            yield
        except OSError as err:
            self._finished = True
            try:
                self._stream.close()
            except OSError:
                pass
            raise RecordError(f'{self.path}: cannot be written: {err.strerror}; the file '
                              'holds what was written before') from None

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

    def add_channel(self, topic: str, type_name: str, qos_yaml: str = '',
                    topic_type_hash: Optional[str] = None) -> int:
        """
        Register a topic (and its type's schema); return the channel id.

        Parameters
        ----------
        topic : str
            Topic name as recorded (rosbag2 records fully qualified names, e.g. ``/y``).
        type_name : str
            ``pkg/msg/Type``.
        qos_yaml : str
            ``offered_qos_profiles`` metadata (see :func:`rlses_ros.nodes.qos.qos_to_yaml`).
        topic_type_hash : str, optional
            ``topic_type_hash`` metadata: the RIHS01 hash the publishers announce (the
            recorder passes what rclpy reports); default: the hash of the installed type
            description (:func:`~rlses_ros.records.msgdefs.type_hash`).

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
        definition = message_definition(full_type).encode('utf-8')
        with self._disk():
            if full_type not in self._schemas:
                self._schemas[full_type] = self._writer.register_schema(
                    name=full_type, encoding='ros2msg', data=definition)
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding='cdr', schema_id=self._schemas[full_type],
                metadata={'offered_qos_profiles': qos_yaml,
                          'topic_type_hash': topic_type_hash or type_hash(full_type)})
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
        with self._disk():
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
        with self._disk():
            self._writer.add_metadata(RUN_METADATA_NAME, content)
        self.metadata_written = content
        self._pending = True
        return True

    def flush(self) -> None:
        """Close the chunk in progress and hand everything written so far to the OS."""
        if self._finished:
            return
        if self._pending:
            with self._disk():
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
        with self._disk():
            if self.metadata_written is None:
                self.write_metadata()
            self._writer.finish()
            self._finished = True
            self._stream.close()

"""
Reading a run: every record of an MCAP file, also one cut short or never finished.

Records are read in file order with a non-seeking stream reader that stops at the first
incomplete record (:func:`read_run` marks the record ``truncated``).  Messages are decoded
from the ``ros2msg`` schemas stored in the file (``mcap_ros2``'s pure-Python CDR decoder):
reading needs no ROS installation.
"""

import dataclasses
import json
import struct
from typing import Any, BinaryIO, Dict, Iterable, List, Optional, Tuple

from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Channel, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
import numpy as np
from rlses_ros.core.errors import RecordError

from .writer import RUN_METADATA_NAME

__all__ = ['RunRecord', 'read_run', 'MCAP_MAGIC']

#: the first bytes of every MCAP file (version 0)
MCAP_MAGIC = b'\x89MCAP0\r\n'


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
    type_hashes : dict
        Topic -> ``topic_type_hash`` (RIHS01) of its channel ('' when not recorded).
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
    type_hashes: Dict[str, str] = dataclasses.field(default_factory=dict)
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
        Decode messages from the file's ``ros2msg`` schemas (True) or keep their CDR bytes
        (False).  A message that cannot be decoded is kept as bytes.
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
    decoders = _Decoders() if decode else None
    footer = False
    problem = ''
    try:
        raw = open(record.path, 'rb')
    except OSError as err:
        raise RecordError(f'{record.path}: cannot be read: {err.strerror}') from None
    with raw:
        magic = raw.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            raise RecordError(f'{record.path}: ' + (
                'is empty' if not magic else 'not an MCAP file'))
        raw.seek(0)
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
                        record.type_hashes[topic] = channel.metadata.get('topic_type_hash', '')
                        columns[topic] = ([], [], [])
                    data = item.data
                    if decoders is not None:
                        data = decoders.decode(schemas.get(channel.schema_id), channel, data)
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


class _Decoders:
    """CDR decoders made from the schemas of the file (one per schema), bytes on failure."""

    def __init__(self) -> None:
        from mcap_ros2.decoder import DecoderFactory
        self.factory = DecoderFactory()
        self.failed: Dict[int, str] = {}

    def decode(self, schema: Optional[Schema], channel: Channel, data: bytes) -> Any:
        """Return the decoded message, or ``data`` when it cannot be decoded."""
        if schema is None or schema.id in self.failed:
            return data
        try:
            decoder = self.factory.decoder_for(channel.message_encoding, schema)
        except Exception as exc:   # noqa: BLE001 (a schema that does not parse: keep bytes)
            self.failed[schema.id] = str(exc)
            return data
        if decoder is None:
            self.failed[schema.id] = f'no decoder for {channel.message_encoding}'
            return data
        try:
            return decoder(data)
        except Exception:          # noqa: BLE001 (a corrupt message: keep its bytes)
            return data

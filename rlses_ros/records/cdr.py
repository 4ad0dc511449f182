"""
CDR helpers: the stamp at the start of a serialised message, and exact-size serialisation.

Only :func:`serialize` uses rclpy (imported when called): recording needs ROS, reading does
not.
"""

import re
import struct
from typing import Any

from rlses_ros.core.errors import RecordError

__all__ = ['cdr_stamp_ns', 'cdr_frame_id', 'cdr_size', 'serialize']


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


def cdr_frame_id(data: bytes) -> str:
    """
    Return ``header.frame_id`` of a CDR message that starts with a ``std_msgs/Header``.

    After the stamp comes the string: ``uint32`` length (with the terminating NUL), then
    its bytes.  '' when the message is too short to hold one.
    """
    if len(data) < 16:
        return ''
    (length,) = struct.unpack_from('<I' if data[1] & 1 else '>I', data, 12)
    text = data[16:16 + max(0, length - 1)]
    return bytes(text).decode('utf-8', 'replace') if len(text) == max(0, length - 1) else ''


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

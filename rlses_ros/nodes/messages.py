"""
The ES messages: ``sensor_msgs/JointState`` stamped with the step they belong to.

Every ES signal (y, theta, theta_hat, dither, gradient, plant_state) is a JointState whose
``header.stamp`` is the time of its step (:mod:`rlses_ros.core.timebase`), ``name`` the
components and ``position`` the values; :func:`read_vector` checks a received one.

On the loop's hot path the nodes do not build or take apart Python message objects: a
:class:`JointStatePublisher` packs the CDR bytes of a JointState with :mod:`struct` and
publishes them (rclpy publishes ``bytes`` as they are), and the nodes subscribe with
``raw=True`` and read the bytes with :func:`decode_joint_state`.  Both follow the CDR
layout that rmw_fastrtps writes (XCDR1 with a 4-byte encapsulation header, alignment
relative to the end of that header; ``test/test_messages.py`` checks every case against
rclpy's own serialisation), at a tenth of the cost of ``serialize_message`` /
``deserialize_message`` (``benchmarks/lockstep_benchmark.py --profile`` shows the split).
"""

import array
import math
import struct
from typing import NamedTuple, Tuple

import numpy as np
from rlses_ros.core.timebase import stamp_ns
from sensor_msgs.msg import JointState

__all__ = ['joint_state', 'read_vector', 'plain', 'stamp_of', 'Sample',
           'decode_joint_state', 'encode_joint_state', 'encode_clock', 'JointStatePublisher',
           'MalformedMessage']

_LITTLE = b'\x00\x01\x00\x00'        # CDR_LE encapsulation, options 0
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class MalformedMessage(ValueError):
    """A serialised JointState that cannot be read (cut short, inconsistent lengths)."""


class Sample(NamedTuple):
    """A received JointState: stamp (ns), frame_id and the three value arrays."""

    stamp: int
    frame_id: str
    position: Tuple[float, ...]
    velocity: Tuple[float, ...] = ()
    effort: Tuple[float, ...] = ()


def joint_state(ns, names, values, frame_id='', velocity=None):
    """
    Return a JointState stamped with integer nanoseconds ``ns``.

    ``velocity``: a second vector of the same components (the ``gradient`` topic carries
    the gradient estimate there when ``position`` is the Newton step).
    """
    msg = JointState()
    msg.header.stamp.sec = int(ns // 1_000_000_000)
    msg.header.stamp.nanosec = int(ns % 1_000_000_000)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    if velocity is not None:
        msg.velocity = [float(v) for v in velocity]
    return msg


def _pad(offset, size):
    return -offset % size


def _string(text, offset):
    """CDR bytes of a string at body ``offset`` (aligned length, text, NUL); new offset."""
    raw = text.encode('utf-8') + b'\x00'
    pad = _pad(offset, 4)
    return b'\x00' * pad + _U32.pack(len(raw)) + raw, offset + pad + 4 + len(raw)


class _Layout:
    """The constant part of one JointState shape: frame, names, array lengths."""

    def __init__(self, frame_id, names, sizes):
        middle, offset = _string(frame_id, 8)               # after sec, nanosec
        pad = _pad(offset, 4)
        middle += b'\x00' * pad + _U32.pack(len(names))
        offset += pad + 4
        for name in names:
            raw, offset = _string(name, offset)
            middle += raw
        fmt = '<'
        for size in sizes:                                   # position, velocity, effort
            pad = _pad(offset, 4)
            fmt += f'{pad}xI'
            offset += pad + 4
            if size:                                         # aligned only when not empty
                pad = _pad(offset, 8)
                fmt += f'{pad}x{size}d'
                offset += pad + 8 * size
        self.middle = middle
        self.tail = struct.Struct(fmt)
        self.sizes = sizes


_LAYOUTS = {}


def encode_joint_state(ns, names, position, velocity=(), effort=(), frame_id=''):
    """
    Return the CDR bytes (as rmw_fastrtps serialises them) of a JointState.

    ``ns``: the header stamp in integer nanoseconds (>= 0); ``names``: a tuple of str.
    """
    sizes = (len(position), len(velocity), len(effort))
    key = (frame_id, names, sizes)
    layout = _LAYOUTS.get(key)
    if layout is None:
        if len(_LAYOUTS) > 256:
            _LAYOUTS.clear()
        layout = _LAYOUTS[key] = _Layout(frame_id, tuple(names), sizes)
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return b''.join((_LITTLE, _STAMP.pack(sec, nanosec), layout.middle, layout.tail.pack(
        sizes[0], *position, sizes[1], *velocity, sizes[2], *effort)))


def encode_clock(ns):
    """Return the CDR bytes of a ``rosgraph_msgs/Clock`` at ``ns`` (integer nanoseconds)."""
    return _LITTLE + _STAMP.pack(*divmod(int(ns), 1_000_000_000))


def decode_joint_state(data):
    """
    Read the CDR bytes of a JointState; return a :class:`Sample` (names are skipped).

    Raises :class:`MalformedMessage` if the bytes are cut short or inconsistent.
    """
    try:
        if data[1] not in (0, 1) or data[0] != 0:
            raise MalformedMessage(f'unknown CDR encapsulation {bytes(data[:2]).hex()}')
        end = '<' if data[1] == 1 else '>'
        size = len(data) - 4
        sec, nanosec, length = struct.unpack_from(end + 'iII', data, 4)
        offset = 12 + length
        if length < 1 or offset > size:
            raise MalformedMessage('frame_id runs past the end')
        frame_id = bytes(data[16:16 + length - 1]).decode('utf-8', 'replace')
        offset += _pad(offset, 4)
        (count,) = struct.unpack_from(end + 'I', data, 4 + offset)
        offset += 4
        if count > size:
            raise MalformedMessage('more names than bytes')
        for _ in range(count):
            offset += _pad(offset, 4)
            (length,) = struct.unpack_from(end + 'I', data, 4 + offset)
            offset += 4 + length
            if offset > size:
                raise MalformedMessage('a name runs past the end')
        arrays = []
        for _ in range(3):
            offset += _pad(offset, 4)
            (count,) = struct.unpack_from(end + 'I', data, 4 + offset)
            offset += 4
            if count:
                offset += _pad(offset, 8)
                if offset + 8 * count > size:
                    raise MalformedMessage('an array runs past the end')
                arrays.append(struct.unpack_from(f'{end}{count}d', data, 4 + offset))
                offset += 8 * count
            else:
                arrays.append(())
    except (struct.error, IndexError) as exc:
        raise MalformedMessage(f'cut short: {exc}') from None
    return Sample(sec * 1_000_000_000 + nanosec, frame_id, *arrays)


class JointStatePublisher:
    """
    Publish JointStates of fixed component names as CDR bytes (no message objects).

    Wraps an rclpy publisher of ``sensor_msgs/msg/JointState`` created on ``node``; every
    sample carries the run's tag of ``topic`` (``node.seal``, :mod:`rlses_ros.nodes.seal`),
    computed from the values before they are packed.
    """

    def __init__(self, node, topic, names, qos):
        self.publisher = node.create_publisher(JointState, topic, qos)
        self.names = tuple(names)
        self.topic = topic
        self.seal = node.seal

    def publish(self, ns, position, frame_id='', velocity=(), effort=()):
        """Publish one sample stamped ``ns`` (integer nanoseconds), tagged for the run."""
        frame_id = self.seal.frame(self.topic, ns, frame_id, position, velocity, effort)
        self.publisher.publish(encode_joint_state(ns, self.names, position, velocity, effort,
                                                  frame_id))

    def get_subscription_count(self):
        """Return the number of matched subscriptions."""
        return self.publisher.get_subscription_count()

    @property
    def topic_name(self):
        """Return the resolved topic name."""
        return self.publisher.topic_name


def read_vector(msg, n):
    """Return (values, None) for a valid N-vector message, or (None, reason)."""
    values = msg.position
    if len(values) != n:
        return None, 'wrong_length'
    if not all(map(math.isfinite, values)):      # (faster than numpy for a few values)
        return None, 'non_finite'
    return np.array(values, dtype=float), None


def plain(value):
    """Return a parameter value as plain Python (rclpy gives arrays as ``array.array``)."""
    if isinstance(value, array.array):
        return value.tolist()
    return value


def stamp_of(msg):
    """Integer nanoseconds of a message's header stamp (or of a :class:`Sample`)."""
    if isinstance(msg, Sample):
        return msg.stamp
    return stamp_ns(msg.header.stamp)

"""
The nodes' CDR codec of JointState and Clock equals rclpy's serialisation, in every layout.

The nodes publish bytes packed by :func:`rlses_ros.nodes.messages.encode_joint_state` and
read raw subscriptions with :func:`decode_joint_state`; a layout error would corrupt every
message, so both are checked against ``rclpy.serialization`` over frame ids, name lists and
array lengths that cover every alignment case, and bytes cut short are refused.
"""

import itertools
import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rlses_ros.nodes.messages import (decode_joint_state, encode_clock, encode_joint_state,
                                      MalformedMessage)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

FRAMES = ('', 'f', 'abc', 'final', 'abcde')
NAMES = ((), ('y',), ('theta_0', 'theta_1'), ('a', 'bb', 'ccc'), ('x' * 7,))
STAMPS = (0, 1, 10_000_000, 1_797_000_000_123_456_789)


def reference(ns, frame, names, position, velocity, effort):
    """Return the rclpy message of these fields."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    msg.header.frame_id = frame
    msg.name = list(names)
    msg.position, msg.velocity, msg.effort = list(position), list(velocity), list(effort)
    return msg


def arrays(sizes):
    """Return (position, velocity, effort) of the given lengths, with special values."""
    special = [0.5, -1.25, 1e300, -0.0, math.inf, 5e-324]
    return tuple([special[(i + j) % len(special)] for j in range(size)]
                 for i, size in enumerate(sizes))


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('names', NAMES)
def test_encode_and_decode_equal_rclpy_serialisation(frame, names):
    for sizes in itertools.product(range(4), repeat=3):
        position, velocity, effort = arrays(sizes)
        for ns in STAMPS:
            msg = reference(ns, frame, names, position, velocity, effort)
            ours = encode_joint_state(ns, names, position, velocity, effort, frame)
            assert deserialize_message(ours, JointState) == msg, (frame, names, sizes)
            sample = decode_joint_state(serialize_message(msg))
            assert (sample.stamp, sample.frame_id) == (ns, frame)
            assert [list(sample.position), list(sample.velocity), list(sample.effort)] == [
                position, velocity, effort]


def test_nan_survives_both_ways():
    ours = encode_joint_state(5, ('y',), [math.nan])
    assert math.isnan(deserialize_message(ours, JointState).position[0])
    assert math.isnan(decode_joint_state(ours).position[0])


def test_bytes_cut_short_or_inconsistent_are_refused():
    data = encode_joint_state(10, ('theta_0', 'theta_1'), [0.1, 0.2], [1.0, 2.0], [3.0, 4.0],
                              'final')
    assert decode_joint_state(data).effort == (3.0, 4.0)
    for cut in range(len(data)):
        with pytest.raises(MalformedMessage):
            decode_joint_state(data[:cut])
    huge = bytearray(data)
    huge[24:28] = (2 ** 31).to_bytes(4, 'little')      # the name count (after 'final')
    with pytest.raises(MalformedMessage):
        decode_joint_state(bytes(huge))
    with pytest.raises(MalformedMessage):
        decode_joint_state(b'\x07\x07' + data[2:])      # not a CDR encapsulation


def test_clock_encoding_equals_rclpy():
    clock = deserialize_message(encode_clock(1_797_000_000_123_456_789), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (1_797_000_000, 123_456_789)

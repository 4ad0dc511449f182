"""
The ES messages: ``sensor_msgs/JointState`` stamped with the step they belong to.

Every ES signal (y, theta, theta_hat, gradient, plant_state) is a JointState whose
``header.stamp`` is the time of its step (:mod:`rlses_ros.core.timebase`), ``name`` the
components and ``position`` the values; :func:`read_vector` checks a received one.
"""

import array
import math

import numpy as np
from rlses_ros.core.timebase import stamp_ns
from sensor_msgs.msg import JointState

__all__ = ['joint_state', 'read_vector', 'plain', 'stamp_of']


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
    """Integer nanoseconds of a message's header stamp."""
    return stamp_ns(msg.header.stamp)

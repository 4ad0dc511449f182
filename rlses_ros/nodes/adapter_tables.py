"""
The adapters to your own system: parameter tables and their ROS-free logic.

``y_from_topic`` turns one numeric field of any message into the ES measurement ``y``;
``theta_to_params`` applies each theta to parameters of a running node through its
parameter services.  Their tables live here, apart from the node code (which needs rclpy),
so that ``rlses params``, the README generator and the run plan read them without ROS; each
is registered as an :class:`~rlses_ros.core.registry.Executable` through the entry point
group ``rlses_ros.nodes``, like the recorder and the player.  The builders turn resolved
parameters into the small objects the nodes use (:class:`Reading`, :class:`Mapping`), so a
parameter set is checked the same way at start and at run time.
"""

import dataclasses
import math
import re
from typing import List, Optional, Tuple

import numpy as np
from rlses_ros.core.errors import DimensionError, ParameterRangeError
from rlses_ros.core.params import ParamSpec
from rlses_ros.core.registry import Executable

__all__ = ['ADAPTER_NODES', 'Y_FROM_TOPIC_PARAMS', 'THETA_TO_PARAMS_PARAMS', 'Y_FROM_TOPIC',
           'THETA_TO_PARAMS', 'TYPE_PATTERN', 'parse_type_name', 'parse_field',
           'Reading', 'Mapping', 'build_reading', 'build_mapping', 'INTEGER', 'DOUBLE']

#: node names of the adapters in a scenario (``rlses_run: plant: none``)
ADAPTER_NODES = ('y_from_topic', 'theta_to_params')
#: ``pkg/msg/Type``: a ROS package name, the ``msg`` namespace, a CamelCase type
TYPE_PATTERN = re.compile(r'^([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)$')
_SEGMENT = re.compile(r'^([a-z][a-z0-9_]*)(?:\[(\d+)\])?$')
#: rcl_interfaces ParameterType values the adapter sets
DOUBLE, INTEGER = 3, 2

#: the adapters work on the clock of your system: real time (or its /clock) only
_MODE = ParamSpec('mode', 'realtime', "the adapters work on your system's clock: 'realtime' "
                  'only', 'string', choices=('realtime',), read_only=True)

#: parameters of ``y_from_topic`` besides the common ones
Y_FROM_TOPIC_PARAMS = [
    _MODE,
    ParamSpec('topic', '', 'topic of your system to read (an absolute name such as '
              '/robot/cost is not affected by the namespace of the run)', 'string',
              read_only=True),
    ParamSpec('type', 'std_msgs/msg/Float64', "its message type 'pkg/msg/Type' (an installed "
              'message package)', 'string', read_only=True),
    ParamSpec('field', 'data', "dotted path of the numeric field: 'data', 'twist.linear.x', "
              "'position[0]'", 'string', read_only=True),
    ParamSpec('sign', 1, '1: maximise the field, -1: minimise it (y = sign * scale * field)',
              'int', choices=(1, -1)),
    ParamSpec('scale', 1.0, 'positive factor of y = sign * scale * field', low=0.0,
              low_open=True),
    ParamSpec('use_header_stamp', True, "stamp y with the message's header stamp when its "
              'type has a header and the stamp is set (else: the time of receipt)', 'bool',
              read_only=True),
    ParamSpec('reliability', 'best_effort', "QoS of the subscription: 'best_effort' matches "
              "every publisher, 'reliable' only reliable ones", 'string',
              choices=('best_effort', 'reliable'), read_only=True),
    ParamSpec('duration', 0.0, 'length of the run in s from the first y (0: until stopped); '
              "the last y carries frame_id 'final'", low=0.0),
    ParamSpec('start_with_theta', True, 'publish y from the first theta on, as a plant does '
              'in real time (the run and its record start with the loop); false: from the '
              'first message', 'bool', read_only=True),
]

#: parameters of ``theta_to_params`` besides the common ones
THETA_TO_PARAMS_PARAMS = [
    _MODE,
    ParamSpec('target_node', '', 'the node whose parameters theta sets (an absolute name such '
              'as /my_robot/pid)', 'string', read_only=True),
    ParamSpec('parameter_names', [], 'parameter of the target per component of theta '
              '(as many as theta0 has entries)', 'string_array', read_only=True),
    ParamSpec('value_min', [], 'lower bound per component of the values set, on top of the '
              "controller's theta_min (empty: none)", 'double_array'),
    ParamSpec('value_max', [], 'upper bound per component of the values set (empty: none)',
              'double_array'),
    ParamSpec('rate', 100.0, 'at most this many parameter sets per second (Hz): the newest '
              'theta is sent when the previous set is answered', low=0.0, low_open=True,
              high=1000.0, read_only=True),
    ParamSpec('restore_on_exit', True, "restore the target's values read at start when the "
              'node ends (SIGINT, SIGTERM, end of the run); false: leave theta_hat', 'bool'),
    ParamSpec('wait_for_target', 10.0, "s to wait at start for the target's parameter "
              'services', low=0.0),
    ParamSpec('request_timeout', 1.0, 's to wait for the answer to one set (then it is '
              'abandoned and counted)', low=0.0, low_open=True),
]


def parse_type_name(text, where='type'):
    """Return (package, Type) of a ``pkg/msg/Type`` string; raise naming the pattern."""
    match = TYPE_PATTERN.match(text or '')
    if match is None:
        raise ParameterRangeError(
            f"{where}: {text!r} is not allowed: must be 'pkg/msg/Type' of an installed "
            "message package, e.g. 'std_msgs/msg/Float64'")
    return match.group(1), match.group(2)


def parse_field(text, where='field'):
    """Return [(name, index or None), ...] of a dotted field path such as 'a.b[2].c'."""
    steps = []
    for segment in (text or '').split('.'):
        match = _SEGMENT.match(segment)
        if match is None:
            raise ParameterRangeError(
                f'{where}: {text!r} is not allowed: must be a dotted path of field names, '
                "e.g. 'data', 'twist.linear.x' or 'position[0]'")
        steps.append((match.group(1), None if match.group(2) is None else int(match.group(2))))
    return steps


@dataclasses.dataclass(frozen=True)
class Reading:
    """What ``y_from_topic`` reads and how: y = sign * scale * field."""

    topic: str
    type_name: Tuple[str, str]
    path: Tuple[Tuple[str, Optional[int]], ...]
    factor: float

    def value(self, msg):
        """
        Return sign * scale * the field of ``msg``, or raise IndexError.

        IndexError: an index beyond the end of a sequence of this message.
        """
        for name, index in self.path:
            msg = getattr(msg, name)
            if index is not None:
                msg = msg[index]
        return self.factor * float(msg)


def build_reading(p):
    """Build the :class:`Reading` of resolved ``y_from_topic`` parameters ``p``."""
    if not p['topic']:
        raise ParameterRangeError("topic: '' is not allowed: must be the topic to read, "
                                  "e.g. '/robot/cost'")
    return Reading(p['topic'], parse_type_name(p['type']), tuple(parse_field(p['field'])),
                   float(p['sign']) * p['scale'])


@dataclasses.dataclass(frozen=True)
class Mapping:
    """
    How ``theta_to_params`` turns theta into parameter values.

    Each component is clipped into ``[low, high]`` (``value_min``/``value_max``; infinite
    where none is given); an integer parameter of the target gets the nearest integer
    (round half to even), a double the value itself.
    """

    names: Tuple[str, ...]
    low: np.ndarray
    high: np.ndarray

    def clip(self, theta):
        """Return (values clipped into the bounds, True if any was clipped)."""
        theta = np.asarray(theta, dtype=float)
        values = np.clip(theta, self.low, self.high)
        return values, bool(np.any(values != theta))

    @staticmethod
    def convert(values, types):
        """Return the Python values to set: int for INTEGER parameters, else float."""
        return [int(round(v)) if t == INTEGER else float(v) for v, t in zip(values, types)]


def _bound(name, values, n, unbounded):
    if not values:
        return np.full(n, unbounded)
    if len(values) != n:
        raise DimensionError(f'{name}: has {len(values)} entries: must have {n} (one per '
                             'parameter name) or none')
    return np.array(values, dtype=float)


def build_mapping(p):
    """Build the :class:`Mapping` of resolved ``theta_to_params`` parameters ``p``."""
    names: List[str] = list(p['parameter_names'])
    n = len(p['theta0'])
    if not p['target_node']:
        raise ParameterRangeError("target_node: '' is not allowed: must be the node whose "
                                  "parameters theta sets, e.g. '/my_robot/pid'")
    if len(names) != n:
        raise DimensionError(f'parameter_names: {names} has {len(names)} entries: must have '
                             f'{n}, one per component of theta (theta0)')
    if len(set(names)) != n or not all(names):
        raise ParameterRangeError(f'parameter_names: {names} must be distinct, non-empty names')
    low = _bound('value_min', p['value_min'], n, -math.inf)
    high = _bound('value_max', p['value_max'], n, math.inf)
    if np.any(low >= high):
        raise ParameterRangeError(f'value_min: {low.tolist()} must be < value_max '
                                  f'{high.tolist()}')
    return Mapping(tuple(names), low, high)


Y_FROM_TOPIC = Executable(
    'y_from_topic', 'adapter', tuple(Y_FROM_TOPIC_PARAMS), build_reading,
    'publishes y from a numeric field of any topic of your system')
THETA_TO_PARAMS = Executable(
    'theta_to_params', 'adapter', tuple(THETA_TO_PARAMS_PARAMS), build_mapping,
    'applies theta to parameters of a running node through its parameter services, '
    'restoring them at the end')

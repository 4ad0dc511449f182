"""
``y_from_topic``: the ES measurement ``y`` from a numeric field of any topic of your system.

Subscribes ``topic`` (message type ``type``, e.g. ``std_msgs/msg/Float64``) and publishes,
for every message, ``y`` (``sensor_msgs/JointState``, name ``['y']``) with the value
``sign * scale * <field>``, stamped with the message's header stamp when its type has a
header and the stamp is set (``use_header_stamp``), else with the time it was received
(this node's clock: the clock the controller stamps theta with).

The type string must match ``pkg/msg/Type`` and name an installed message package: its
``.msg`` definition is looked up in the installed share folders before its generated Python
module is imported; nothing else is imported or evaluated.  The field path is checked
against the type's declared fields at start: a missing field, a field that is not a
number, or an array without an index (``position[0]``) ends the node with exit code 2 and
one line.  At run time, a value that is NaN or infinite, an index beyond the end of a
sequence, or a stamp not after the previous one is counted (``dropped/<topic>/<reason>``)
and dropped.

Like a plant in real time, it publishes from the first ``theta`` on (``start_with_theta``;
messages before are counted as ``before_start``), so the run's ``duration`` and its record
start with the loop.  With ``duration`` > 0 the y that reaches it (counted from the first
y) carries ``frame_id = 'final'`` and is the last one; ``/diagnostics`` then says
``finished: true``.
"""

import importlib
import math
import re

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rlses_ros.core.errors import ParameterRangeError, TypeNotFoundError
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.records.msgdefs import find_msg_text
from sensor_msgs.msg import JointState

from .adapter_tables import parse_type_name
from .base import ESNode
from .main import run_node
from .messages import joint_state

__all__ = ['YFromTopicNode', 'message_type', 'check_field', 'main']

#: primitive field types whose value is a number
NUMERIC = frozenset(('float', 'double', 'long double', 'int8', 'uint8', 'int16', 'uint16',
                     'int32', 'uint32', 'int64', 'uint64'))
_SEQUENCE = re.compile(r'^sequence<([^,>]+)(?:, *(\d+))?>$')
_ARRAY = re.compile(r'^(.+)\[(\d+)\]$')


def message_type(text):
    """
    Return the message class of ``pkg/msg/Type`` from an installed message package.

    Raises ParameterRangeError (``type: ...``) for any other string, for a type whose
    ``.msg`` definition is not installed and for a module that is not a message type.
    """
    package, name = parse_type_name(text, 'type')
    try:
        find_msg_text(f'{package}/msg/{name}')
    except TypeNotFoundError:
        raise ParameterRangeError(
            f'type: {text!r} is not an installed message type: no {package}/msg/{name}.msg '
            'in the installed share folders (is the package installed and sourced?)') from None
    try:
        cls = getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise ParameterRangeError(f'type: {text!r} cannot be imported: no Python module '
                                  f'{package}.msg with {name}') from None
    if not callable(getattr(cls, 'get_fields_and_field_types', None)):
        raise ParameterRangeError(f'type: {text!r} is not a ROS message type')
    return cls


def _split(field_type):
    """Return (element type, None | 'sequence' | fixed size) of a rosidl field type."""
    match = _SEQUENCE.match(field_type)
    if match:
        return match.group(1).strip(), 'sequence'
    match = _ARRAY.match(field_type)
    if match:
        return match.group(1).strip(), int(match.group(2))
    return field_type, None


def check_field(cls, steps, field_text, type_text):
    """
    Check a parsed field path against the declared fields of ``cls``.

    Raises ParameterRangeError (``field: ...``) naming what is wrong: a missing field (with
    the fields that exist), an array without an index or an index on a non-array, an index
    beyond a fixed-size array, or a last field that is not a number.
    """
    where, current = type_text, cls
    for position, (name, index) in enumerate(steps):
        fields = current.get_fields_and_field_types()
        if name not in fields:
            raise ParameterRangeError(f'field: {field_text!r}: {where} has no field {name!r}: '
                                      f'its fields are {sorted(fields)}')
        element, array = _split(fields[name])
        where = f'{where}.{name}'
        if index is None and array is not None:
            raise ParameterRangeError(f'field: {field_text!r}: {where} is an array '
                                      f'({fields[name]}): give an index, e.g. {name}[0]')
        if index is not None and array is None:
            raise ParameterRangeError(f'field: {field_text!r}: {where} is not an array '
                                      f'({fields[name]}): it takes no index')
        if isinstance(array, int) and index >= array:
            raise ParameterRangeError(f'field: {field_text!r}: {where} has {array} entries: '
                                      f'index {index} is out of range')
        last = position == len(steps) - 1
        if '/' in element:
            package, _, type_name = element.partition('/')
            current = getattr(importlib.import_module(f'{package}.msg'), type_name)
            if last:
                raise ParameterRangeError(
                    f'field: {field_text!r}: {where} is a message ({element}): must be a '
                    f'number field, one of {sorted(current.get_fields_and_field_types())}')
        elif element not in NUMERIC:
            raise ParameterRangeError(f'field: {field_text!r}: {where} is a {element}: must '
                                      f'be a number field ({", ".join(sorted(NUMERIC))})')
        elif not last:
            raise ParameterRangeError(f'field: {field_text!r}: {where} is a {element}: it has '
                                      'no fields')


class YFromTopicNode(ESNode):
    """Node ``y_from_topic``: y = sign * scale * a field of any topic."""

    kind = 'y_from_topic'
    default_name = 'y_from_topic'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.reading = self.build_core()
        cls = self.checked(message_type, self.p['type'])
        self.checked(check_field, cls, self.reading.path, self.p['field'], self.p['type'])
        self.header = cls.get_fields_and_field_types().get('header') == 'std_msgs/Header' \
            and self.p['use_header_stamp']
        self.topic = self.p['topic']
        self.pub = self.create_publisher(JointState, 'y', self.qos)
        reliability = (ReliabilityPolicy.RELIABLE if self.p['reliability'] == 'reliable'
                       else ReliabilityPolicy.BEST_EFFORT)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=reliability,
                         durability=DurabilityPolicy.VOLATILE)
        self.sub = self.create_subscription(cls, self.topic, self.message_callback, qos)
        self.started = not self.p['start_with_theta']
        if not self.started:
            self.theta_sub = self.create_subscription(JointState, 'theta', self.theta_callback,
                                                      self.qos)
        self.gate.bind()
        self.first_ns = self.last_ns = None
        self.last_y = None
        self.received_at = None          # steady time of the newest message (for its age)
        self.finished = False
        self.get_logger().info(
            f'y = {self.reading.factor:g} * {self.p["field"]} of {self.sub.topic_name} '
            f'({self.p["type"]}), stamped with its '
            f'{"header stamp" if self.header else "time of receipt"}')

    def apply_parameters(self, changed):
        """Use a new sign or scale from the next message on."""
        self.reading = self.build_core()

    def theta_callback(self, msg):
        """Start with the first theta of the run (the loop is running)."""
        if self.accept_message('theta', msg) is not None:
            self.started = True

    def message_callback(self, msg):
        """Publish y of one message of the user's topic (or count why it is dropped)."""
        self.counters['received'] += 1
        self.received_at = self.steady.now().nanoseconds
        if self.finished:
            return
        if not self.started or not self.gate.is_open():
            self.counters['before_start'] += 1       # no theta yet, or y's readers unmatched
            return
        try:
            value = self.reading.value(msg)
        except IndexError:
            self.drop(self.topic, 'index_out_of_range')
            return
        if not math.isfinite(value):
            self.drop(self.topic, 'non_finite')
            return
        ns = 0
        if self.header:
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if ns == 0:                                        # no header, or it is not set
            ns = self.get_clock().now().nanoseconds
            self.counters['stamped_on_receipt'] += 1
        if self.last_ns is not None and ns <= self.last_ns:
            self.drop(self.topic, 'old_or_repeated')
            return
        if self.first_ns is None:
            self.first_ns = ns
        final = bool(self.p['duration']) and ns - self.first_ns >= self.p['duration'] * 1e9
        frame = FINAL_FRAME if final else ''
        self.pub.publish(self.sealed('y', joint_state(ns, ['y'], [value], frame)))
        self.counters['published'] += 1
        self.last_ns, self.last_y = ns, value
        if final:
            self.finished = True
            self.get_logger().info(f'run complete after {self.p["duration"]:g} s')
            self.diagnostics_callback()

    def diagnostic_values(self):
        """Return the newest y, the age of the newest message and whether the run is over."""
        out = {'topic': self.sub.topic_name, 'finished': str(self.finished).lower()}
        if self.last_y is not None:
            out['y'] = f'{self.last_y:.9g}'
        if self.received_at is None:
            out['input_stale'] = 'true'
        else:
            age = (self.steady.now().nanoseconds - self.received_at) / 1e9
            out['input_age_s'] = f'{age:.3f}'
            out['input_stale'] = str(age > self.p['stale_timeout']).lower()
        return out


def main(args=None):
    """Entry point of ``y_from_topic``."""
    raise SystemExit(run_node(YFromTopicNode, args))

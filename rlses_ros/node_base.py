"""Shared machinery of the rlses_ros nodes: parameters, messages, diagnostics, main().

Every node is a thin adapter: message -> array -> core call -> message.  What they share
lives here once:

- parameters are declared from the table of :mod:`rlses_ros.params` /
  :mod:`plant_sim_nodes.specs` with a ``ParameterDescriptor`` (description, allowed range);
  values from ``--params-file`` / ``-p`` are validated at start (a bad value ends the node
  with exit code 2 and one line naming node, parameter, value and range), and at run time
  in ``add_on_set_parameters_callback`` (rejected with the reason, the old value stays) and
  applied in ``add_post_set_parameters_callback`` without restarting the node;
- ES signals are ``sensor_msgs/JointState`` stamped with the step time
  (:mod:`rlses_ros.timebase`); :func:`read_vector` checks length and finiteness;
- every node counts what it received and dropped (by reason) and publishes it on
  ``/diagnostics`` once per second of wall time, with a throttled log line per fault;
- :func:`run_node` is the ``main()`` of every executable (Jazzy idiom: ``rclpy.init``,
  spin, catch KeyboardInterrupt / ExternalShutdownException, destroy, ``try_shutdown``).
"""

import collections
import math
import sys

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState

from .errors import RlsesError
from .factory import ALL_PARAMS
from .params import validate
from .qos import es_qos
from .timebase import stamp_ns

__all__ = ['ESNode', 'run_node', 'joint_state', 'read_vector', 'READ_ONLY']

#: parameters that cannot change while a node runs (they fix the timeline or the dimension)
READ_ONLY = ('mode', 'sample_time', 'rate', 'theta0', 'use_sim_time', 'map', 'road',
             'substeps')


def joint_state(ns, names, values, frame_id=''):
    """A JointState stamped with integer nanoseconds ``ns``."""
    msg = JointState()
    msg.header.stamp.sec = int(ns // 1_000_000_000)
    msg.header.stamp.nanosec = int(ns % 1_000_000_000)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def read_vector(msg, n):
    """Return (values, None) for a valid N-vector message, or (None, reason)."""
    values = msg.position
    if len(values) != n:
        return None, 'wrong_length'
    arr = np.array(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        return None, 'non_finite'
    return arr, None


class ESNode(Node):
    """Base node: declared, validated, live-updatable parameters and diagnostics."""

    #: executable kind whose parameter table this node declares (set by subclasses)
    kind = None

    def __init__(self, node_name, **kwargs):
        super().__init__(node_name, **kwargs)
        self.specs = {s.name: s for s in ALL_PARAMS[self.kind]}
        self.p = {}
        for spec in self.specs.values():
            desc = ParameterDescriptor(
                description=spec.description, dynamic_typing=True,
                additional_constraints=f'allowed: {spec.range_text()}',
                read_only=spec.name in READ_ONLY)
            self.declare_parameter(spec.name, spec.default, desc)
            value = self.get_parameter(spec.name).value
            self.p[spec.name] = validate(spec, value, self.get_name())   # raises at start
        self.mode = self.p['mode']
        self.counters = collections.Counter()
        self._last_log = {}
        self.qos = es_qos(self.mode)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.diag_timer = self.create_timer(1.0, self.diagnostics_callback, clock=self.steady)
        self.add_on_set_parameters_callback(self.validate_parameters_callback)
        self.add_post_set_parameters_callback(self.apply_parameters_callback)
        self._warn_unknown_overrides()

    # -- parameters -----------------------------------------------------------------------
    def _warn_unknown_overrides(self):
        known = set(self.specs) | {'use_sim_time', 'start_type_description_service'}
        unknown = sorted(set(self._parameter_overrides) - known)
        if unknown:
            self.get_logger().debug(f'ignoring parameters not used by this node: {unknown}')

    def validate_parameters_callback(self, params):
        """Reject a run-time change that is out of range or inconsistent, with the reason."""
        new = dict(self.p)
        for param in params:
            spec = self.specs.get(param.name)
            if spec is None:
                continue
            try:
                new[param.name] = validate(spec, param.value, self.get_name())
            except RlsesError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        try:
            self.check_parameters(new)
        except (RlsesError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def apply_parameters_callback(self, params):
        """Apply accepted changes to the running core objects."""
        changed = []
        for param in params:
            spec = self.specs.get(param.name)
            if spec is not None:
                self.p[param.name] = validate(spec, param.value, self.get_name())
                changed.append(param.name)
        if changed:
            self.apply_parameters(changed)
            self.get_logger().info(f'parameters changed: {changed}')

    def check_parameters(self, p):
        """Raise if the parameter set ``p`` cannot be used (subclasses build their core)."""

    def apply_parameters(self, changed):
        """Rebuild the core with ``self.p`` keeping its state (subclasses)."""

    # -- faults and diagnostics -----------------------------------------------------------
    def drop(self, topic, reason):
        """Count a dropped message and log it, throttled to one line per 2 s per reason."""
        key = f'dropped/{topic}/{reason}'
        self.counters[key] += 1
        now = self.steady.now().nanoseconds
        if now - self._last_log.get(key, -1e18) > 2e9:
            self._last_log[key] = now
            self.get_logger().warning(
                f'dropped a message on {topic}: {reason} ({self.counters[key]} so far)')

    def diagnostic_values(self):
        """Extra key/values for /diagnostics (subclasses extend)."""
        return {}

    def diagnostics_callback(self):
        """Publish counters and health on /diagnostics."""
        status = DiagnosticStatus()
        status.name = f'{self.get_name()}: rlses_ros {self.kind}'
        status.hardware_id = self.get_fully_qualified_name()
        values = {k: str(v) for k, v in sorted(self.counters.items())}
        values.update({k: str(v) for k, v in self.diagnostic_values().items()})
        faults = sum(v for k, v in self.counters.items() if k.startswith(('dropped/', 'stale')))
        status.level = DiagnosticStatus.WARN if faults else DiagnosticStatus.OK
        status.message = f'{faults} faults' if faults else 'ok'
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.diag_pub.publish(msg)

    def shutdown(self):
        """Release resources before the node is destroyed (subclasses)."""

    @staticmethod
    def stamp_of(msg):
        """Integer nanoseconds of a message's header stamp."""
        return stamp_ns(msg.header.stamp)


def run_node(node_class, args=None, **kwargs):
    """``main()`` of an rlses_ros executable; returns the process exit code."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_class(**kwargs)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RlsesError as exc:
        print(f'[{node_class.default_name}] error: {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def finite_or(value, default=math.nan):
    """Float of ``value`` if finite, else ``default``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return default
    return v if math.isfinite(v) else default


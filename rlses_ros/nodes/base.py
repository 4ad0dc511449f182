"""
The small base of the ES nodes: declared parameters, live changes, faults and diagnostics.

Every node is a thin adapter: message -> array -> core call -> message.  What they share:

- the parameters of the node's executable (:mod:`rlses_ros.core.registry`) are declared
  with a ``ParameterDescriptor`` (description, allowed range; a closed numeric range also
  as ``floating_point_range``/``integer_range``, so ``ros2 param describe`` shows it);
  values from ``--params-file`` / ``-p`` are validated at start (a bad value ends the node
  with exit code 2 and one line naming node, parameter, value and range, an undeclared name
  given to this node the same way, with the closest valid name), and at run time in
  ``add_on_set_parameters_callback`` (rejected with the reason, the old value stays) and
  applied in ``add_post_set_parameters_callback`` without restarting the node;
- every node counts what it received and dropped (by reason) and publishes it on
  ``/diagnostics`` every ``diagnostics_period`` s of wall time (stamped with the node's
  current step in lockstep, with its clock in real time), with a throttled log line per
  fault.

- samples of a run carry the run's tag (:mod:`rlses_ros.nodes.seal`): :meth:`ESNode.sealed`
  tags what the node publishes, :meth:`ESNode.accept` drops a foreign sample
  (``dropped/<topic>/foreign``); loop nodes have a stall detector
  (:mod:`rlses_ros.nodes.stall`) whose ERROR this base reports;
- subscriptions take :func:`~rlses_ros.nodes.qos.reader_qos` (lockstep: keep all);
  :meth:`ESNode.polled_subscription` is a reader the node takes from itself
  (:meth:`ESNode.take_all`) instead of the executor calling it per message (real time).

The start gate (:mod:`rlses_ros.nodes.gate`) and the process main
(:mod:`rlses_ros.nodes.main`) are objects of their own.
"""

import collections
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rlses_ros.core.errors import ParameterRangeError, RlsesError
from rlses_ros.core.params import check_known, COMMON, NODE_MACHINERY, validate
from rlses_ros.core.registry import executable
from rlses_ros.core.timebase import stamp_ns
from sensor_msgs.msg import JointState

from .gate import StartGate
from .main import namespaced_sections, node_overrides
from .messages import plain, Sample, stamp_of
from .qos import es_qos, reader_qos
from .seal import RunSeal

__all__ = ['ESNode', 'RunningStats', 'descriptor', 'declare_validated', 'polled_reader']


def _untaken(data):
    """Ignore a message (a polled subscription: the node takes its messages itself)."""


def polled_reader(node, topic, qos):
    """Return a raw JointState reader of ``topic`` on ``node`` that the executor never sees."""
    sub = node.create_subscription(JointState, topic, _untaken, qos, raw=True)
    node._subscriptions.remove(sub)               # (rclpy keeps no public accessor)
    return sub


class RunningStats:
    """Count, mean, standard deviation and maximum of a stream (Welford's update)."""

    def __init__(self):
        self.count, self.mean, self._m2, self.max = 0, 0.0, 0.0, 0.0

    def add(self, value):
        """Add one value."""
        self.count += 1
        delta = value - self.mean
        self.mean += delta / self.count
        self._m2 += delta * (value - self.mean)
        self.max = max(self.max, value)

    def std(self):
        """Return the (population) standard deviation, 0 before two values."""
        return math.sqrt(self._m2 / self.count) if self.count > 1 else 0.0


def descriptor(spec):
    """Return the ParameterDescriptor of a spec (description, range, read-only)."""
    desc = ParameterDescriptor(
        description=spec.description, dynamic_typing=True,
        additional_constraints=f'allowed: {spec.range_text()}', read_only=spec.read_only)
    closed = spec.closed_range()
    if closed is not None and spec.kind == 'double':
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(closed[0]), to_value=float(closed[1]), step=0.0)]
    elif closed is not None:
        desc.integer_range = [IntegerRange(from_value=int(closed[0]), to_value=int(closed[1]),
                                           step=0)]
    return desc


def declare_validated(node, specs, argv=None):
    """
    Declare ``specs`` on ``node``; return {name: validated value}.

    Raises ParameterRangeError for a value out of range and UnknownParameterError for a
    name that ``argv`` gives this node but no spec declares.  A node in a namespace also
    takes the sections of its parameter files that name it by its bare name
    (:func:`~rlses_ros.nodes.main.namespaced_sections`), as in the root namespace.
    """
    if argv is not None:
        check_known(node_overrides(argv, node.get_fully_qualified_name()),
                    [s.name for s in specs], node.get_name())
    values = {}
    overrides = node._parameter_overrides          # (rclpy keeps no public accessor)
    for name, value in namespaced_sections(argv, node.get_fully_qualified_name()).items():
        overrides[name] = Parameter(name, value=value)
    for spec in specs:
        if spec.name in overrides:              # our message, before rclpy's range check
            validate(spec, plain(overrides[spec.name].value), node.get_name())
        node.declare_parameter(spec.name, spec.default, descriptor(spec))
        values[spec.name] = validate(spec, plain(node.get_parameter(spec.name).value),
                                     node.get_name())
    return values


class ESNode(Node):
    """Base node: declared, validated, live-updatable parameters and diagnostics."""

    #: executable whose parameter table this node declares (set by subclasses)
    kind = None

    def __init__(self, node_name, argv=None, **kwargs):
        super().__init__(node_name, **kwargs)
        self.executable = executable(self.kind)
        self.specs = {s.name: s for s in self.executable.all_specs}
        self.p = declare_validated(self, list(self.specs.values()), argv)
        self.mode = self.p['mode']
        self.counters = collections.Counter()
        self._last_log = {}
        self._ticks = 0               # real-time steps (for the achieved rate)
        self._first_tick = self._last_tick = self._cpu0 = None
        self._intervals = RunningStats()  # s between real-time steps (their jitter)
        self.qos = es_qos(self.mode)
        self.reader_qos = reader_qos(self.mode)
        self.seal = RunSeal()             # the run's key, if the node belongs to a run
        self.watchdog = None              # a StallWatchdog (loop nodes)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.diag_timer = self.create_timer(self.p['diagnostics_period'],
                                            self.diagnostics_callback, clock=self.steady)
        self.add_on_set_parameters_callback(self.validate_parameters_callback)
        self.add_post_set_parameters_callback(self.apply_parameters_callback)
        self.gate = StartGate(self, self.p['start_gate'])
        self.completed = False        # lockstep: the last step of the run is through
        self.polled = []              # subscriptions the node takes from itself

    # -- start and end --------------------------------------------------------------------
    def start_line(self):
        """
        Return the line a node logs on start: role, mode, timeline, dimension, key parameters.

        The key parameters are those of the executable's own table (not the shared timeline
        and process parameters) whose value differs from the default.
        """
        p = self.p
        timeline = (f"T={p['sample_time']:g} s" if self.mode == 'lockstep'
                    else f"rate={p['rate']:g} Hz")
        shared = {s.name for s in COMMON + NODE_MACHINERY}
        key = [f'{s.name}={p[s.name]}' for s in self.executable.specs
               if s.name not in shared and p.get(s.name) != s.default]
        return (f'{self.get_name()} ({self.kind}, {self.executable.role}): {self.mode}, '
                f"{timeline}, theta0={p['theta0']}" + (', ' + ', '.join(key) if key else ''))

    def run_complete(self):
        """Return True once a lockstep run is through and the node should exit by itself."""
        return self.completed and self.mode == 'lockstep' and self.p['exit_when_done']

    # -- parameters -----------------------------------------------------------------------
    def core_params(self, p=None):
        """Return the parameters the core is built from (real time: T = 1/rate)."""
        p = dict(self.p if p is None else p)
        if p['mode'] == 'realtime':
            p['sample_time'] = 1.0 / p['rate']
        return p

    def build_core(self, p=None):
        """Build this node's core object from its parameters; name the node in an error."""
        return self.checked(self.executable.build, self.core_params(p))

    def validate_parameters_callback(self, params):
        """Reject a run-time change that is out of range or inconsistent, with the reason."""
        new = dict(self.p)
        for param in params:
            spec = self.specs.get(param.name)
            if spec is None:
                continue
            try:
                new[param.name] = validate(spec, plain(param.value), self.get_name())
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
                self.p[param.name] = validate(spec, plain(param.value), self.get_name())
                changed.append(param.name)
        if 'diagnostics_period' in changed:
            self.diag_timer.cancel()
            self.destroy_timer(self.diag_timer)
            self.diag_timer = self.create_timer(self.p['diagnostics_period'],
                                                self.diagnostics_callback, clock=self.steady)
        changed = [c for c in changed if c != 'diagnostics_period']
        if changed:
            self.apply_parameters(changed)
            self.get_logger().info(f'parameters changed: {changed}')

    def checked(self, build, *args):
        """
        Return ``build(*args)``; its ValueError becomes one naming this node.

        Core constructors name the parameter (``theta_min: ... must be < theta_max``); the
        node adds its own name, so the start-up error line and the reason of a rejected
        run-time change say which node and which parameter.
        """
        try:
            return build(*args)
        except (RlsesError, ValueError) as exc:
            msg = str(exc)
            if not msg.startswith(f'{self.get_name()}.'):
                msg = f'{self.get_name()}.{msg}'
            raise ParameterRangeError(msg) from None

    def check_parameters(self, p):
        """Raise if the parameter set ``p`` cannot be used: build a core from it."""
        if self.executable.build is not None:
            self.build_core(p)

    def apply_parameters(self, changed):
        """Rebuild the core from ``self.p`` and continue from the old core's state."""

    # -- polled inputs --------------------------------------------------------------------
    def polled_subscription(self, topic, qos):
        """
        Subscribe raw JointStates of ``topic`` that the node takes itself (:meth:`take_all`).

        The executor does not see the reader, so a message does not wake the process: for an
        input that only has to be current at the node's next step (real time: the plant's
        theta at its tick, the estimator's controller samples at the next y), the process
        wakes once per step instead of once per message.  For everyone else it is a reader
        of the node like any other (graph, matching, QoS, start gates).
        """
        sub = polled_reader(self, topic, qos)
        self.polled.append(sub)
        return sub

    @staticmethod
    def take_all(sub):
        """Yield the serialised messages waiting in the polled subscription ``sub``."""
        take = sub.handle.take_message
        while True:
            got = take(sub.msg_type, True)
            if got is None:
                return
            yield got[0]

    def destroy_node(self):
        """Destroy the node with its polled subscriptions."""
        self._subscriptions.extend(self.polled)
        self.polled = []
        super().destroy_node()

    # -- faults and diagnostics -----------------------------------------------------------
    def drop(self, topic, reason):
        """Count a dropped message and log it, throttled to one line per 2 s per reason."""
        key = f'dropped/{topic}/{reason}'
        self.counters[key] += 1
        now = time.monotonic_ns()
        if now - self._last_log.get(key, -1e18) > 2e9:
            self._last_log[key] = now
            self.get_logger().warning(
                f'dropped a message on {topic}: {reason} ({self.counters[key]} so far)')

    def accept(self, topic, stamp, frame_id, position, velocity=(), effort=()):
        """
        Return the frame of a received sample, or None for a foreign one (counted, dropped).

        Foreign: the node has the run's key and the sample's tag is not the run's
        (:mod:`rlses_ros.nodes.seal`).
        """
        frame, genuine = self.seal.check(topic, stamp, frame_id, position, velocity, effort)
        if not genuine:
            self.drop(topic, 'foreign')
            return None
        return frame

    def accept_message(self, topic, msg):
        """:meth:`accept` of a received JointState message or decoded :class:`Sample`."""
        if isinstance(msg, Sample):
            return self.accept(topic, msg.stamp, msg.frame_id, msg.position, msg.velocity,
                               msg.effort)
        return self.accept(topic, stamp_ns(msg.header.stamp), msg.header.frame_id,
                           msg.position, msg.velocity, msg.effort)

    def sealed(self, topic, msg):
        """Return a JointState to publish with the run's tag in its frame_id."""
        return self.seal.seal(topic, msg)

    def waiting_for(self):
        """Return what the node waits for when its loop stalls (loop nodes override)."""
        return 'its inputs'

    def count_tick(self):
        """
        Count a real-time step (a timer tick, or the estimator's update on a y).

        For /diagnostics: ``achieved_rate_hz``, the jitter of the steps
        (``step_interval_std_ms``, ``step_interval_max_ms``) and ``cpu_percent`` (CPU
        time of the process, every thread, in % of one core since the first step).
        """
        now = time.monotonic_ns()
        self._ticks += 1
        if self._first_tick is None:
            self._first_tick = now
            self._cpu0 = time.process_time()
        else:
            self._intervals.add((now - self._last_tick) / 1e9)
        self._last_tick = now

    def achieved_rate(self):
        """Mean timer rate in Hz since the first real-time tick (None before two ticks)."""
        if self._ticks < 2:
            return None
        span = (time.monotonic_ns() - self._first_tick) / 1e9
        return (self._ticks - 1) / span if span > 0 else None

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
        if self.gate.waiting:
            values['start_gate'] = self.gate.status()
        rate = self.achieved_rate()
        if rate is not None:
            values['achieved_rate_hz'] = f'{rate:.1f}'
            values['step_interval_std_ms'] = f'{self._intervals.std() * 1e3:.3f}'
            values['step_interval_max_ms'] = f'{self._intervals.max * 1e3:.3f}'
            span = (time.monotonic_ns() - self._first_tick) / 1e9
            values['cpu_percent'] = f'{100 * (time.process_time() - self._cpu0) / span:.1f}'
        faults = sum(v for k, v in self.counters.items() if k.startswith(('dropped/', 'stale')))
        status.level = DiagnosticStatus.WARN if faults else DiagnosticStatus.OK
        status.message = f'{faults} faults' if faults else 'ok'
        if self.watchdog is not None:
            values.update({k: str(v) for k, v in self.watchdog.values().items()})
            if self.watchdog.stalled is not None:
                status.level = DiagnosticStatus.ERROR
                status.message = f'stalled: {self.watchdog.stalled}'
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        ns = self.diagnostics_stamp_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ns), 1_000_000_000)
        msg.status = [status]
        self.diag_pub.publish(msg)

    def diagnostics_stamp_ns(self):
        """Stamp of /diagnostics: the node's clock (lockstep nodes: their current step)."""
        return self.get_clock().now().nanoseconds

    def shutdown(self):
        """Release resources before the node is destroyed (subclasses)."""

    stamp_of = staticmethod(stamp_of)

"""
Shared machinery of the rlses_ros nodes: parameters, messages, diagnostics, main().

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
  ``/diagnostics`` every ``diagnostics_period`` s of wall time (stamped with the node's
  current step in lockstep, with its clock in real time), with a throttled log line per
  fault;
- :func:`run_node` is the ``main()`` of every executable: ``rclpy.init``, spin, destroy,
  ``try_shutdown``; SIGINT and SIGTERM only set a flag that the spin loop checks, so they
  end the node within :data:`SPIN_PERIOD` s with exit code 0, also in the middle of a busy
  lockstep run.

Three parameters belong to the node machinery rather than to a model, so they are declared
here (:data:`NODE_PARAMS`) and not in the tables: ``diagnostics_period``, ``executor``:
``'events'`` (default), rclpy's EventsExecutor, which takes about a third of the CPU per
message of ``'single_threaded'``, the classic SingleThreadedExecutor (measured with
``benchmarks/lockstep_benchmark.py``).  Both run the callbacks of a node one at a time,
in the order the messages arrive, so the choice never changes the numbers of a run.
And ``start_gate``: 'TOPIC:N' entries that hold the node's first output until its
publisher of TOPIC has N matched subscribers (:meth:`ESNode.init_gate`); ``rlses run``
sets them so that the recorder and its own monitor hear every step from step 0.
"""

import array
import collections
import math
import signal
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from .errors import ParameterRangeError, RlsesError
from .factory import ALL_PARAMS
from .params import ParamSpec, validate
from .qos import es_qos
from .timebase import stamp_ns

__all__ = ['ESNode', 'run_node', 'make_executor', 'joint_state', 'read_vector', 'plain',
           'parse_start_gate', 'GATE_PERIOD',
           'READ_ONLY', 'NODE_PARAMS', 'EXECUTORS', 'SPIN_PERIOD']

#: longest time (s) the spin loop waits before it looks at the stop flag again
SPIN_PERIOD = 0.1

#: executors a node can spin in (parameter ``executor``)
EXECUTORS = ('events', 'single_threaded')

#: parameters of the node machinery, declared by every node besides its table
NODE_PARAMS = [
    ParamSpec('diagnostics_period', 1.0, 'wall-time seconds between /diagnostics messages',
              low=0.0, low_open=True, high=3600.0),
    ParamSpec('executor', 'events', "rclpy executor: 'events' (EventsExecutor, faster) or "
              "'single_threaded' (SingleThreadedExecutor)", 'string', choices=EXECUTORS),
    ParamSpec('start_gate', [], "entries 'TOPIC:N': the node's first output waits until its "
              'publisher of TOPIC has at least N matched subscribers, so that observers '
              'such as the recorder miss nothing ([]: no wait)', 'string_array'),
]

#: how often (s of wall time) a closed start gate is looked at again
GATE_PERIOD = 0.01

#: parameters that cannot change while a node runs (they fix the timeline or the dimension)
READ_ONLY = ('mode', 'sample_time', 'rate', 'theta0', 'use_sim_time', 'map', 'road',
             'substeps', 'executor', 'start_gate')


def parse_start_gate(entries, node_name):
    """Return [(topic, N)] of ``start_gate`` entries 'TOPIC:N'; raise naming a bad one."""
    gate = []
    for entry in entries:
        topic, _, count = entry.rpartition(':')
        try:
            n = int(count)
        except ValueError:
            n = -1
        if not topic or not 0 <= n <= 100:
            raise ParameterRangeError(
                f"{node_name}.start_gate: {entry!r} is not allowed: must be 'TOPIC:N' with "
                'N an integer >= 0 and <= 100')
        gate.append((topic, n))
    return gate


def joint_state(ns, names, values, frame_id=''):
    """Return a JointState stamped with integer nanoseconds ``ns``."""
    msg = JointState()
    msg.header.stamp.sec = int(ns // 1_000_000_000)
    msg.header.stamp.nanosec = int(ns % 1_000_000_000)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def plain(value):
    """Return a parameter value as plain Python (rclpy gives arrays as ``array.array``)."""
    if isinstance(value, array.array):
        return value.tolist()
    return value


def read_vector(msg, n):
    """Return (values, None) for a valid N-vector message, or (None, reason)."""
    values = msg.position
    if len(values) != n:
        return None, 'wrong_length'
    if not all(map(math.isfinite, values)):      # (faster than numpy for a few values)
        return None, 'non_finite'
    return np.array(values, dtype=float), None


class ESNode(Node):
    """Base node: declared, validated, live-updatable parameters and diagnostics."""

    #: executable kind whose parameter table this node declares (set by subclasses)
    kind = None

    def __init__(self, node_name, **kwargs):
        super().__init__(node_name, **kwargs)
        self.specs = {s.name: s for s in ALL_PARAMS[self.kind] + NODE_PARAMS}
        self.p = {}
        for spec in self.specs.values():
            desc = ParameterDescriptor(
                description=spec.description, dynamic_typing=True,
                additional_constraints=f'allowed: {spec.range_text()}',
                read_only=spec.name in READ_ONLY)
            self.declare_parameter(spec.name, spec.default, desc)
            value = self.get_parameter(spec.name).value
            self.p[spec.name] = validate(spec, plain(value), self.get_name())  # raises
        self.mode = self.p['mode']
        self.counters = collections.Counter()
        self._last_log = {}
        self._ticks = 0               # real-time timer ticks (for the achieved rate)
        self._first_tick = None
        self.qos = es_qos(self.mode)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.diag_timer = self.create_timer(self.p['diagnostics_period'],
                                            self.diagnostics_callback, clock=self.steady)
        self.add_on_set_parameters_callback(self.validate_parameters_callback)
        self.add_post_set_parameters_callback(self.apply_parameters_callback)
        self._warn_unknown_overrides()
        self._gate_entries = parse_start_gate(self.p['start_gate'], self.get_name())
        self._gate = []             # (publisher, N) still waited for, bound by init_gate()
        self._held = [] if self._gate_entries else None   # inputs held while it is closed
        self._gate_timer = None

    # -- start gate -----------------------------------------------------------------------
    def init_gate(self):
        """
        Bind the ``start_gate`` entries to this node's publishers (call after creating them).

        A discovery race cannot be waited out by the subscribers: a reader can match a
        writer (and see it in the graph) more than a second before that writer matches the
        reader and sends it anything.  Only the writer knows, so the writer waits.
        """
        if not self._gate_entries:
            return
        publishers = {pub.topic_name: pub for pub in self.publishers}
        bound = []
        for topic, count in self._gate_entries:
            pub = publishers.get(self.resolve_topic_name(topic))
            if pub is None:
                machinery = ('/diagnostics', '/rosout', '/parameter_events')
                names = sorted(n for n in publishers if n not in machinery)
                raise ParameterRangeError(
                    f'{self.get_name()}.start_gate: {topic!r} is not allowed: must be a '
                    f'topic this node publishes: one of {names}')
            bound.append((pub, count))
        self._gate = bound
        self._gate_timer = self.create_timer(GATE_PERIOD, self._gate_poll, clock=self.steady)

    def gate_open(self):
        """Return True once every publisher of ``start_gate`` has its matched subscribers."""
        if self._gate:
            self._gate = [(pub, n) for pub, n in self._gate if pub.get_subscription_count() < n]
            if self._gate:
                return False
            self.get_logger().info('start gate open: every gated publisher is matched')
        return True

    def _gate_poll(self):
        if self.gate_open():
            self._gate_timer.cancel()
            self._release_held()

    def _release_held(self):
        held, self._held = self._held, None
        for callback, msg in held or ():
            callback(msg)

    def gated(self, callback):
        """
        Return ``callback`` for a subscription, holding its messages while the gate is closed.

        Held messages are processed in arrival order as soon as the gate opens; with no
        ``start_gate`` the callback itself is returned (nothing on the hot path).
        """
        if self._held is None:
            return callback

        def hold_until_open(msg):
            if self._held is not None:
                if not self.gate_open():
                    self._held.append((callback, msg))
                    return
                self._release_held()
            callback(msg)
        return hold_until_open

    def gate_status(self):
        """'open', or the publishers still waited for as 'TOPIC matched/N' text."""
        if not self._gate:
            return 'open'
        waiting = ', '.join(f'{pub.topic_name} {pub.get_subscription_count()}/{n}'
                            for pub, n in self._gate)
        return f'waiting: {waiting} ({len(self._held or ())} inputs held)'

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

    def count_tick(self):
        """Count a real-time timer tick (for ``achieved_rate_hz`` in /diagnostics)."""
        self._ticks += 1
        if self._first_tick is None:
            self._first_tick = self.steady.now().nanoseconds

    def achieved_rate(self):
        """Mean timer rate in Hz since the first real-time tick (None before two ticks)."""
        if self._ticks < 2:
            return None
        span = (self.steady.now().nanoseconds - self._first_tick) / 1e9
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
        if self._gate:
            values['start_gate'] = self.gate_status()
        rate = self.achieved_rate()
        if rate is not None:
            values['achieved_rate_hz'] = f'{rate:.1f}'
        faults = sum(v for k, v in self.counters.items() if k.startswith(('dropped/', 'stale')))
        status.level = DiagnosticStatus.WARN if faults else DiagnosticStatus.OK
        status.message = f'{faults} faults' if faults else 'ok'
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

    @staticmethod
    def stamp_of(msg):
        """Integer nanoseconds of a message's header stamp."""
        return stamp_ns(msg.header.stamp)


def make_executor(name, context=None):
    """Return the rclpy executor ``name`` (one of :data:`EXECUTORS`)."""
    if name == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def run_node(node_class, args=None, errors=(RlsesError,), **kwargs):
    """
    Run a node class as the ``main()`` of an executable; return the process exit code.

    0 after SIGINT or SIGTERM, 2 with one line ``[<executable>] error: <node>.<parameter>:
    <value> ...: must be <range>`` on stderr for a parameter that cannot be used, 1 (with a
    traceback) for anything else.  The signal handlers only set a flag that the spin loop
    checks at least every :data:`SPIN_PERIOD` s: no exception is ever raised inside a
    callback or inside rclpy (which can leave rclpy in a broken state), and the node stops
    within that period plus the callback that is running.  (EventsExecutor.spin() of
    Jazzy ignores signals altogether, which is a second reason for the loop.)  ``errors``:
    the exception types reported as that one line (nodes that are not ESNode, such as the
    recorder, add their own); such a node spins in the SingleThreadedExecutor.

    A node with a ``drive(executor, stopped)`` method (the player: it publishes on its own
    schedule) is driven by it first; ``stopped()`` is true once a signal arrived, and the
    method spins the executor itself while it waits.  It returns True to go on spinning
    until a signal, False to end with exit code 0.
    """
    stop = []
    handlers = {sig: signal.signal(sig, lambda signum, frame: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = node_class(**kwargs)
        executor = make_executor(getattr(node, 'p', {}).get('executor', 'single_threaded'))
        executor.add_node(node)
        drive = getattr(node, 'drive', None)
        if drive is None or drive(executor, lambda: bool(stop)):
            while not stop and rclpy.ok():
                executor.spin_once(timeout_sec=SPIN_PERIOD)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f'[{node_class.kind}] error: {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    return code


def finite_or(value, default=math.nan):
    """Float of ``value`` if finite, else ``default``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return default
    return v if math.isfinite(v) else default

"""
``theta_to_params``: apply each theta to parameters of a running node, restore them at the end.

At start the node waits (at most ``wait_for_target`` s) for the parameter services of
``target_node``, reads the current value, type and descriptor of every name in
``parameter_names`` (one per component of theta) and keeps them as the originals; only
then does it subscribe ``theta``, so a controller that waits for its readers starts when
its theta can be applied.  A name the target does not declare, a parameter that is neither
a double nor an integer, or a read-only one ends the node with exit code 2 and one line.

Then, at most ``rate`` times a second, it sends the newest ``theta`` (controller output:
theta_hat + dither) in one ``set_parameters_atomically`` request: clipped into
``value_min`` / ``value_max`` and into the ranges the target declares for those
parameters, as a double for a double parameter and as the nearest integer for an integer
one (round half to even; repeated integers are not sent again).  One request is in flight
at a time; one unanswered after ``request_timeout`` s is abandoned.  The target's own
validation decides: an accepted set is published on ``theta_applied`` (JointState named
like the parameters, stamped when the answer came); a rejected one is counted
(``dropped/theta/rejected_by_target``), its reason is reported on ``/diagnostics``
(``last_rejection``), and the target keeps the last accepted values.

When the node ends (SIGINT, SIGTERM, or ``rlses run`` stopping it at the end of a run) it
restores the originals (``restore_on_exit: true``, the default) or leaves the target at the
newest ``theta_hat`` (the estimate, without the dither), and publishes what it set on
``theta_applied``.  SIGKILL leaves no chance to restore.
"""

import time

from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                SetParametersAtomically)
from rclpy.parameter import Parameter, parameter_value_to_python
from rlses_ros.core.errors import ParameterRangeError
from sensor_msgs.msg import JointState

from .adapter_tables import INTEGER, Mapping
from .base import ESNode
from .main import run_node
from .messages import joint_state, read_vector

__all__ = ['ThetaToParamsNode', 'RESTORE_TIMEOUT', 'main']

#: s to wait for the target's answer to the restoring set at exit (well within the time
#: ``rlses run`` gives a node after SIGINT before it sends SIGTERM)
RESTORE_TIMEOUT = 3.0
_TYPE_NAMES = {getattr(ParameterType, k): k[len('PARAMETER_'):].lower()
               for k in dir(ParameterType) if k.startswith('PARAMETER_')}


class ThetaToParamsNode(ESNode):
    """Node ``theta_to_params``: theta -> parameters of ``target_node``."""

    kind = 'theta_to_params'
    default_name = 'theta_to_params'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.mapping = self.build_core()
        self.n = len(self.mapping.names)
        target = self.p['target_node']
        self.target = target if target.startswith('/') else \
            f'{self.get_namespace().rstrip("/")}/{target}'
        self.clients_ = {
            'list': self.create_client(ListParameters, f'{self.target}/list_parameters'),
            'get': self.create_client(GetParameters, f'{self.target}/get_parameters'),
            'describe': self.create_client(DescribeParameters,
                                           f'{self.target}/describe_parameters'),
            'set': self.create_client(SetParametersAtomically,
                                      f'{self.target}/set_parameters_atomically')}
        self.applied_pub = self.create_publisher(JointState, 'theta_applied', self.qos)
        self.gate.bind()
        self.types = self.original = self.accepted = self.sent = None
        self.target_low = self.target_high = None     # ranges the target declares
        self.latest = self.latest_hat = None
        self.pending = None                           # (future, values, steady ns sent)
        self.last_rejection = ''
        self.executor_ = None
        self.closing = False
        self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback,
                                       clock=self.steady)

    def apply_parameters(self, changed):
        """Use new bounds from the next set on."""
        self.mapping = self.build_core()

    # -- start: read the target's parameters ------------------------------------------------
    def _call(self, client, request, stopped, deadline):
        """Return the response of one service call (None if stopped or past ``deadline``)."""
        future = client.call_async(request)
        while not future.done():
            if stopped() or time.monotonic() > deadline:
                client.remove_pending_request(future)
                return None
            self.executor_.spin_once(timeout_sec=0.05)
        return future.result()

    def _fail(self, why):
        raise ParameterRangeError(f'{self.get_name()}.{why}')

    def drive(self, executor, stopped):
        """Wait for the target and read its parameters (run_node calls this first)."""
        self.executor_ = executor
        wait = self.p['wait_for_target']
        deadline = time.monotonic() + wait
        while not all(c.service_is_ready() for c in self.clients_.values()):
            if stopped():
                return False
            if time.monotonic() > deadline:
                self._fail(f'target_node: {self.target!r} has no parameter services after '
                           f'{wait:g} s (wait_for_target): must be a running node of this '
                           'ROS domain')
            executor.spin_once(timeout_sec=0.05)
        deadline = time.monotonic() + max(wait, self.p['request_timeout'])
        names = list(self.mapping.names)
        listed = self._call(self.clients_['list'], ListParameters.Request(), stopped, deadline)
        values = self._call(self.clients_['get'], GetParameters.Request(names=names), stopped,
                            deadline)
        described = self._call(self.clients_['describe'],
                               DescribeParameters.Request(names=names), stopped, deadline)
        if stopped():
            return False
        if None in (listed, values, described):
            self._fail(f'target_node: {self.target!r} did not answer its parameter services')
        declared = set(listed.result.names)
        missing = [name for name in names if name not in declared]
        if missing:
            self._fail(f'parameter_names: {missing} are not parameters of {self.target}: '
                       f'must be some of {sorted(declared)}')
        self._check_types(names, values.values, described.descriptors)
        self.get_logger().info(
            f'target {self.target}: ' + ', '.join(
                f'{name} = {value} ({_TYPE_NAMES[kind]})' for name, value, kind in
                zip(names, self.original, self.types)) +
            f'; theta is applied at most {self.p["rate"]:g} times a second; the values are '
            + ('restored at exit' if self.p['restore_on_exit'] else 'left at theta_hat at exit'))
        self.accepted = list(self.original)
        while not self.gate.is_open():          # start_gate: theta_applied's readers first
            if stopped():
                return False
            executor.spin_once(timeout_sec=0.05)
        self.publish_applied(self.original)
        # theta is read from now on: the controller, which waits for its readers, starts
        # once the target's values are known (not while nothing could be applied)
        self.create_subscription(JointState, 'theta', self.theta_callback, self.qos)
        self.create_subscription(JointState, 'theta_hat', self.theta_hat_callback, self.qos)
        return True

    def _check_types(self, names, values, descriptors):
        """Keep the originals, types and declared ranges; fail for unusable parameters."""
        self.types, self.original = [], []
        self.target_low, self.target_high = [], []
        for name, value, desc in zip(names, values, descriptors):
            if value.type not in (ParameterType.PARAMETER_DOUBLE, INTEGER):
                self._fail(f'parameter_names: {name!r} of {self.target} is a '
                           f'{_TYPE_NAMES.get(value.type, value.type)} parameter: must be a '
                           'double or an integer')
            if desc.read_only:
                self._fail(f'parameter_names: {name!r} of {self.target} is read-only: must '
                           'be a parameter that can change while the node runs')
            ranges = list(desc.floating_point_range) + list(desc.integer_range)
            self.target_low.append(min((r.from_value for r in ranges), default=-float('inf')))
            self.target_high.append(max((r.to_value for r in ranges), default=float('inf')))
            self.types.append(value.type)
            self.original.append(parameter_value_to_python(value))

    # -- running: theta -> set ------------------------------------------------------------
    def theta_callback(self, msg):
        """Keep the newest valid theta (applied by the timer)."""
        self.counters['received/theta'] += 1
        if self.accept_message('theta', msg) is None:     # not the run's (counted)
            return
        values, reason = read_vector(msg, self.n)
        if reason:
            self.drop('theta', reason)
            return
        self.latest = values

    def theta_hat_callback(self, msg):
        """Keep the newest valid theta_hat (left on the target with restore_on_exit false)."""
        if self.accept_message('theta_hat', msg) is None:
            return
        values, reason = read_vector(msg, self.n)
        if not reason:
            self.latest_hat = values

    def values_of(self, theta):
        """Return (values to set, clipped?) of a theta: bounds, target ranges, types."""
        values, clipped = self.mapping.clip(theta)
        bounded = Mapping(self.mapping.names, self.target_low, self.target_high)
        values, by_target = bounded.clip(values)
        return Mapping.convert(values, self.types), clipped or by_target

    def timer_callback(self):
        """Send the newest theta unless a set is in flight (one at a time, at most at rate)."""
        if self.types is None or self.latest is None or self.closing:
            return
        self.count_tick()
        if self.pending is not None:
            future, _, sent = self.pending
            if self.steady.now().nanoseconds - sent <= self.p['request_timeout'] * 1e9:
                return
            self.clients_['set'].remove_pending_request(future)
            self.pending = None
            self.drop('theta', 'target_timeout')
        values, clipped = self.values_of(self.latest)
        if values == self.sent:
            return                                     # nothing new (an integer repeated)
        if clipped:
            self.counters['clipped'] += 1
        self.send(values)

    def _request(self, values):
        return SetParametersAtomically.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg()
            for name, value in zip(self.mapping.names, values)])

    def send(self, values):
        """Send one set request; its answer arrives in :meth:`set_done_callback`."""
        future = self.clients_['set'].call_async(self._request(values))
        self.pending = (future, values, self.steady.now().nanoseconds)
        self.sent = values
        self.counters['sent'] += 1
        future.add_done_callback(self.set_done_callback)

    def set_done_callback(self, future):
        """Count the target's verdict; publish accepted values on ``theta_applied``."""
        if self.pending is None or self.pending[0] is not future:
            return                                     # abandoned, or answered at exit
        values = self.pending[1]
        self.pending = None
        result = future.result().result
        if result.successful:
            self.accepted = values
            self.counters['applied'] += 1
            self.publish_applied(values)
        else:
            self.last_rejection = result.reason
            self.drop('theta', 'rejected_by_target')

    def publish_applied(self, values):
        """Publish values the target holds now on ``theta_applied``."""
        self.applied_pub.publish(self.sealed('theta_applied', joint_state(
            self.get_clock().now().nanoseconds, self.mapping.names, values)))

    # -- end: restore ---------------------------------------------------------------------
    def shutdown(self):
        """Restore the originals (or leave theta_hat) before the node is destroyed."""
        self.closing = True
        if self.types is None or self.executor_ is None:
            return                                     # never got the target's values
        if self.p['restore_on_exit']:
            values, what = self.original, 'restored'
        elif self.latest_hat is not None:
            values, what = self.values_of(self.latest_hat)[0], 'left at theta_hat'
        else:
            return
        self.pending = None
        future = self.clients_['set'].call_async(self._request(values))
        deadline = time.monotonic() + RESTORE_TIMEOUT
        while not future.done() and time.monotonic() < deadline:
            self.executor_.spin_once(timeout_sec=0.05)
        text = ', '.join(f'{n} = {v}' for n, v in zip(self.mapping.names, values))
        if not future.done():
            self.get_logger().error(f'{self.target} did not answer within '
                                    f'{RESTORE_TIMEOUT:g} s: not {what}: {text}')
        elif not future.result().result.successful:
            self.get_logger().error(f'{self.target} refused {text}: '
                                    f'{future.result().result.reason}')
        else:
            self.publish_applied(values)
            self.get_logger().info(f'{what}: {text} on {self.target}')

    def diagnostic_values(self):
        """Target, originals, the values the target holds, rejections."""
        out = {'target': self.target, 'parameters': ','.join(self.mapping.names),
               'target_ready': str(self.types is not None).lower(),
               'rejected': self.counters['dropped/theta/rejected_by_target']}
        if self.original is not None:
            out['original'] = str(self.original)
            out['applied'] = str(self.accepted)
        if self.last_rejection:
            out['last_rejection'] = self.last_rejection
        return out


def main(args=None):
    """Entry point of ``theta_to_params``."""
    raise SystemExit(run_node(ThetaToParamsNode, args))

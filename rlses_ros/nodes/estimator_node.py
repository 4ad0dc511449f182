"""Gradient estimator node (RLS or demodulation): (y_k, theta_k) -> gradient h_k.

Subscribes ``y`` (JointState, one value) and ``theta`` (N values), publishes ``gradient``
(N values) stamped like its inputs.  Lockstep: y and theta are paired by their stamps and
processed in step order, exactly once per step; a non-finite or wrong-length input, or a
repeated / out-of-order stamp, is counted and dropped and the estimate is held (published
unchanged) for that step, so the loop never stalls and nothing bad reaches the estimate.
Finite but absurd inputs (say y = 1e308) that would overflow the estimator's state reset it
(counted as ``estimator_resets``) instead of poisoning every later estimate.

Restart: a lockstep estimator started mid-run receives the transient-local history of y and
theta (up to :data:`~rlses_ros.qos.LOCKSTEP_DEPTH` steps) and replays it in step order, so
its state catches up to the current step (exactly, when the history reaches back to step 0).
A step whose successor theta_{k+1} is already there has been answered by the estimator that
ran before; its gradient is not published again (counted as ``catch_up_steps``).

Real-time: a timer at ``rate`` updates with the newest y and theta when both are fresh.
"""

import numpy as np
from sensor_msgs.msg import JointState

from ..factory import make_estimator
from ..node_base import ESNode, joint_state, read_vector
from ..timebase import FINAL_FRAME, ns_to_time, step_ns

__all__ = ['EstimatorNode', 'estimate', 'core_finite']

_BUFFER = 4096   # stamps kept while waiting for the partner message


def core_finite(core):
    """Return True if the estimator's estimate and internal state are all finite."""
    arrays = [core.gradient]
    rls = getattr(core, 'rls', None)
    if rls is not None:
        arrays += [rls.x, rls.P, core.z_filter.lowpass.x, core.phi_filter.lowpass.x]
    else:
        arrays += [core.highpass.lowpass.x, core.lowpass.x]
    return all(np.all(np.isfinite(a)) for a in arrays)


def estimate(core, t, y, theta):
    """Update ``core`` with one validated pair; return (gradient, None) or (held, reason).

    If the update leaves a non-finite estimate or state (overflow from finite but absurd
    inputs), the estimator is reset and the estimate before the update is returned.
    """
    held = core.gradient
    grad = core.update(t, y, theta)
    if np.all(np.isfinite(grad)) and core_finite(core):
        return grad, None
    core.reset()
    return held, 'overflow'


class EstimatorNode(ESNode):
    """Common node of ``rls_estimator`` and ``demod_estimator``."""

    default_name = 'estimator'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.core = self.checked(make_estimator, self.kind, self._core_params())
        self.n = len(self.p['theta0'])
        self.names = [f'theta_{i}' for i in range(self.n)]
        self.pub = self.create_publisher(JointState, 'gradient', self.qos)
        self.y_sub = self.create_subscription(JointState, 'y', self.y_callback, self.qos)
        self.theta_sub = self.create_subscription(JointState, 'theta', self.theta_callback,
                                                  self.qos)
        self.ys = {}          # stamp -> (y or None, frame_id)
        self.thetas = {}      # stamp -> theta or None
        self.last = -1        # last processed stamp (ns)
        self.latest_y = self.latest_theta = None
        self.trace_peak = 0.0
        self.dt_ns = step_ns(self.p['sample_time'])
        if self.mode == 'realtime':
            self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback)

    def _core_params(self, p=None):
        p = dict(self.p if p is None else p)
        if p['mode'] == 'realtime':
            p['sample_time'] = 1.0 / p['rate']
        return p

    def check_parameters(self, p):
        """Build an estimator from ``p`` to prove it is consistent."""
        self.checked(make_estimator, self.kind, self._core_params(p))

    def apply_parameters(self, changed):
        """Rebuild the core, keeping the estimate, covariance and filter states."""
        old, new = self.core, make_estimator(self.kind, self._core_params())
        keep = {'initial_covariance', 'initial_gradient'} & set(changed)
        if hasattr(old, 'rls'):
            new.rls.x = old.rls.x.copy()
            if not keep:
                new.rls.P = old.rls.P.copy()
            new.z_filter.lowpass.x = old.z_filter.lowpass.x.copy()
            new.phi_filter.lowpass.x = old.phi_filter.lowpass.x.copy()
            new._started, new._prev = old._started, getattr(old, '_prev', None)
        else:
            new.highpass.lowpass.x = old.highpass.lowpass.x.copy()
            new.lowpass.x = old.lowpass.x.copy()
            new._started = old._started
        self.core = new

    # -- inputs ---------------------------------------------------------------------------
    def y_callback(self, msg):
        """Store y_k (or its fault) by stamp and process the step once theta_k is there."""
        self.counters['received/y'] += 1
        value, reason = read_vector(msg, 1)
        ns = self.stamp_of(msg)
        if reason:
            self.drop('y', reason)
        if self.mode == 'realtime':
            if not reason:
                self.latest_y = (value[0], ns, self.steady.now().nanoseconds)
            return
        if ns <= self.last or ns in self.ys:
            self.drop('y', 'old_or_repeated')
            return
        self.ys[ns] = (None if reason else float(value[0]), msg.header.frame_id)
        if ns in self.thetas:
            self.process(ns)

    def theta_callback(self, msg):
        """Store theta_k (or its fault) by stamp and process the step once y_k is there."""
        self.counters['received/theta'] += 1
        value, reason = read_vector(msg, self.n)
        ns = self.stamp_of(msg)
        if reason:
            self.drop('theta', reason)
        if self.mode == 'realtime':
            if not reason:
                self.latest_theta = (value, ns, self.steady.now().nanoseconds)
            return
        if ns <= self.last or ns in self.thetas:
            self.drop('theta', 'old_or_repeated')
            return
        self.thetas[ns] = None if reason else value
        if ns in self.ys:
            self.process(ns)

    def process(self, ns):
        """Update the estimate with the pair of stamp ``ns`` and publish the gradient.

        Pairs complete in step order (each input stream is ordered), so the only complete
        pair is the newest one; partners older than it can never pair any more.
        """
        y, frame = self.ys.pop(ns)
        theta = self.thetas.pop(ns)
        if y is not None and theta is not None:
            grad, reason = estimate(self.core, ns_to_time(ns), y, theta)
            if reason:
                self.drop('estimate', reason)
                self.counters['estimator_resets'] += 1
            self.counters['updates'] += 1
            self.note_covariance()
        else:
            grad = self.core.gradient                     # held: the fault is dropped
        self.last = ns
        if self.thetas.get(ns + self.dt_ns) is not None and frame != FINAL_FRAME:
            self.counters['catch_up_steps'] += 1          # answered before a restart
        else:
            self.pub.publish(joint_state(ns, self.names, grad, frame))
        if frame == FINAL_FRAME:
            self.diagnostics_callback()                   # final counters right away
        for name, buf in (('y', self.ys), ('theta', self.thetas)):
            while buf and next(iter(buf)) < ns:           # oldest first (arrival order)
                del buf[next(iter(buf))]
                self.drop(name, 'unpaired')
            while len(buf) > _BUFFER:
                del buf[min(buf)]
                self.drop(name, 'buffer_full')

    def note_covariance(self):
        """Keep the peak of tr(P) (RLS), reported in /diagnostics."""
        rls = getattr(self.core, 'rls', None)
        if rls is not None:
            trace = float(np.trace(rls.P))
            if trace > self.trace_peak:
                self.trace_peak = trace

    def timer_callback(self):
        """Real-time update with the newest fresh pair."""
        self.count_tick()
        now = self.steady.now().nanoseconds
        limit = self.p['stale_timeout'] * 1e9
        if (self.latest_y is None or self.latest_theta is None or
                now - self.latest_y[2] > limit or now - self.latest_theta[2] > limit):
            self.counters['stale_input_ticks'] += 1
            return
        ns = self.latest_y[1]
        if ns <= self.last:
            return                                            # nothing new since last tick
        grad, reason = estimate(self.core, ns_to_time(ns), self.latest_y[0],
                                self.latest_theta[0])
        if reason:
            self.drop('estimate', reason)
            self.counters['estimator_resets'] += 1
        self.counters['updates'] += 1
        self.note_covariance()
        self.last = ns
        self.pub.publish(joint_state(ns, self.names, grad))

    def diagnostic_values(self):
        """Estimate, and for RLS the covariance (now and its peak) and the excitation |phi|."""
        out = {'gradient': np.array2string(self.core.gradient, precision=6)}
        rls = getattr(self.core, 'rls', None)
        if rls is not None:
            out['covariance_trace'] = f'{np.trace(rls.P):.6g}'
            out['covariance_trace_peak'] = f'{self.trace_peak:.6g}'
            out['covariance_max_eig'] = f'{np.max(np.linalg.eigvalsh(rls.P)):.6g}'
            out['excitation_phi_norm'] = f'{np.linalg.norm(self.core.phi):.6g}'
            out['forgetting_suspended_steps'] = rls.forgetting_suspended
        return out

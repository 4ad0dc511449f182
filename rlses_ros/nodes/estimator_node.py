"""Gradient estimator node (RLS or demodulation): (y_k, theta_k) -> gradient h_k.

Subscribes ``y`` (JointState, one value) and ``theta`` (N values), publishes ``gradient``
(N values) stamped like its inputs.  Lockstep: y and theta are paired by their stamps and
processed in step order, exactly once per step; a non-finite or wrong-length input, or a
repeated / out-of-order stamp, is counted and dropped and the estimate is held (published
unchanged) for that step, so the loop never stalls and nothing bad reaches the estimate.
Real-time: a timer at ``rate`` updates with the newest y and theta when both are fresh.
"""

import numpy as np
from sensor_msgs.msg import JointState

from ..factory import make_estimator
from ..node_base import ESNode, joint_state, read_vector
from ..timebase import FINAL_FRAME, ns_to_time

__all__ = ['EstimatorNode']

_BUFFER = 4096   # stamps kept while waiting for the partner message


class EstimatorNode(ESNode):
    """Common node of ``rls_estimator`` and ``demod_estimator``."""

    default_name = 'estimator'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.core = make_estimator(self.kind, self._core_params())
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
        self.ticks = 0
        if self.mode == 'realtime':
            self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback)

    def _core_params(self, p=None):
        p = dict(self.p if p is None else p)
        if p['mode'] == 'realtime':
            p['sample_time'] = 1.0 / p['rate']
        return p

    def check_parameters(self, p):
        """Build an estimator from ``p`` to prove it is consistent."""
        make_estimator(self.kind, self._core_params(p))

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
        """Store y_k (or its fault) by stamp and process what is complete."""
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
        self.process()

    def theta_callback(self, msg):
        """Store theta_k (or its fault) by stamp and process what is complete."""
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
        self.process()

    def process(self):
        """Update the estimate for every stamp that has both inputs, in order."""
        ready = sorted(set(self.ys) & set(self.thetas))
        for ns in ready:
            y, frame = self.ys.pop(ns)
            theta = self.thetas.pop(ns)
            if y is not None and theta is not None:
                grad = self.core.update(ns_to_time(ns), y, theta)
                self.counters['updates'] += 1
            else:
                grad = self.core.gradient                     # held: the fault is dropped
            self.last = ns
            self.pub.publish(joint_state(ns, self.names, grad, frame))
        if ready:   # forget partners older than what was processed (they never pair)
            for buf in (self.ys, self.thetas):
                for old in [s for s in buf if s <= self.last]:
                    del buf[old]
                    self.drop('y' if buf is self.ys else 'theta', 'unpaired')
        for buf in (self.ys, self.thetas):
            while len(buf) > _BUFFER:
                del buf[min(buf)]

    def timer_callback(self):
        """Real-time update with the newest fresh pair."""
        self.ticks += 1
        now = self.steady.now().nanoseconds
        limit = self.p['stale_timeout'] * 1e9
        if (self.latest_y is None or self.latest_theta is None or
                now - self.latest_y[2] > limit or now - self.latest_theta[2] > limit):
            self.counters['stale_input_ticks'] += 1
            return
        ns = self.latest_y[1]
        if ns <= self.last:
            return                                            # nothing new since last tick
        grad = self.core.update(ns_to_time(ns), self.latest_y[0], self.latest_theta[0])
        self.counters['updates'] += 1
        self.last = ns
        self.pub.publish(joint_state(ns, self.names, grad))

    def diagnostic_values(self):
        """Estimate, and for RLS the covariance and the excitation level |phi|."""
        out = {'gradient': np.array2string(self.core.gradient, precision=6)}
        rls = getattr(self.core, 'rls', None)
        if rls is not None:
            out['covariance_trace'] = f'{np.trace(rls.P):.6g}'
            out['covariance_max_eig'] = f'{np.max(np.linalg.eigvalsh(rls.P)):.6g}'
            out['excitation_phi_norm'] = f'{np.linalg.norm(self.core.phi):.6g}'
            out['forgetting_suspended_steps'] = rls.forgetting_suspended
        return out

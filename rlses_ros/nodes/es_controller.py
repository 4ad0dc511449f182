"""ES controller node: theta_hat' = k h_theta, theta = theta_hat + S(t) (eqs. miso_controllaw, miso).

Subscribes ``gradient`` (JointState, N values), publishes ``theta`` (applied, with dither)
and ``theta_hat``.  Lockstep: after the gradient of step k arrives it publishes theta_{k+1};
it starts with theta_0 once ``wait_for_subscribers`` subscribers matched ``theta``.  A
gradient that is non-finite or of the wrong length is counted and dropped and theta_hat is
held for that step.  Real-time: a timer at ``rate`` integrates the newest gradient, holds
theta_hat while the gradient is older than ``stale_timeout`` and resumes when it returns.
"""

import numpy as np
from sensor_msgs.msg import JointState

from ..factory import make_controller
from ..node_base import ESNode, joint_state, read_vector, run_node
from ..timebase import FINAL_FRAME, ns_to_time, step_ns

__all__ = ['ControllerNode', 'main']


class ControllerNode(ESNode):
    """The ES controller of rlses_ros."""

    kind = 'es_controller'
    default_name = 'controller'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.core = make_controller(self._core_params())
        self.n = self.core.n
        self.names = [f'theta_{i}' for i in range(self.n)]
        self.theta_pub = self.create_publisher(JointState, 'theta', self.qos)
        self.theta_hat_pub = self.create_publisher(JointState, 'theta_hat', self.qos)
        self.sub = self.create_subscription(JointState, 'gradient', self.gradient_callback,
                                            self.qos)
        self.step = 0
        self.finished = False
        self.latest = None          # real-time: (gradient, receive time ns)
        self.ticks = 0
        if self.mode == 'lockstep':
            self.dt_ns = step_ns(self.p['sample_time'])
            self.start_timer = self.create_timer(0.01, self.start_callback, clock=self.steady)
        else:
            self.t0 = self.get_clock().now().nanoseconds
            self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback)
            self.first_tick = None

    def _core_params(self, p=None):
        p = dict(self.p if p is None else p)
        if p['mode'] == 'realtime':
            p['sample_time'] = 1.0 / p['rate']
        return p

    def check_parameters(self, p):
        """Build a controller from ``p`` to prove it is consistent."""
        make_controller(self._core_params(p))

    def apply_parameters(self, changed):
        """Rebuild the core keeping theta_hat (clipped into new bounds)."""
        old = self.core
        self.core = make_controller(self._core_params())
        self.core.reset(old.theta_hat)
        self.core.saturation_count = old.saturation_count
        self.core.rate_limited_count = old.rate_limited_count

    # -- lockstep -------------------------------------------------------------------------
    def start_callback(self):
        """Publish theta_0 once enough subscribers matched ``theta``."""
        if self.theta_pub.get_subscription_count() < self.p['wait_for_subscribers']:
            return
        self.start_timer.cancel()
        self.publish(0)

    def publish(self, step):
        """Publish theta and theta_hat of ``step``."""
        ns = step * self.dt_ns
        theta = self.core.theta(ns_to_time(ns))
        self.theta_pub.publish(joint_state(ns, self.names, theta))
        self.theta_hat_pub.publish(joint_state(ns, self.names, self.core.theta_hat))
        self.counters['published'] += 1

    def gradient_callback(self, msg):
        """Integrate the gradient of the current step (lockstep) or keep it (real-time)."""
        self.counters['received/gradient'] += 1
        values, reason = read_vector(msg, self.n)
        if self.mode == 'realtime':
            if reason:
                self.drop('gradient', reason)
            else:
                self.latest = (values, self.steady.now().nanoseconds)
            return
        ns = self.stamp_of(msg)
        expected = self.step * self.dt_ns
        if self.finished or ns < expected:
            self.drop('gradient', 'old_or_repeated')
            return
        if ns > expected:
            self.drop('gradient', 'unexpected_step')
            return
        if reason:
            self.drop('gradient', reason)           # hold theta_hat for this step
        else:
            self.core.update(values)
        if msg.header.frame_id == FINAL_FRAME:
            self.finished = True
            return
        self.step += 1
        self.publish(self.step)

    # -- real time ------------------------------------------------------------------------
    def timer_callback(self):
        """Integrate the newest fresh gradient; hold theta_hat while it is stale."""
        now = self.steady.now().nanoseconds
        self.ticks += 1
        if self.first_tick is None:
            self.first_tick = now
        fresh = (self.latest is not None and
                 now - self.latest[1] <= self.p['stale_timeout'] * 1e9)
        if fresh:
            self.core.update(self.latest[0])
        else:
            self.counters['stale_gradient_ticks'] += 1
        ns = self.get_clock().now().nanoseconds
        theta = self.core.theta((ns - self.t0) / 1e9)
        self.theta_pub.publish(joint_state(ns, self.names, theta))
        self.theta_hat_pub.publish(joint_state(ns, self.names, self.core.theta_hat))

    def diagnostic_values(self):
        """Saturation, step and achieved rate."""
        out = {'step': self.step, 'saturation_count': self.core.saturation_count,
               'rate_limited_count': self.core.rate_limited_count,
               'saturated': ','.join(str(int(s)) for s in self.core.saturated),
               'theta_hat': np.array2string(self.core.theta_hat, precision=6)}
        if self.mode == 'realtime' and self.first_tick is not None and self.ticks > 1:
            span = (self.steady.now().nanoseconds - self.first_tick) / 1e9
            out['achieved_rate_hz'] = f'{(self.ticks - 1) / span:.1f}' if span > 0 else 'nan'
        return out


def main(args=None):
    """Entry point of ``es_controller``."""
    raise SystemExit(run_node(ControllerNode, args))


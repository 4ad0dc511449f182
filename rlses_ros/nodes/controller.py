"""
ES controller node: theta_hat' = k h_theta, theta = theta_hat + S(t).

The law of eqs. miso_controllaw and miso.  The controller is the one source of the dither:
with every theta_k it publishes the dither sample it added.

Subscribes ``gradient`` (JointState, N values); publishes, all with the same stamp,
``theta`` (applied, with dither), ``dither`` (``position`` = the unit signal
u_i = sin(w_i t + phi_i), ``effort`` = the amplitude a_i, so S_i = a_i u_i; ``velocity`` =
the dither time t in s, the same for every component) and ``theta_hat``.  Lockstep: after
the gradient of step k arrives it publishes step k+1 (dither time t_{k+1} = its stamp); it
starts with step 0 once ``wait_for_subscribers`` subscribers matched ``theta``.  A gradient
that is non-finite or of the wrong length, or that would make theta_hat non-finite, is
counted and dropped and theta_hat is held for that step.

Real-time: a timer at ``rate`` (running once ``wait_for_subscribers`` subscribers matched
``theta``) integrates the newest gradient over the time since its previous tick while the
gradient is fresh, and publishes theta, dither and theta_hat stamped with the clock; the
dither time counts from its first tick (t = 0 there).  While the gradient is older than
``stale_timeout`` theta_hat is held (``gradient_stale: true`` in /diagnostics), and
integration resumes with the next gradient that arrives (e.g. from a restarted estimator).
The gradient of the plant's last step (``frame_id`` 'final') ends the run: the timer stops,
theta_hat returns to its value at that step (what a tick between the step and the
gradient's arrival integrated is undone) and is published once more, stamped with the
step and marked 'final', so the record and the controller end on the same theta_hat.
"""

import collections

import numpy as np
from rlses_ros.core.timebase import FINAL_FRAME, ns_to_time, step_ns
from sensor_msgs.msg import JointState

from .base import ESNode
from .main import run_node
from .messages import decode_joint_state, JointStatePublisher, MalformedMessage, read_vector

__all__ = ['ControllerNode', 'integrate', 'main']

#: real time: theta_hat samples kept to undo the ticks after the plant's last step
_SENT = 64


def integrate(core, values, dt=None):
    """
    Integrate one validated gradient into ``core``; return None or why it was refused.

    ``dt``: the time integrated over (default: the core's sample time).  A gradient so large
    that theta_hat would overflow (possible only without bounds) is refused and theta_hat
    keeps its value.
    """
    old = core.theta_hat.copy()
    core.update(values, dt)
    if not np.isfinite(core.theta_hat).all():
        core.theta_hat = old
        return 'overflow'
    return None


class ControllerNode(ESNode):
    """The ES controller of rlses_ros."""

    kind = 'es_controller'
    default_name = 'controller'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.core = self.build_core()
        self.n = self.core.n
        self.names = tuple(f'theta_{i}' for i in range(self.n))
        self.theta_pub = JointStatePublisher(self, 'theta', self.names, self.qos)
        self.dither_pub = JointStatePublisher(self, 'dither', self.names, self.qos)
        self.theta_hat_pub = JointStatePublisher(self, 'theta_hat', self.names, self.qos)
        self.sub = self.create_subscription(JointState, 'gradient', self.gradient_callback,
                                            self.qos, raw=True)
        self.gate.bind()          # step 0 waits for `theta_hat`, `dither` too (start_gate)
        self.step = 0
        self.finished = False
        self.latest = None          # real-time: (gradient, receive time ns)
        self.stale = False
        if self.mode == 'lockstep':
            self.dt_ns = step_ns(self.p['sample_time'])
            self.start_timer = self.create_timer(0.01, self.start_callback, clock=self.steady)
        else:
            self.t0 = None          # stamp of the first sample: dither time 0
            self.last_ns = None     # stamp of the previous tick
            self.sent = collections.deque(maxlen=_SENT)     # (stamp, theta_hat) published
            self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback)

    def apply_parameters(self, changed):
        """Rebuild the core keeping theta_hat (clipped into new bounds) and its counters."""
        state = self.core.state()
        self.core = self.build_core()
        self.core.set_state(state)

    def publish(self, ns, t):
        """Publish theta, the dither sample and theta_hat stamped ``ns``, dither time ``t``."""
        theta, dither = self.core.output(t)                   # theta = theta_hat + a u
        self.theta_pub.publish(ns, theta)                     # first: the loop waits for it
        self.dither_pub.publish(ns, dither.unit, velocity=(t,) * self.n,
                                effort=dither.amplitude)
        self.theta_hat_pub.publish(ns, self.core.theta_hat)
        self.counters['published'] += 1

    def read(self, data):
        """Decode a gradient message; return (sample, values, reason)."""
        self.counters['received/gradient'] += 1
        try:
            msg = decode_joint_state(data)
        except MalformedMessage:
            return None, None, 'malformed'
        values, reason = read_vector(msg, self.n)
        return msg, values, reason

    # -- lockstep -------------------------------------------------------------------------
    def start_callback(self):
        """Publish step 0 once enough subscribers matched ``theta``."""
        if self.theta_pub.get_subscription_count() < self.p['wait_for_subscribers'] or \
                not self.gate.is_open():
            return
        self.start_timer.cancel()
        self.publish(0, 0.0)

    def gradient_callback(self, data):
        """Integrate the gradient of the current step (lockstep) or keep it (real-time)."""
        msg, values, reason = self.read(data)
        if msg is None:
            self.drop('gradient', reason)
            return
        if self.mode == 'realtime':
            self.realtime_gradient(msg, values, reason)
            return
        if reason:
            self.drop('gradient', reason)
        ns = msg.stamp
        expected = self.step * self.dt_ns
        if self.finished or ns < expected:
            self.drop('gradient', 'old_or_repeated')
            return
        if ns > expected:
            self.drop('gradient', 'unexpected_step')
            return
        if not reason:                              # else: hold theta_hat for this step
            reason = integrate(self.core, values)
            if reason:
                self.drop('gradient', reason)
        if msg.frame_id == FINAL_FRAME:
            self.finished = True
            self.diagnostics_callback()
            return
        self.step += 1
        ns = self.step * self.dt_ns
        self.publish(ns, ns_to_time(ns))

    # -- real time ------------------------------------------------------------------------
    def realtime_gradient(self, msg, values, reason):
        """Keep the newest valid gradient; end the run at the plant's last step."""
        if self.finished:
            self.drop('gradient', 'old_or_repeated')
            return
        if reason:
            self.drop('gradient', reason)
        else:
            self.latest = (values, self.steady.now().nanoseconds)
        if msg.frame_id == FINAL_FRAME:
            self.finish(msg.stamp)

    def finish(self, ns):
        """Stop at the plant's last step ``ns``: theta_hat of that step, published 'final'."""
        self.finished = True
        self.timer.cancel()
        while self.sent and self.sent[-1][0] > ns:            # ticks after the last step
            self.sent.pop()
        if self.sent:
            self.core.theta_hat = self.sent[-1][1].copy()
        self.theta_hat_pub.publish(ns, self.core.theta_hat, FINAL_FRAME)
        self.get_logger().info('the plant reported its last step: stopped')
        self.diagnostics_callback()

    def timer_callback(self):
        """Integrate the newest fresh gradient since the last tick; publish the samples."""
        if self.t0 is None and (
                self.theta_pub.get_subscription_count() < self.p['wait_for_subscribers'] or
                not self.gate.is_open()):
            return
        self.count_tick()
        ns = self.get_clock().now().nanoseconds
        if self.t0 is None:
            self.t0 = ns
        now = self.steady.now().nanoseconds
        fresh = (self.latest is not None and
                 now - self.latest[1] <= self.p['stale_timeout'] * 1e9)
        if self.last_ns is not None:
            if fresh:
                dt = min(ns - self.last_ns, int(self.p['stale_timeout'] * 1e9)) / 1e9
                reason = integrate(self.core, self.latest[0], dt)
                if reason:
                    self.drop('gradient', reason)
            else:
                self.counters['stale_gradient_ticks'] += 1
        self.last_ns = ns
        if fresh == self.stale and self.latest is not None:
            self.stale = not fresh
            if self.stale:
                self.get_logger().warning('gradient stale: holding theta_hat')
            else:
                self.get_logger().info('gradient fresh again: integrating')
        self.publish(ns, ns_to_time(ns - self.t0))
        self.sent.append((ns, self.core.theta_hat.copy()))

    def diagnostics_stamp_ns(self):
        """Lockstep: the time of the current step."""
        if self.mode == 'lockstep':
            return self.step * self.dt_ns
        return super().diagnostics_stamp_ns()

    def diagnostic_values(self):
        """Saturation, step, theta_hat and (real time) the freshness of the gradient."""
        out = {'step': self.step, 'saturation_count': self.core.saturation_count,
               'rate_limited_count': self.core.rate_limited_count,
               'saturated': ','.join(str(int(s)) for s in self.core.saturated),
               'theta_hat': np.array2string(self.core.theta_hat, precision=6),
               'finished': str(self.finished).lower()}
        if self.mode == 'realtime':
            out['gradient_stale'] = str(self.latest is None or self.stale).lower()
            if self.latest is not None:
                age = (self.steady.now().nanoseconds - self.latest[1]) / 1e9
                out['gradient_age_s'] = f'{age:.3f}'
        return out


def main(args=None):
    """Entry point of ``es_controller``."""
    raise SystemExit(run_node(ControllerNode, args))

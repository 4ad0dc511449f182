"""
ES controller node: theta_hat' = k h_theta, theta = theta_hat + S(t).

The law of eqs. miso_controllaw and miso.

Subscribes ``gradient`` (JointState, N values), publishes ``theta`` (applied, with dither)
and ``theta_hat``.  Lockstep: after the gradient of step k arrives it publishes theta_{k+1};
it starts with theta_0 once ``wait_for_subscribers`` subscribers matched ``theta``.  A
gradient that is non-finite or of the wrong length, or that would make theta_hat
non-finite, is counted and dropped and theta_hat is held for that step.  Real-time: a timer
at ``rate`` (running once ``wait_for_subscribers`` subscribers matched ``theta``) integrates
the newest gradient while it is fresh; while it is older than ``stale_timeout`` theta_hat is
held (``gradient_stale: true`` in /diagnostics), and integration resumes with the next
gradient that arrives (e.g. from a restarted estimator).

A controller restarted in a running lockstep loop resumes at the loop's step
(:meth:`ControllerNode.resume`); a foreign gradient (not tagged by the run) is dropped; the
stall detector reports a gradient that does not come (:mod:`rlses_ros.nodes.stall`).
"""

import numpy as np
from rlses_ros.core.timebase import FINAL_FRAME, ns_to_time, step_ns
from sensor_msgs.msg import JointState

from .base import ESNode
from .main import run_node
from .messages import joint_state, read_vector
from .stall import StallWatchdog

__all__ = ['ControllerNode', 'integrate', 'main']


def integrate(core, values):
    """
    Integrate one validated gradient into ``core``; return None or why it was refused.

    A gradient so large that theta_hat would overflow (possible only without bounds) is
    refused and theta_hat keeps its value.
    """
    old = core.theta_hat.copy()
    core.update(values)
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
        self.names = [f'theta_{i}' for i in range(self.n)]
        self.theta_pub = self.create_publisher(JointState, 'theta', self.qos)
        self.theta_hat_pub = self.create_publisher(JointState, 'theta_hat', self.qos)
        self.sub = self.create_subscription(JointState, 'gradient', self.gradient_callback,
                                            self.reader_qos)
        self.gate.bind()          # theta_0 waits for `theta_hat` too (start_gate)
        self.step = 0
        self.integrated = 0         # lockstep: gradients taken (0: the step can be adopted)
        self.finished = False
        self.watchdog = StallWatchdog(self)
        self.latest = None          # real-time: (gradient, receive time ns)
        self.stale = False
        if self.mode == 'lockstep':
            self.dt_ns = step_ns(self.p['sample_time'])
            self.start_timer = self.create_timer(0.01, self.start_callback, clock=self.steady)
        else:
            self.t0 = None
            self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback)

    def apply_parameters(self, changed):
        """Rebuild the core keeping theta_hat (clipped into new bounds) and its counters."""
        state = self.core.state()
        self.core = self.build_core()
        self.core.set_state(state)

    # -- lockstep -------------------------------------------------------------------------
    def start_callback(self):
        """Publish theta_0 once enough subscribers matched ``theta``."""
        if self.theta_pub.get_subscription_count() < self.p['wait_for_subscribers'] or \
                not self.gate.is_open():
            return
        self.start_timer.cancel()
        self.publish(0)

    def publish(self, step):
        """Publish theta and theta_hat of ``step``."""
        ns = step * self.dt_ns
        theta = self.core.theta(ns_to_time(ns))
        self.theta_pub.publish(self.sealed('theta', joint_state(ns, self.names, theta)))
        self.theta_hat_pub.publish(self.sealed('theta_hat', joint_state(
            ns, self.names, self.core.theta_hat)))
        self.counters['published'] += 1
        self.watchdog.step()

    def gradient_callback(self, msg):
        """Integrate the gradient of the current step (lockstep) or keep it (real-time)."""
        self.counters['received/gradient'] += 1
        ns = self.stamp_of(msg)
        frame = self.accept('gradient', ns, msg.header.frame_id, msg.position, msg.velocity,
                            msg.effort)
        if frame is None:
            return
        values, reason = read_vector(msg, self.n)
        if self.mode == 'realtime':
            if reason:
                self.drop('gradient', reason)
            else:
                self.latest = (values, self.steady.now().nanoseconds)
            return
        if reason:
            self.drop('gradient', reason)
        expected = self.step * self.dt_ns
        if ns > expected and not reason and not self.integrated and not self.finished and \
                ns % self.dt_ns == 0:
            self.resume(ns)
            expected = ns
        if self.finished or ns < expected:
            self.drop('gradient', 'old_or_repeated')
            return
        if ns > expected:
            self.drop('gradient', 'unexpected_step')
            return
        self.integrated += 1
        if not reason:                              # else: hold theta_hat for this step
            reason = integrate(self.core, values)
            if reason:
                self.drop('gradient', reason)
        if frame == FINAL_FRAME:
            self.finished = self.completed = True
            self.watchdog.finish()
            self.diagnostics_callback()
            return
        self.step += 1
        self.publish(self.step)

    def resume(self, ns):
        """
        Join a running loop at the step of the first gradient (a restarted controller).

        A controller started while the loop runs receives the transient-local history of
        ``gradient``, which begins at step 0 in a run shorter than the history (then
        nothing is adopted: the history is integrated from theta0 and theta_hat is exactly
        that of the controller before) or later: then it takes the step of the oldest
        gradient and integrates from there, starting from theta0 (the estimate of the
        controller before is gone with it).  Every theta it publishes while it catches up
        is one the loop already had (dropped there as old); the first new one moves it.
        """
        self.step = ns // self.dt_ns
        self.counters['resumed_at_step'] = self.step
        self.get_logger().warning(
            f'resuming at step {self.step} (t = {ns_to_time(ns):g} s): the gradient history '
            'starts there; theta_hat restarts from theta0')

    def waiting_for(self):
        """Return what the controller waits for when the loop stalls."""
        if self.mode == 'realtime':
            return 'a fresh gradient'
        return f'the gradient of t = {ns_to_time(self.step * self.dt_ns):g} s'

    # -- real time ------------------------------------------------------------------------
    def timer_callback(self):
        """Integrate the newest fresh gradient; hold theta_hat while it is stale."""
        if self.t0 is None:
            if self.theta_pub.get_subscription_count() < self.p['wait_for_subscribers'] or \
                    not self.gate.is_open():
                return
            self.t0 = self.get_clock().now().nanoseconds
        self.count_tick()
        now = self.steady.now().nanoseconds
        fresh = (self.latest is not None and
                 now - self.latest[1] <= self.p['stale_timeout'] * 1e9)
        if fresh:
            reason = integrate(self.core, self.latest[0])
            if reason:
                self.drop('gradient', reason)
            self.watchdog.step()
        else:
            self.counters['stale_gradient_ticks'] += 1
        if fresh == self.stale and self.latest is not None:
            self.stale = not fresh
            if self.stale:
                self.get_logger().warning('gradient stale: holding theta_hat')
            else:
                self.get_logger().info('gradient fresh again: integrating')
        ns = self.get_clock().now().nanoseconds
        theta = self.core.theta((ns - self.t0) / 1e9)
        self.theta_pub.publish(self.sealed('theta', joint_state(ns, self.names, theta)))
        self.theta_hat_pub.publish(self.sealed('theta_hat', joint_state(
            ns, self.names, self.core.theta_hat)))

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
               'theta_hat': np.array2string(self.core.theta_hat, precision=6)}
        if self.mode == 'realtime':
            out['gradient_stale'] = str(self.latest is None or self.stale).lower()
            if self.latest is not None:
                age = (self.steady.now().nanoseconds - self.latest[1]) / 1e9
                out['gradient_age_s'] = f'{age:.3f}'
        return out


def main(args=None):
    """Entry point of ``es_controller``."""
    raise SystemExit(run_node(ControllerNode, args))

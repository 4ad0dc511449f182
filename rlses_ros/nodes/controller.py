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

Real-time: a sampled-data loop on the plant's clock.  Each gradient (one per plant sample,
stamped with its y) is integrated over the interval between its stamp and the previous
gradient's (the plant's sample interval; 1/``rate`` for the first and after a gap longer
than ``stale_timeout``), and answered at once with theta, dither and theta_hat stamped with
the clock: the sample reaches the plant before its next step, and the estimator pairs that
step's y with it.  A timer at ``rate`` starts the loop (once ``wait_for_subscribers``
subscribers matched ``theta``) and publishes on its own only while no fresh gradient comes:
before the first, and while the gradient is older than ``stale_timeout`` (theta_hat held,
``gradient_stale: true`` in /diagnostics; integration resumes with the next gradient, e.g.
from a restarted estimator).  While the gradients come, the timer does not tick at ``rate``
(a wake-up of the process per period for nothing): it fires when the newest gradient turns
stale, ``stale_timeout`` after it came, and from then on at ``rate`` again.  (The gradients
do not restart it: a restart wakes the executor's timer thread, once per step; the timer
set ``stale_timeout`` after the first fresh gradient finds, when it fires, the newer one
and is set again to the time that one turns stale, so it fires about once per
``stale_timeout`` while the gradients come.)  The dither runs on the plant's time line, like
lockstep: the sample that answers the gradient of a plant step stamped s has the dither time
s - s_0 + 1/``rate`` (s_0: the plant's first step), the time of the step it is for; until
the first gradient the timer repeats the first sample (t = 0: the plant may start seconds
after the controller), later its samples advance t by the clock.
The gradient of the plant's last step (``frame_id`` 'final') ends the run: the timer stops,
theta_hat returns to its value at that step (a sample published after the step is undone)
and is published once more, stamped with the step and marked 'final', so the record and
the controller end on the same theta_hat.

A controller restarted in a running lockstep loop resumes at the loop's step
(:meth:`ControllerNode.resume`); a foreign gradient (not tagged by the run) is dropped; the
stall detector reports a gradient that does not come (:mod:`rlses_ros.nodes.stall`).
"""

import collections
import time

import numpy as np
from rlses_ros.core.timebase import FINAL_FRAME, ns_to_time, step_ns
from sensor_msgs.msg import JointState

from .base import ESNode
from .main import run_node
from .messages import decode_joint_state, JointStatePublisher, MalformedMessage, read_vector
from .stall import StallWatchdog

__all__ = ['ControllerNode', 'integrate', 'main']

#: real time: theta_hat samples kept to undo the ticks after the plant's last step
_SENT = 64
#: real time: shortest wait (ns) of the timer that watches for a stale gradient
_MIN_WAIT_NS = 1_000_000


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
                                            self.reader_qos, raw=True)
        self.gate.bind()          # step 0 waits for `theta_hat`, `dither` too (start_gate)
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
            self.t0 = None          # stamp of the first sample
            self.origin = None      # stamp of the first gradient: the plant's first step
            self.last_gradient_ns = None                    # stamp of the last integrated
            self.last_sample = None                         # (stamp, dither time) published
            self.sent = collections.deque(maxlen=_SENT)     # (stamp, theta_hat) published
            self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback)
            self.timer_ns = self.timer.timer_period_ns
            self.watching = False   # the timer waits for the newest gradient to turn stale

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
        if self.mode == 'lockstep':                           # (real time: each gradient)
            self.watchdog.step()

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
        """
        Publish step 0 once enough subscribers matched ``theta``.

        Not if the node already took gradients (a controller restarted in a running loop
        receives the history while it waits for its readers): its steps are published as
        it integrates them, and a step 0 now would carry the theta_hat of a later step.
        """
        if self.theta_pub.get_subscription_count() < self.p['wait_for_subscribers'] or \
                not self.gate.is_open():
            return
        self.start_timer.cancel()
        if self.integrated or self.step:
            return                  # restarted: caught up on the history already
        self.publish(0, 0.0)

    def gradient_callback(self, data):
        """Integrate the gradient of the current step (lockstep) or keep it (real-time)."""
        msg, values, reason = self.read(data)
        if msg is None:
            self.drop('gradient', reason)
            return
        frame = self.accept_message('gradient', msg)
        if frame is None:
            return
        if self.mode == 'realtime':
            self.realtime_gradient(msg, frame, values, reason)
            return
        if reason:
            self.drop('gradient', reason)
        ns = msg.stamp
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
        ns = self.step * self.dt_ns
        self.publish(ns, ns_to_time(ns))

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
    def realtime_gradient(self, msg, frame, values, reason):
        """Integrate a gradient over the plant's interval since the last one; answer it."""
        ns = msg.stamp
        if self.finished or self.t0 is None or (
                self.last_gradient_ns is not None and ns <= self.last_gradient_ns):
            self.drop('gradient', 'old_or_repeated')
            return
        if reason:
            self.drop('gradient', reason)
        else:
            stale_ns = int(self.p['stale_timeout'] * 1e9)
            gap = None if self.last_gradient_ns is None else ns - self.last_gradient_ns
            dt = gap / 1e9 if gap is not None and gap <= stale_ns else 1.0 / self.p['rate']
            reason = integrate(self.core, values, dt)
            if reason:
                self.drop('gradient', reason)
            self.latest = (values, time.monotonic_ns())
            self.last_gradient_ns = ns
            self.note_freshness(True)
            self.watchdog.step()
            if not self.watching:                             # fire once it turns stale
                self.timer_period(self.p['stale_timeout'])
                self.watching = True
        if frame == FINAL_FRAME:
            self.finish(ns)
            return
        if self.origin is None:
            self.origin = ns
        self.publish_now(ns_to_time(ns - self.origin) + 1.0 / self.p['rate'])

    def publish_now(self, t=None):
        """
        Publish theta, dither and theta_hat stamped with the clock; keep theta_hat.

        ``t``: the dither time, that of the plant step the sample is for; default: the last
        sample's advanced by the clock (the first sample: 0).
        """
        self.count_tick()
        ns = self.get_clock().now().nanoseconds
        if self.t0 is None:
            self.t0 = ns
        if t is None:
            t = 0.0 if self.last_sample is None else self.last_sample[1] + ns_to_time(
                ns - self.last_sample[0])
        self.publish(ns, t)
        self.last_sample = (ns, t)
        self.sent.append((ns, self.core.theta_hat.copy()))

    def finish(self, ns):
        """Stop at the plant's last step ``ns``: theta_hat of that step, published 'final'."""
        self.finished = True
        self.watchdog.finish()
        self.timer.cancel()
        while self.sent and self.sent[-1][0] > ns:            # samples after the last step
            self.sent.pop()
        if self.sent:
            self.core.theta_hat = self.sent[-1][1].copy()
        self.theta_hat_pub.publish(ns, self.core.theta_hat, FINAL_FRAME)
        self.get_logger().info('the plant reported its last step: stopped')
        self.diagnostics_callback()

    def note_freshness(self, fresh):
        """Log when the gradient turns stale or fresh again."""
        if fresh == self.stale and self.latest is not None:
            self.stale = not fresh
            if self.stale:
                self.get_logger().warning('gradient stale: holding theta_hat')
            else:
                self.get_logger().info('gradient fresh again: integrating')

    def timer_callback(self):
        """Start the loop; while no fresh gradient answers, publish the held theta_hat."""
        if self.t0 is None and (
                self.theta_pub.get_subscription_count() < self.p['wait_for_subscribers'] or
                not self.gate.is_open()):
            return
        now = time.monotonic_ns()
        stale_ns = int(round(self.p['stale_timeout'] * 1e9))
        fresh = self.latest is not None and now - self.latest[1] <= stale_ns
        self.note_freshness(fresh)
        if fresh:                      # the gradients drive the samples: fire when it is stale
            self.timer_period(max(stale_ns - (now - self.latest[1]), _MIN_WAIT_NS) / 1e9)
            return
        self.watching = False
        self.timer_period(1.0 / self.p['rate'], restart=False)
        if self.latest is not None:
            self.counters['stale_gradient_ticks'] += 1
        self.publish_now(0.0 if self.origin is None else None)   # (not started: step 0's)

    def timer_period(self, seconds, restart=True):
        """Let the real-time timer fire every ``seconds`` s (``restart``: counted from now)."""
        ns = int(round(seconds * 1e9))
        if self.timer_ns != ns:
            self.timer.timer_period_ns = self.timer_ns = ns
        if restart:
            self.timer.reset()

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
        if self.mode == 'lockstep':                 # the wait for step 0's readers is over
            out['started'] = str(self.start_timer.is_canceled()).lower()
        if self.mode == 'realtime':
            out['gradient_stale'] = str(self.latest is None or self.stale).lower()
            if self.latest is not None:
                age = (time.monotonic_ns() - self.latest[1]) / 1e9
                out['gradient_age_s'] = f'{age:.3f}'
        return out


def main(args=None):
    """Entry point of ``es_controller``."""
    raise SystemExit(run_node(ControllerNode, args))

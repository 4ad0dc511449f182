"""
Gradient estimator nodes (RLS, demodulation, Newton): (y_k, theta_k, dither_k) -> h_k.

Subscribes ``y`` (JointState, one value), ``theta`` and ``dither`` (N values each, from the
controller, with equal stamps), publishes ``gradient`` (N values) stamped like y:
``position`` is the estimator's output, what the controller integrates (the gradient
estimate, or the Newton step with ``output: newton``), ``velocity`` the gradient estimate
itself (the same as ``position`` unless the output is the Newton step), so a record and a
live view show both.  The estimator has no dither of its own: the perturbation S = a u and
its dither time come with every controller sample (``dither``: ``position`` = u,
``effort`` = a, ``velocity`` = t), and y is paired with the sample that was applied when y
was measured (:mod:`rlses_ros.core.pairing`, parameter ``input_delay``).

Lockstep: y_k and the controller sample of step k - m (m = input_delay / T; normally 0) are
paired by their stamps and processed in step order, exactly once per step; a non-finite or
wrong-length input, or a repeated / out-of-order stamp, is counted and dropped and the
estimate is held (published unchanged) for that step, so the loop never stalls and nothing
bad reaches the estimate.  Finite but absurd inputs (say y = 1e308) that would overflow the
estimator's state reset it (counted as ``estimator_resets``) instead of poisoning every
later estimate.

Restart: a lockstep estimator started mid-run receives the transient-local history of y,
theta and dither (up to :data:`~rlses_ros.qos.LOCKSTEP_DEPTH` steps) and replays it in step
order, so its state catches up to the current step (exactly, when the history reaches back
to step 0).  Steps are processed strictly in order, from the first valid theta on, so a
pair that is complete before its turn (two bad messages stamped with a later step, say)
waits for it.  A replayed step whose successor theta_{k+1} is already buffered has been
answered by the estimator that ran before: its gradient is not published again
(``catch_up_steps``); otherwise (it depends on which history arrives first) the controller
drops the repeat.

Real-time: event-driven on y, one update per plant sample.  The controller's samples (theta,
dither) are taken when a y comes, not when they come (one wake-up of the process per step
instead of three).  Each y is paired with the newest
controller sample stamped at or before y's stamp minus ``input_delay`` (the sample the plant
held when it measured y); a y without one (before the first sample) is counted as
``unpaired_y``, a y whose sample is older than ``stale_timeout`` as ``stale_input_steps``,
and neither changes the estimate.  The gradient carries y's stamp and frame (the plant's
'final' reaches the controller).

Inputs of a run must carry its tag (a foreign sample is dropped before anything else,
``dropped/<topic>/foreign``); a stamp more than :data:`LEAD` steps ahead of the loop is
dropped before it is buffered; the buffers hold at most :data:`LEAD` stamps each and, when
full, give up the stamp farthest ahead.  The stall detector reports a step that does not
come (:mod:`rlses_ros.nodes.stall`).
"""

import math

import numpy as np
from rlses_ros.core.dither import DitherSample
from rlses_ros.core.errors import DimensionError, ParameterRangeError
from rlses_ros.core.pairing import delay_ns, HeldSamples
from rlses_ros.core.timebase import FINAL_FRAME, ns_to_time, step_ns
from sensor_msgs.msg import JointState

from .base import ESNode, RunningStats
from .main import run_node
from .messages import decode_joint_state, JointStatePublisher, MalformedMessage, read_vector
from .qos import LOCKSTEP_DEPTH
from .stall import StallWatchdog

__all__ = ['LEAD', 'EstimatorNode', 'RLSEstimatorNode', 'DemodEstimatorNode',
           'NewtonDemodEstimatorNode', 'estimate', 'read_dither', 'rls_main', 'demod_main',
           'newton_demod_main']

#: steps a buffered input may be ahead of the loop: the deepest history a writer keeps
LEAD = LOCKSTEP_DEPTH


def estimate(core, t, y, theta, dither):
    """
    Update ``core`` with one validated step; return (output, None) or (held, reason).

    If the update leaves a non-finite output or state (overflow from finite but absurd
    inputs), the estimator is reset and its output before the update is returned.  A dither
    the estimator cannot use (an amplitude 0 where it divides by it) leaves the estimator
    as it was (reason ``zero_amplitude``).
    """
    held = core.output
    if np.any(dither.amplitude <= 0):
        saved = core.state()
        try:
            out = core.update(t, y, theta, dither)
        except ParameterRangeError:
            core.set_state(saved)
            return held, 'zero_amplitude'
    else:
        out = core.update(t, y, theta, dither)
    if np.isfinite(out).all() and core.finite():
        return out, None
    core.reset()
    return held, 'overflow'


def read_dither(msg, n):
    """
    Return ((t, DitherSample), None) of a valid ``dither`` message, or (None, reason).

    ``position`` = u (N values), ``effort`` = a (N values >= 0), ``velocity`` = the dither
    time t (N equal values), all finite.
    """
    unit, reason = read_vector(msg, n)
    if reason:
        return None, reason
    if len(msg.effort) != n or len(msg.velocity) != n:
        return None, 'wrong_length'
    t = msg.velocity[0]
    if not (all(map(math.isfinite, msg.effort)) and math.isfinite(t)):   # (numpy is slower
        return None, 'non_finite'                                          # for a few values)
    amplitude = np.array(msg.effort, dtype=float)
    if min(msg.effort) < 0:
        return None, 'negative_amplitude'
    return (float(t), DitherSample(unit, amplitude)), None


class EstimatorNode(ESNode):
    """Common node of ``rls_estimator``, ``demod_estimator`` and ``newton_demod_estimator``."""

    default_name = 'estimator'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.core = self.build_core()
        self.n = len(self.p['theta0'])
        self.delay_ns = self.checked(delay_ns, self.p)
        self.names = tuple(f'theta_{i}' for i in range(self.n))
        self.pub = JointStatePublisher(self, 'gradient', self.names, self.qos)
        realtime = self.mode == 'realtime'
        callbacks = {'y': self.realtime_y_callback if realtime else self.y_callback,
                     'theta': self.theta_callback, 'dither': self.dither_callback}
        if realtime:              # theta and dither are taken when y comes (one wake-up)
            self.samples = [self.polled_subscription('theta', self.reader_qos),
                            self.polled_subscription('dither', self.reader_qos)]
            del callbacks['theta'], callbacks['dither']
        self.subs = [self.create_subscription(JointState, topic, self.gate.wrap(callback),
                                              self.reader_qos, raw=True)
                     for topic, callback in callbacks.items()]
        self.gate.bind()          # inputs wait until `gradient` is matched (start_gate)
        self.ys = {}          # lockstep: stamp -> (y or None for a fault, frame_id)
        self.thetas = {}      # stamp -> (theta or None for a fault, '')
        self.dithers = {}     # stamp -> ((t, DitherSample) or None for a fault, '')
        self.last = -1        # last processed y stamp (ns)
        self.start = None     # stamp of the first step (the first valid theta)
        self.held = HeldSamples()                     # real time
        self.lag = RunningStats()                     # real time: y stamp - sample stamp
        self.trace_peak = 0.0
        self.dt_ns = step_ns(self.p['sample_time'])
        self.watchdog = StallWatchdog(self)

    def apply_parameters(self, changed):
        """
        Rebuild the core and continue from the old core's state.

        The state is the estimate, the covariance, the filters and the input lag.  A new
        ``initial_covariance`` or ``initial_gradient`` restarts the covariance from the new
        P0; a change of the model's structure (``model``, ``hessian``: another
        number of coefficients) starts the new estimator afresh.
        """
        old, new = self.core, self.build_core()
        fresh_p = bool({'initial_covariance', 'initial_gradient'} & set(changed))
        if type(old) is not type(new):
            self.get_logger().info('estimator model changed: starting afresh')
        else:
            try:
                new.set_state(old.state(), covariance=not fresh_p)
            except DimensionError:
                self.get_logger().info('estimator model changed: starting afresh')
        self.core = new

    # -- inputs ---------------------------------------------------------------------------
    def decode(self, topic, data):
        """Count and decode a message of ``topic``; None (counted as dropped) if malformed."""
        self.counters[f'received/{topic}'] += 1
        try:
            return decode_joint_state(data)
        except MalformedMessage:
            self.drop(topic, 'malformed')
            return None

    def y_callback(self, data):
        """Lockstep: keep y_k (or its fault) by stamp and process the steps that are complete."""
        msg = self.decode('y', data)
        if msg is None:
            return
        frame = self.accept_message('y', msg)
        if frame is None:
            return
        value, reason = read_vector(msg, 1)
        if reason:
            self.drop('y', reason)
        if self.keep('y', self.ys, msg.stamp, None if reason else float(value[0]), frame,
                     self.last):
            self.advance()

    def theta_callback(self, data):
        """Keep theta_k (or its fault) by stamp and process the steps that are complete."""
        msg = self.decode('theta', data)
        if msg is None or self.accept_message('theta', msg) is None:
            return
        value, reason = read_vector(msg, self.n)
        if reason:
            self.drop('theta', reason)
        if self.mode == 'realtime':
            if not reason and not self.held.put(msg.stamp, 0, value):
                self.drop('theta', 'old_or_repeated')
            return
        if self.keep('theta', self.thetas, msg.stamp, None if reason else value, '',
                     self.last - self.delay_ns):
            if self.start is None and not reason:
                self.start = msg.stamp                    # the run starts at the first theta
                self.prune()
            self.advance()

    def dither_callback(self, data):
        """Keep the dither sample of theta_k (or its fault) by stamp."""
        msg = self.decode('dither', data)
        if msg is None or self.accept_message('dither', msg) is None:
            return
        value, reason = read_dither(msg, self.n)
        if reason:
            self.drop('dither', reason)
        if self.mode == 'realtime':
            if not reason and not self.held.put(msg.stamp, 1, value):
                self.drop('dither', 'old_or_repeated')
            return
        if self.keep('dither', self.dithers, msg.stamp, value, '',
                     self.last - self.delay_ns):
            self.advance()

    def keep(self, topic, buf, ns, value, frame, last):
        """
        Buffer an input of stamp ``ns`` (None: a fault); return False if it is dropped.

        Dropped: a stamp already processed (``<= last``), off the step grid, or already
        buffered; a valid value replaces a buffered fault of its stamp (a bad message does
        not take the slot of the good one that follows); a stamp more than :data:`LEAD` steps
        ahead of the loop (``far_ahead``: no writer of the run can be that far ahead, not
        even the history a restarted node receives).  The buffer holds at most :data:`LEAD`
        stamps; when it is full the stamp farthest ahead goes (``buffer_full``), never the
        one the loop needs next.
        """
        old = buf.get(ns)
        if ns <= last or ns % self.dt_ns or (old is not None and (
                value is None or old[0] is not None)):
            self.drop(topic, 'old_or_repeated' if ns % self.dt_ns == 0 else 'off_step')
            return False
        ref = self.last if self.last >= 0 else self.start
        if ref is not None and ns > ref + LEAD * self.dt_ns:
            self.drop(topic, 'far_ahead')
            return False
        if old is None and len(buf) >= LEAD:
            farthest = max(buf)
            self.drop(topic, 'buffer_full')
            if ns > farthest:
                return False
            del buf[farthest]
        buf[ns] = (value, frame)
        return True

    # -- lockstep -------------------------------------------------------------------------
    def complete(self, ns):
        """Return True if y of stamp ``ns`` and its controller sample are all there."""
        source = ns - self.delay_ns
        return ns in self.ys and (source < self.start or (
            source in self.thetas and source in self.dithers))

    def prune(self):
        """Drop what was buffered before the first step was known and is far ahead of it."""
        limit = self.start + LEAD * self.dt_ns
        for name, buf in (('y', self.ys), ('theta', self.thetas), ('dither', self.dithers)):
            for stamp in [s for s in buf if s > limit]:
                del buf[stamp]
                self.drop(name, 'far_ahead')

    def waiting_for(self):
        """Return the inputs of the next step that have not arrived (lockstep)."""
        if self.mode == 'realtime':
            return 'y (with a fresh theta and dither before it)'
        ns = self.start if self.last < 0 else self.last + self.dt_ns
        if ns is None:
            return 'the first theta'
        source = ns - self.delay_ns
        missing = [name for name, buf, stamp in (
            ('y', self.ys, ns), ('theta', self.thetas, source), ('dither', self.dithers, source))
            if stamp not in buf and (name == 'y' or source >= self.start)]
        return f'{" and ".join(missing) or "nothing"} of t = {ns_to_time(ns):g} s'

    def advance(self):
        """
        Process, in step order, every step whose y, theta and dither are all there.

        The first step is that of the first valid theta (step 0, or the oldest step of the
        transient-local history after a restart); then k+1 follows k.  So a pair that
        completes out of order, say two bad messages stamped with a later step, waits for
        its turn instead of skipping the steps in between.
        """
        ns = self.start if self.last < 0 else self.last + self.dt_ns
        while ns is not None and self.complete(ns):
            self.process(ns)
            ns += self.dt_ns

    def process(self, ns):
        """Update the estimate with y of stamp ``ns`` and its sample; publish the gradient."""
        y, frame = self.ys.pop(ns)
        source = ns - self.delay_ns
        if source < self.start:
            theta = dither = None                         # before the first sample: held
            self.counters['no_input_steps'] += 1
        else:
            theta, dither = self.thetas.pop(source)[0], self.dithers.pop(source)[0]
        if y is not None and theta is not None and dither is not None:
            grad = self.update(dither[0], y, theta, dither[1])
        else:
            grad = self.core.output                       # held: the fault is dropped
        self.last = ns
        following = self.thetas.get(ns + self.dt_ns)
        if following is not None and following[0] is not None and frame != FINAL_FRAME:
            self.counters['catch_up_steps'] += 1          # answered before a restart
        else:
            self.pub.publish(ns, grad, frame, velocity=self.core.gradient)
        self.watchdog.step()
        if frame == FINAL_FRAME:
            self.completed = True
            self.watchdog.finish()
            self.diagnostics_callback()                   # final counters right away
        for name, buf, before in (('y', self.ys, ns), ('theta', self.thetas, source),
                                  ('dither', self.dithers, source)):
            while buf and next(iter(buf)) < before:       # oldest first (arrival order)
                del buf[next(iter(buf))]
                self.drop(name, 'unpaired')

    def update(self, t, y, theta, dither):
        """Update once (:func:`estimate`) and count what happened; return the output."""
        grad, reason = estimate(self.core, t, y, theta, dither)
        if reason == 'overflow':
            self.drop('estimate', reason)
            self.counters['estimator_resets'] += 1
        elif reason:
            self.drop('dither', reason)
        self.counters['updates'] += 1
        self.note_covariance()
        return grad

    def note_covariance(self):
        """Keep the peak of tr(P) (RLS), reported in /diagnostics."""
        rls = getattr(self.core, 'rls', None)
        cov = rls.P if rls is not None else getattr(self.core, 'covariance', None)
        if cov is not None:
            trace = float(cov.trace())
            if trace > self.trace_peak:
                self.trace_peak = trace

    # -- real time ------------------------------------------------------------------------
    def take_samples(self):
        """Real time: take the controller's samples that came (theta and dither in turn)."""
        thetas, dithers = (self.take_all(sub) for sub in self.samples)
        for data in thetas:
            self.theta_callback(data)
            for data in dithers:          # the dither of that theta (normally next in line)
                self.dither_callback(data)
                break
        for data in dithers:
            self.dither_callback(data)

    def realtime_y_callback(self, data):
        """Real time: update with y and the controller sample applied when y was measured."""
        self.take_samples()
        msg = self.decode('y', data)
        if msg is None:
            return
        frame = self.accept_message('y', msg)
        if frame is None:
            return
        value, reason = read_vector(msg, 1)
        if reason:
            self.drop('y', reason)
            return
        ns = msg.stamp
        if ns <= self.last:
            self.drop('y', 'old_or_repeated')
            return
        found = self.held.find(ns - self.delay_ns)
        if found is None:
            self.counters['unpaired_y'] += 1                  # no controller sample yet
            return
        stamp, theta, (t, dither) = found
        if ns - self.delay_ns - stamp > self.p['stale_timeout'] * 1e9:
            self.counters['stale_input_steps'] += 1           # the controller is silent
            return
        self.count_tick()
        self.lag.add((ns - stamp) / 1e9)
        grad = self.update(t, float(value[0]), theta, dither)
        self.last = ns
        self.pub.publish(ns, grad, frame, velocity=self.core.gradient)
        self.watchdog.step()
        if frame == FINAL_FRAME:
            self.watchdog.finish()
            self.diagnostics_callback()

    def diagnostics_stamp_ns(self):
        """Lockstep: the time of the last step processed."""
        if self.mode == 'lockstep':
            return max(self.last, 0)
        return super().diagnostics_stamp_ns()

    def diagnostic_values(self):
        """Estimate, and for RLS the covariance (now and its peak) and the excitation |phi|."""
        out = {'gradient': np.array2string(self.core.output, precision=6)}
        if getattr(self.core, 'model', '') == 'tracking':
            core = self.core
            out['covariance_trace'] = f'{np.trace(core.covariance):.6g}'
            out['changes_detected'] = core.restarts
            out['level_jumps'] = core.level_jumps
            out['lag_model'] = f'{core.lag:g}'
        if self.mode == 'realtime' and self.lag.count:
            out['sample_lag_mean_ms'] = f'{self.lag.mean * 1e3:.3f}'   # y - paired sample
        rls = getattr(self.core, 'rls', None)
        if rls is not None:
            out['covariance_trace'] = f'{np.trace(rls.P):.6g}'
            out['covariance_trace_peak'] = f'{self.trace_peak:.6g}'
            out['covariance_max_eig'] = f'{np.max(np.linalg.eigvalsh(rls.P)):.6g}'
            out['excitation_phi_norm'] = f'{np.hypot.reduce(self.core.phi):.6g}'  # no overflow
            out['forgetting_suspended_steps'] = rls.forgetting_suspended
        return out


class RLSEstimatorNode(EstimatorNode):
    """``rls_estimator`` (eqs. siso_static_rls1-3, siso_static_rls11-31)."""

    kind = 'rls_estimator'


class DemodEstimatorNode(EstimatorNode):
    """``demod_estimator``: the classical perturbation-based estimator (eqs. MISO-grad2)."""

    kind = 'demod_estimator'


class NewtonDemodEstimatorNode(EstimatorNode):
    """``newton_demod_estimator``: Newton-based ES (Ghaffari, Krstic & Nesic 2012)."""

    kind = 'newton_demod_estimator'

    def diagnostic_values(self):
        """Step, gradient, and the inverse Hessian estimate with its projection count."""
        out = super().diagnostic_values()
        out['inverse_hessian_diag'] = np.array2string(np.diag(self.core.gamma), precision=6)
        out['riccati_projections'] = self.core.projections
        return out


def rls_main(args=None):
    """Entry point of ``rls_estimator``."""
    raise SystemExit(run_node(RLSEstimatorNode, args))


def demod_main(args=None):
    """Entry point of ``demod_estimator``."""
    raise SystemExit(run_node(DemodEstimatorNode, args))


def newton_demod_main(args=None):
    """Entry point of ``newton_demod_estimator``."""
    raise SystemExit(run_node(NewtonDemodEstimatorNode, args))

"""
Gradient estimator nodes (RLS, demodulation, Newton demodulation): (y_k, theta_k) -> h_k.

Subscribes ``y`` (JointState, one value) and ``theta`` (N values), publishes ``gradient``
(N values) stamped like its inputs: ``position`` is the estimator's output, what the
controller integrates (the gradient estimate, or the Newton step with ``output: newton``),
``velocity`` the gradient estimate itself (the same as ``position`` unless the output is the
Newton step), so a record and a live view show both.  Lockstep: y and theta are paired by
their stamps and processed in step order, exactly once per step; a non-finite or
wrong-length input, or a repeated / out-of-order stamp, is counted and dropped and the
estimate is held (published unchanged) for that step, so the loop never stalls and nothing
bad reaches the estimate.  Finite but absurd inputs (say y = 1e308) that would overflow the
estimator's state reset it (counted as ``estimator_resets``) instead of poisoning every later
estimate.

Restart: a lockstep estimator started mid-run receives the transient-local history of y and
theta (up to :data:`~rlses_ros.qos.LOCKSTEP_DEPTH` steps) and replays it in step order, so
its state catches up to the current step (exactly, when the history reaches back to step 0).
Steps are processed strictly in order, from the first valid theta on, so a pair that is
complete before its turn (two bad messages stamped with a later step, say) waits for it.
A replayed step whose successor theta_{k+1} is already buffered has been answered by the
estimator that ran before: its gradient is not published again (``catch_up_steps``);
otherwise (it depends on which history arrives first) the controller drops the repeat.

Real-time: a timer at ``rate`` updates with the newest y and theta when both are fresh.

Inputs of a run must carry its tag (a foreign sample is dropped before anything else,
``dropped/<topic>/foreign``); a stamp more than :data:`LEAD` steps ahead of the loop is
dropped before it is buffered; the buffers hold at most :data:`LEAD` stamps each and, when
full, give up the stamp farthest ahead.  The stall detector reports a step that does not
come (:mod:`rlses_ros.nodes.stall`).
"""

import numpy as np
from rlses_ros.core.dither import Dither
from rlses_ros.core.errors import DimensionError, ParameterRangeError
from rlses_ros.core.timebase import FINAL_FRAME, ns_to_time, step_ns
from sensor_msgs.msg import JointState

from .base import ESNode
from .main import run_node
from .messages import joint_state, read_vector
from .qos import LOCKSTEP_DEPTH
from .stall import StallWatchdog

__all__ = ['LEAD', 'EstimatorNode', 'RLSEstimatorNode', 'DemodEstimatorNode',
           'NewtonDemodEstimatorNode', 'estimate', 'rls_main', 'demod_main', 'newton_demod_main']

#: steps a buffered input may be ahead of the loop: the deepest history a writer keeps
LEAD = LOCKSTEP_DEPTH


def estimate(core, t, y, theta, dither):
    """
    Update ``core`` with one validated step; return (output, None) or (held, reason).

    If the update leaves a non-finite output or state (overflow from finite but absurd
    inputs), the estimator is reset and its output before the update is returned.
    """
    held = core.output
    out = core.update(t, y, theta, dither)
    if np.isfinite(out).all() and core.finite():
        return out, None
    core.reset()
    return held, 'overflow'


class EstimatorNode(ESNode):
    """Common node of ``rls_estimator``, ``demod_estimator`` and ``newton_demod_estimator``."""

    default_name = 'estimator'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.core = self.build_core()
        self.n = len(self.p['theta0'])
        self.dither = self.checked(self._dither)
        self.names = [f'theta_{i}' for i in range(self.n)]
        self.pub = self.create_publisher(JointState, 'gradient', self.qos)
        self.y_sub = self.create_subscription(JointState, 'y', self.gate.wrap(self.y_callback),
                                              self.reader_qos)
        self.theta_sub = self.create_subscription(JointState, 'theta',
                                                  self.gate.wrap(self.theta_callback),
                                                  self.reader_qos)
        self.gate.bind()          # inputs wait until `gradient` is matched (start_gate)
        self.ys = {}          # stamp -> (y or None for a fault, frame_id)
        self.thetas = {}      # stamp -> (theta or None for a fault, '')
        self.last = -1        # last processed stamp (ns)
        self.start = None     # stamp of the first step (the first valid theta)
        self.latest_y = self.latest_theta = None
        self.trace_peak = 0.0
        self.dt_ns = step_ns(self.p['sample_time'])
        self.watchdog = StallWatchdog(self)
        if self.mode == 'realtime':
            self.timer = self.create_timer(1.0 / self.p['rate'], self.timer_callback)

    def _dither(self):
        """Return the dither that theta carries (the scenario gives it under ``/**``)."""
        p = self.p
        dither = Dither(self.n, p['dither_amplitude'] or None, p['dither_frequency'] or None,
                        p['dither_phase'] or None)
        model = getattr(self.core, 'model', '')
        if model in ('quadratic', 'tracking') and np.any(dither.amplitude <= 0):
            raise ParameterRangeError(
                f"dither_amplitude: every entry must be > 0 with model: '{model}' "
                '(the dither excites the local model and sets its units)')
        return dither

    def apply_parameters(self, changed):
        """
        Rebuild the core and continue from the old core's state.

        The state is the estimate, the covariance, the filters and the input lag.  A new
        ``initial_covariance`` or ``initial_gradient`` restarts the covariance from the new
        P0; a change of the model's structure (``model``, ``hessian``: another
        number of coefficients) starts the new estimator afresh.
        """
        old, new = self.core, self.build_core()
        self.dither = self._dither()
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
    def y_callback(self, msg):
        """Keep y_k (or its fault) by stamp and process the steps that are complete."""
        self.counters['received/y'] += 1
        ns = self.stamp_of(msg)
        frame = self.accept('y', ns, msg.header.frame_id, msg.position, msg.velocity,
                            msg.effort)
        if frame is None:
            return
        value, reason = read_vector(msg, 1)
        if reason:
            self.drop('y', reason)
        if self.mode == 'realtime':
            if not reason:
                self.latest_y = (value[0], ns, self.steady.now().nanoseconds)
            return
        if self.keep('y', self.ys, ns, None if reason else float(value[0]), frame):
            self.advance()

    def theta_callback(self, msg):
        """Keep theta_k (or its fault) by stamp and process the steps that are complete."""
        self.counters['received/theta'] += 1
        ns = self.stamp_of(msg)
        if self.accept('theta', ns, msg.header.frame_id, msg.position, msg.velocity,
                       msg.effort) is None:
            return
        value, reason = read_vector(msg, self.n)
        if reason:
            self.drop('theta', reason)
        if self.mode == 'realtime':
            if not reason:
                self.latest_theta = (value, ns, self.steady.now().nanoseconds)
            return
        if self.keep('theta', self.thetas, ns, None if reason else value, ''):
            if self.start is None and not reason:
                self.start = ns                           # the run starts at the first theta
                self.prune()
            self.advance()

    def keep(self, topic, buf, ns, value, frame):
        """
        Buffer an input of stamp ``ns`` (None: a fault); return False if it is dropped.

        Dropped: a stamp already processed, off the step grid, or already buffered; a valid
        value replaces a buffered fault of its stamp (a bad message does not take the slot
        of the good one that follows); a stamp more than :data:`LEAD` steps ahead of the
        loop (``far_ahead``: no writer of the run can be that far ahead, not even the
        history a restarted node receives).  The buffer holds at most :data:`LEAD` stamps;
        when it is full the stamp farthest ahead goes (``buffer_full``), never the one the
        loop needs next.
        """
        old = buf.get(ns)
        if ns <= self.last or ns % self.dt_ns or (old is not None and (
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

    def prune(self):
        """Drop what was buffered before the first step was known and is far ahead of it."""
        limit = self.start + LEAD * self.dt_ns
        for name, buf in (('y', self.ys), ('theta', self.thetas)):
            for stamp in [s for s in buf if s > limit]:
                del buf[stamp]
                self.drop(name, 'far_ahead')

    def waiting_for(self):
        """Return the inputs of the next step that have not arrived (lockstep)."""
        if self.mode == 'realtime':
            return 'fresh y and theta'
        ns = self.start if self.last < 0 else self.last + self.dt_ns
        if ns is None:
            return 'the first theta'
        missing = [name for name, buf in (('y', self.ys), ('theta', self.thetas))
                   if ns not in buf]
        return f'{" and ".join(missing) or "nothing"} of t = {ns_to_time(ns):g} s'

    def advance(self):
        """
        Process, in step order, every step whose y and theta are both there.

        The first step is that of the first valid theta (step 0, or the oldest step of the
        transient-local history after a restart); then k+1 follows k.  So a pair that
        completes out of order, say two bad messages stamped with a later step, waits for
        its turn instead of skipping the steps in between.
        """
        ns = self.start if self.last < 0 else self.last + self.dt_ns
        while ns is not None and ns in self.ys and ns in self.thetas:
            self.process(ns)
            ns += self.dt_ns

    def process(self, ns):
        """Update the estimate with the pair of stamp ``ns`` and publish the gradient."""
        y, frame = self.ys.pop(ns)
        theta, _ = self.thetas.pop(ns)
        if y is not None and theta is not None:
            t = ns_to_time(ns)
            grad, reason = estimate(self.core, t, y, theta, self.dither.sample(t))
            if reason:
                self.drop('estimate', reason)
                self.counters['estimator_resets'] += 1
            self.counters['updates'] += 1
            self.note_covariance()
        else:
            grad = self.core.output                       # held: the fault is dropped
        self.last = ns
        following = self.thetas.get(ns + self.dt_ns)
        if following is not None and following[0] is not None and frame != FINAL_FRAME:
            self.counters['catch_up_steps'] += 1          # answered before a restart
        else:
            self.pub.publish(self.sealed('gradient', joint_state(
                ns, self.names, grad, frame, self.core.gradient)))
        self.watchdog.step()
        if frame == FINAL_FRAME:
            self.completed = True
            self.watchdog.finish()
            self.diagnostics_callback()                   # final counters right away
        for name, buf in (('y', self.ys), ('theta', self.thetas)):
            while buf and next(iter(buf)) < ns:           # oldest first (arrival order)
                del buf[next(iter(buf))]
                self.drop(name, 'unpaired')

    def note_covariance(self):
        """Keep the peak of tr(P) (RLS), reported in /diagnostics."""
        rls = getattr(self.core, 'rls', None)
        cov = rls.P if rls is not None else getattr(self.core, 'covariance', None)
        if cov is not None:
            trace = float(np.trace(cov))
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
        t = ns_to_time(ns)
        grad, reason = estimate(self.core, t, self.latest_y[0], self.latest_theta[0],
                                self.dither.sample(t))
        if reason:
            self.drop('estimate', reason)
            self.counters['estimator_resets'] += 1
        self.counters['updates'] += 1
        self.note_covariance()
        self.last = ns
        self.pub.publish(self.sealed('gradient', joint_state(ns, self.names, grad,
                                                             velocity=self.core.gradient)))
        self.watchdog.step()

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

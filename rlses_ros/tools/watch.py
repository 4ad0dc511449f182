"""
The health of a run as ``rlses run`` sees it: node exits, a stalled loop, foreign publishers.

:class:`RunWatch` is polled by the run's main loop.  It raises :class:`RunFailure` when

* a node exits before the end (exit code 2 of the run if the node refused its parameters,
  else 1), with the last lines of its log;
* a node reports ERROR on /diagnostics (its own stall detector, :mod:`rlses_ros.nodes.stall`);
* the loop makes no new step for ``stall_timeout`` s of wall time (step 0 has
  :data:`START_TIMEOUT`): lockstep names the node whose output of the current step is
  missing (theta_k seen but no y_k: the plant; y_k but no theta_{k+1}: the estimator if it
  has not processed step k, else the controller); real time names the plant, whose timer
  makes the steps.  The controller's samples are seen on ``theta_hat``, published with the
  stamp of every theta (one watched topic less: each costs a delivery per step).

It also asks the monitor for the publishers of the run's topics every
:data:`GRAPH_PERIOD` s (:meth:`RunMonitor.check_publishers`).
"""

from rlses_ros.core.errors import RlsesError

from .progress import error_line

__all__ = ['RunFailure', 'RunWatch', 'START_TIMEOUT', 'GRAPH_PERIOD']

#: s of wall time the nodes get to start and reach step 0 (discovery, start gates)
START_TIMEOUT = 60.0
#: s between two looks at the publishers of the run's topics
GRAPH_PERIOD = 0.5


class RunFailure(RlsesError):
    """The run failed while it ran (a node died, the loop stalled); ``exit_code`` of rlses."""

    def __init__(self, message, exit_code=1):
        super().__init__(message)
        self.exit_code = exit_code


def tail(path):
    """Return the line of a node's log that says why it failed, or '(no log)'."""
    return error_line(path) or '(no log)'


class RunWatch:
    """
    Check a running run (see the module docstring).

    Parameters
    ----------
    monitor : RunMonitor
        The run's monitor (started).
    processes : dict
        Node name -> NodeProcess.
    mode : str
        'lockstep' or 'realtime'.
    stall_timeout : float
        s of wall time without a new step that end the run (0: never).
    step_node : str
        The node whose outputs are the steps (``plant``, or ``y_from_topic`` against your
        own system).

    """

    def __init__(self, monitor, processes, mode, stall_timeout, step_node='plant'):
        self.monitor, self.processes, self.mode = monitor, processes, mode
        self.step_node = step_node
        self.stall_timeout = float(stall_timeout)
        self.progress = None          # (steps seen, controller sample stamps seen)
        self.since = None
        self.graph_at = None

    def check(self, now):
        """Raise RunFailure if the run failed (``now``: time.monotonic())."""
        dead = {n: p.poll() for n, p in self.processes.items() if p.poll() is not None}
        if dead:
            code = 2 if set(dead.values()) == {2} else 1
            raise RunFailure('node exited early: ' + '; '.join(
                f'{n} (exit {c}): {tail(self.processes[n].log_path)}'
                for n, c in dead.items()), code)
        with self.monitor.lock:
            levels = dict(self.monitor.diagnostics_levels)
        errors = {node: message for node, (level, message) in sorted(levels.items())
                  if level >= 2 and node in self.processes}
        if errors:
            node, what = self.stalled_node()
            raise RunFailure(f'the loop stalled ({what}): {node} is stalled; ' + '; '.join(
                f'{n} reports ERROR: {m}' for n, m in errors.items()))
        if self.graph_at is None or now - self.graph_at >= GRAPH_PERIOD:
            self.graph_at = now
            self.monitor.check_publishers()
        self._check_progress(now)

    def _check_progress(self, now):
        state, theta = self.monitor.state, self.monitor.theta_hat
        progress = (len(state), len(theta))
        if progress != self.progress:
            self.progress, self.since = progress, now
            return
        limit = self.stall_timeout if progress[0] else max(self.stall_timeout, START_TIMEOUT)
        if not self.stall_timeout or now - self.since < limit or \
                self.monitor.final_stamp is not None:
            return
        node, what = self.stalled_node()
        raise RunFailure(f'the loop stalled: no new step for {now - self.since:.1f} s '
                         f'({what}): {node} is stalled')

    def stalled_node(self):
        """Return (node, what is missing) of a stalled loop."""
        state, theta = self.monitor.state, self.monitor.theta_hat
        if self.mode == 'realtime' or not theta:
            return self.step_node if theta or self.mode == 'realtime' else 'controller', \
                f'no {self.monitor.step_topic}' if theta else 'no theta_0'
        k = max(theta)
        if k not in state:
            return self.step_node, f'theta of t = {k / 1e9:g} s but no y'
        with self.monitor.lock:
            processed = self.monitor.diagnostics_stamps.get('estimator')
        if processed is None or processed < k:
            return 'estimator', f'y of t = {k / 1e9:g} s but no gradient'
        return 'controller', f'the gradient of t = {k / 1e9:g} s but no next theta'

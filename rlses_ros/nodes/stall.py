"""
The stall detector of a loop node: no new step for ``stall_timeout`` s is an ERROR.

A lockstep loop moves only when every node answers the step before: one lost sample, a
node that is gone or a flood that keeps a node busy stops it, and nothing would say so.
:class:`StallWatchdog` is told of every step the node completes (:meth:`step`); from the
first step to the last (:meth:`finish`) a steady-clock timer looks whether the latest step
is older than ``stall_timeout`` s of wall time and then reports, until the loop moves again,
``stalled`` on the node's /diagnostics at level ERROR, with what the node waits for
(``waiting_for()`` of the node, e.g. "y and theta of t = 13.57 s") and how long;
``rlses run`` ends the run with exit code 1 naming the node.  A restarted node counts from
its first step; ``stall_timeout`` 0 turns the detector off.
"""

import time

from rclpy.clock import Clock, ClockType

__all__ = ['StallWatchdog']


class StallWatchdog:
    """
    Report a loop node that makes no new step (see the module docstring).

    Parameters
    ----------
    node : ESNode
        The node (its ``p['stall_timeout']``, its logger and a ``waiting_for()`` method).

    """

    def __init__(self, node):
        self.node = node
        self.last = None              # steady ns of the latest step (None: not started)
        self.done = False
        self.stalled = None           # message while stalled
        self.count = 0                # stalls reported so far
        period = min(max(node.p['stall_timeout'] / 4.0, 0.05), 1.0)
        self.timer = node.create_timer(period, self.check,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def timeout(self):
        """Return the node's parameter of that name (s; 0: off)."""
        return self.node.p['stall_timeout']

    def step(self):
        """Note that the node completed one (the loop moves)."""
        self.last = time.monotonic_ns()        # (the steady clock, without a Time object)
        if self.stalled is not None:
            self.node.get_logger().info('the loop moves again')
            self.stalled = None

    def finish(self):
        """Note the last step of the run: nothing to wait for any more."""
        self.done = True
        self.stalled = None

    def check(self):
        """Report a stall when the latest step is older than stall_timeout (timer)."""
        if self.done or self.last is None or not self.timeout:
            return
        age = (time.monotonic_ns() - self.last) / 1e9
        if age < self.timeout or self.stalled is not None:
            return
        waiting = self.node.waiting_for()
        self.stalled = f'no new step for {age:.1f} s (stall_timeout {self.timeout:g} s): ' \
                       f'waiting for {waiting}'
        self.count += 1
        self.node.get_logger().error(f'stalled: {self.stalled}')
        self.node.diagnostics_callback()

    def values(self):
        """Return the key/values of /diagnostics (empty while nothing was ever stalled)."""
        if self.stalled is not None:
            age = (time.monotonic_ns() - self.last) / 1e9
            return {'stalled': self.stalled, 'stalled_for_s': f'{age:.1f}',
                    'stall_count': self.count}
        return {'stall_count': self.count} if self.count else {}

"""
The start gate: a node's first output waits until its readers are matched.

A discovery race cannot be waited out by the subscribers: a reader can match a writer (and
see it in the graph) more than a second before that writer matches the reader and sends it
anything.  Only the writer knows, so the writer waits: parameter ``start_gate`` lists
'TOPIC:N' entries, and :class:`StartGate` holds the node's inputs (in arrival order) until
the node's publisher of every TOPIC has N matched subscribers; ``rlses run`` sets the
entries so that the recorder and its own monitor hear every step from step 0.
"""

from rclpy.clock import Clock, ClockType
from rlses_ros.core.errors import ParameterRangeError
from rlses_ros.core.params import parse_start_gate

__all__ = ['StartGate', 'parse_start_gate', 'GATE_PERIOD']

#: how often (s of wall time) a closed start gate is looked at again
GATE_PERIOD = 0.01

_MACHINERY_TOPICS = ('/diagnostics', '/rosout', '/parameter_events')


class StartGate:
    """
    Hold a node's inputs until its gated publishers have their matched subscribers.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose publishers are gated.
    entries : list of str
        'TOPIC:N' (the ``start_gate`` parameter); empty: always open, nothing held.

    """

    def __init__(self, node, entries):
        self.node = node
        self.entries = parse_start_gate(entries, node.get_name())
        self.waiting = []           # (publisher, N) still waited for, set by bind()
        self.held = [] if self.entries else None       # inputs held while it is closed
        self.timer = None

    def bind(self):
        """Bind the entries to the node's publishers (call after creating them)."""
        if not self.entries:
            return
        publishers = {pub.topic_name: pub for pub in self.node.publishers}
        bound = []
        for topic, count in self.entries:
            pub = publishers.get(self.node.resolve_topic_name(topic))
            if pub is None:
                names = sorted(n for n in publishers if n not in _MACHINERY_TOPICS)
                raise ParameterRangeError(
                    f'{self.node.get_name()}.start_gate: {topic!r} is not allowed: must be a '
                    f'topic this node publishes: one of {names}')
            bound.append((pub, count))
        self.waiting = bound
        self.timer = self.node.create_timer(GATE_PERIOD, self._poll,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def is_open(self):
        """Return True once every gated publisher has its matched subscribers."""
        if self.waiting:
            self.waiting = [(p, n) for p, n in self.waiting if p.get_subscription_count() < n]
            if self.waiting:
                return False
            self.node.get_logger().info('start gate open: every gated publisher is matched')
        return True

    def _poll(self):
        if self.is_open():
            self.timer.cancel()
            self._release()

    def _release(self):
        held, self.held = self.held, None
        for callback, msg in held or ():
            callback(msg)

    def wrap(self, callback):
        """
        Return ``callback`` for a subscription, holding its messages while the gate is closed.

        Held messages are processed in arrival order as soon as the gate opens; with no
        entries the callback itself is returned (nothing on the hot path).
        """
        if self.held is None:
            return callback

        def hold_until_open(msg):
            if self.held is not None:
                if not self.is_open():
                    self.held.append((callback, msg))
                    return
                self._release()
            callback(msg)
        return hold_until_open

    def status(self):
        """'open', or the publishers still waited for as 'TOPIC matched/N' text."""
        if not self.waiting:
            return 'open'
        waiting = ', '.join(f'{pub.topic_name} {pub.get_subscription_count()}/{n}'
                            for pub, n in self.waiting)
        return f'waiting: {waiting} ({len(self.held or ())} inputs held)'

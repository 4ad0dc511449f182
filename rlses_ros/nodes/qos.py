"""
QoS profiles of the rlses_ros topics, one place for every node.

Lockstep (simulation) topics are reliable and transient-local with a deep history: a
subscriber that matches late (a recorder started last, an estimator restarted mid-run)
still receives every step that is in the writer's history, so no step is lost at start-up
and no start barrier based on sleeps is needed.  Real-time topics are reliable and volatile
with a moderate depth: the controller uses the newest sample, the recorder keeps them all.

Lockstep *readers* keep all samples (:func:`reader_qos`): a reader that keeps the last N
loses the oldest sample it has not taken yet when N newer ones arrive, from any writer, so
a flood of foreign samples on a topic would push the genuine sample of the current step out
and freeze the loop for good.  A reader that keeps all refuses samples once its resource
limits are reached (the writer sends them again when there is room), so a flood slows the
loop but takes nothing from it.  History depth is not part of the QoS that must match, so
every writer stays as it is.

The plant's lockstep ``/clock`` is such a topic too, so that the recorder gets every step's
clock however loaded the machine is (read best effort, two runs at once on two cores lost
138 of 200); best-effort readers (the time source of ``use_sim_time`` nodes) match it all
the same.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['LOCKSTEP_DEPTH', 'REALTIME_DEPTH', 'es_qos', 'reader_qos', 'latched_qos',
           'qos_to_yaml']

#: history depth of the lockstep topics (steps kept for late joiners)
LOCKSTEP_DEPTH = 2000
#: history depth of the real-time topics
REALTIME_DEPTH = 1000


def es_qos(mode='lockstep', depth=None):
    """Return the QoS profile of the ES topics (y, theta, theta_hat, gradient, plant_state)."""
    if mode == 'lockstep':
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=depth or LOCKSTEP_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if mode == 'realtime':
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=depth or REALTIME_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE)
    raise ValueError(f"mode: {mode!r} is not allowed: must be 'lockstep' or 'realtime'")


def reader_qos(mode='lockstep'):
    """Return the QoS of a subscription to the ES topics (lockstep: keep all, see above)."""
    qos = es_qos(mode)
    if mode == 'lockstep':
        qos.history = HistoryPolicy.KEEP_ALL
    return qos


def latched_qos():
    """Return the QoS of one-shot descriptive topics such as ``plant_info``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_to_yaml(qos):
    """Describe a QoS profile as rosbag2 writes it in ``offered_qos_profiles`` metadata."""
    return (
        '- history: %d\n  depth: %d\n  reliability: %d\n  durability: %d\n'
        '  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n'
        '  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n'
        '  liveliness: 1\n  liveliness_lease_duration:\n'
        '    sec: 2147483647\n    nsec: 4294967295\n'
        '  avoid_ros_namespace_conventions: false\n'
        % (int(qos.history), qos.depth, int(qos.reliability), int(qos.durability)))

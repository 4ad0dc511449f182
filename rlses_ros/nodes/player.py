"""
``mcap_player``: republish a recorded run on its recorded timeline (node ``player``).

Like ``ros2 bag play``: every recorded message of the chosen topics is published as its
recorded CDR bytes, in log-time order (equal log times: topic by topic), with the wall
time between two messages = their log-time difference / ``rate`` (``rate`` 0: as fast as
possible, order kept).  With ``publish_clock`` the player publishes ``/clock`` = the log
time before the messages of each new log time (the recorded ``/clock`` is then not
replayed), so nodes with ``use_sim_time`` follow the recording.

Topics are created under their recorded names made relative (``/y`` -> ``y``; ``/clock``,
``/diagnostics`` and other ``/rosout``-like names stay absolute), so ``-r y:=y_old`` and
``__ns:=`` apply; a run recorded in a namespace (metadata ``namespace``, e.g.
``/rlses_1a2b/y``) is replayed relative to it (``y``, ``/clock``).  QoS: the ES topics
get :func:`rlses_ros.nodes.qos.es_qos` of ``mode`` (lockstep by default: reliable,
transient local, so a subscriber that matches late still gets the history), ``plant_info``
the latched QoS.

With ``pace_topic`` (e.g. ``gradient``) the replay is closed-loop paced like a lockstep run:
after a step that holds every ``pace_inputs`` topic (y and theta) the player waits until a
JointState with that step's stamp arrives on ``pace_topic`` (at most ``pace_timeout`` s),
so a node under test sees step k+1 only after it answered step k, as in the recorded run.

``wait_subscribers`` > 0 holds the start until each of ``wait_topics`` (default: every
replayed topic and ``/clock``) has that many subscribers, at most ``wait_timeout`` s: a
subscriber that matches after the player has exited gets nothing.  At the end, with
``exit_when_done``, the player waits until every subscriber has acknowledged every message
(``wait_for_all_acked``, at most ``ack_timeout`` s per publisher) and exits 0.
"""

import dataclasses
import itertools
import sys
import time
from typing import Any, Dict, List, Optional

from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rlses_ros.core.errors import ParameterRangeError, RecordError
from rlses_ros.core.timebase import stamp_ns
from rlses_ros.records.msgdefs import message_class
from rlses_ros.records.reader import read_run, RunRecord
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from .base import declare_validated
from .main import run_node
from .qos import es_qos, latched_qos, LOCKSTEP_DEPTH
from .tables import PLAYER_PARAMS

__all__ = ['ABSOLUTE_TOPICS', 'PlayerNode', 'main', 'playback_name']

#: recorded names that keep their leading '/' when replayed
ABSOLUTE_TOPICS = frozenset(('/clock', '/diagnostics', '/rosout', '/parameter_events',
                             '/tf', '/tf_static'))
#: messages per publisher between two waits for acknowledgements at rate 0
_ACK_BATCH = LOCKSTEP_DEPTH // 2


def playback_name(recorded: str, namespace: str = '/') -> str:
    """
    Return the name a recorded topic is republished under (relative unless system).

    ``namespace``: that of the recorded run, taken off first (``/ns/clock`` -> ``/clock``).
    """
    prefix = namespace.rstrip('/')
    if prefix and recorded.startswith(prefix + '/'):
        recorded = recorded[len(prefix):]
    return recorded if recorded in ABSOLUTE_TOPICS else recorded.lstrip('/')


def _topic_qos(name: str, mode: str) -> QoSProfile:
    """Return the publisher QoS of a replayed topic."""
    last = name.rsplit('/', 1)[-1]
    if last == 'plant_info':
        return latched_qos()
    if last in ('diagnostics', 'rosout'):
        return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return es_qos(mode)


def _clock_qos() -> QoSProfile:
    """Return the /clock QoS: reliable (matches best-effort readers too), latest kept."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclasses.dataclass(frozen=True)
class _Item:
    """One message to replay."""

    log_time: int
    order: int
    topic: str
    data: bytes


class PlayerNode(Node):
    """Node ``player``: publishers of the recorded topics and the playback schedule."""

    #: executable name in error lines (:func:`rlses_ros.nodes.main.run_node`)
    kind = 'mcap_player'

    def __init__(self, argv: Optional[List[str]] = None, **kwargs: Any) -> None:
        super().__init__('player', **kwargs)
        self.stopped = lambda: False      # set by drive(): True once SIGINT / SIGTERM came
        p = declare_validated(self, PLAYER_PARAMS, argv)
        if not p['input']:
            raise ParameterRangeError("player.input: '' is not allowed: must be an MCAP file")
        self.input, self.rate, self.mode = p['input'], p['rate'], p['mode']
        self.publish_clock, self.exit_when_done = p['publish_clock'], p['exit_when_done']
        self.wait_subscribers, self.wait_timeout = p['wait_subscribers'], p['wait_timeout']
        self.ack_timeout, self.pace_timeout = p['ack_timeout'], p['pace_timeout']
        record = read_run(self.input, decode=False)
        if record.truncated:
            self.get_logger().warning(record.message)
        chosen = self._choose(record, p['topics'])
        self.items = self._schedule(record, chosen)
        namespace = record.run_info.get('namespace') or '/'
        self.publishers_by_topic = {
            topic: self.create_publisher(message_class(record.types[topic]),
                                         playback_name(topic, namespace),
                                         _topic_qos(playback_name(topic, namespace), self.mode))
            for topic in chosen}
        self.clock_pub = (self.create_publisher(Clock, '/clock', _clock_qos())
                          if self.publish_clock else None)
        wanted = {t.strip('/') for t in p['wait_topics']}
        candidates = dict(self.publishers_by_topic)
        if self.clock_pub is not None:
            candidates['/clock'] = self.clock_pub
        self.waiting = [pub for topic, pub in candidates.items()
                        if not wanted or topic.strip('/') in wanted]
        self.pace_inputs = {record.find_topic(name) for name in p['pace_inputs']}
        self.answered_ns = -1
        if p['pace_topic']:
            self.create_subscription(JointState, p['pace_topic'], self.pace_callback,
                                     es_qos(self.mode))
        self.paced = bool(p['pace_topic']) and None not in self.pace_inputs
        if p['pace_topic'] and not self.paced:
            self.get_logger().warning(f"not paced: {p['pace_inputs']} are not all recorded")
        self.get_logger().info(
            f'{self.input}: {len(self.items)} messages on {len(chosen)} topics, '
            f'rate {self.rate:g}' + (f", paced by {p['pace_topic']}" if self.paced else ''))

    def pace_callback(self, msg: JointState) -> None:
        """Note the newest step answered on the pace topic."""
        self.answered_ns = max(self.answered_ns, stamp_ns(msg.header.stamp))

    def _choose(self, record: RunRecord, topics: List[str]) -> List[str]:
        """Return the recorded topics to replay."""
        if topics:
            chosen = []
            for name in topics:
                found = record.find_topic(name)
                if found is None:
                    self.get_logger().warning(f'{name}: not in {self.input}')
                elif found not in chosen:
                    chosen.append(found)
        else:
            chosen = [t for t in record.messages if not t.endswith('/diagnostics')]
        if self.publish_clock:
            chosen = [t for t in chosen if not t.endswith('/clock')]
        return chosen

    @staticmethod
    def _schedule(record: RunRecord, topics: List[str]) -> List[_Item]:
        """Return the messages in log-time order (at equal times: by topic, then recorded)."""
        items = []
        for topic in topics:
            for data, log_time in zip(record.messages[topic], record.log_times[topic]):
                items.append(_Item(int(log_time), len(items), topic, data))
        return sorted(items, key=lambda item: (item.log_time, item.order))

    # -- playback --------------------------------------------------------------------------
    def wait_for_subscribers(self, executor: SingleThreadedExecutor) -> bool:
        """Spin until every waiting publisher has enough subscribers; False on timeout."""
        def ready() -> bool:
            return all(p.get_subscription_count() >= self.wait_subscribers
                       for p in self.waiting)

        if self._wait_until(executor, ready, self.wait_timeout):
            return True
        self.get_logger().warning(f'playing without {self.wait_subscribers} subscribers on '
                                  f'every topic after {self.wait_timeout:g} s')
        return False

    def _wait_until(self, executor: SingleThreadedExecutor, done: Any, timeout: float) -> bool:
        """Spin (checking at least every 50 ms) until ``done()``, the timeout or a signal."""
        deadline = time.monotonic() + timeout
        while not done() and not self.stopped() and (
                remaining := deadline - time.monotonic()) > 0.0:
            executor.spin_once(timeout_sec=min(0.05, remaining))
        return done()

    def play(self, executor: SingleThreadedExecutor) -> int:
        """Publish every message on its timeline, step by step; return the number published."""
        if self.wait_subscribers:
            self.wait_for_subscribers(executor)
        start_wall = time.monotonic()
        first = self.items[0].log_time if self.items else 0
        counts: Dict[str, int] = {}
        for log_time, step in itertools.groupby(self.items, key=lambda item: item.log_time):
            if self.stopped():
                break
            if self.rate > 0.0:
                target = start_wall + (log_time - first) / 1e9 / self.rate
                self._wait_until(executor, lambda: False, target - time.monotonic())
            if self.clock_pub is not None:
                clock = Clock()
                clock.clock.sec, clock.clock.nanosec = divmod(log_time, 1_000_000_000)
                self.clock_pub.publish(clock)
            topics = set()
            for item in step:
                publisher = self.publishers_by_topic[item.topic]
                publisher.publish(item.data)
                topics.add(item.topic)
                counts[item.topic] = counts.get(item.topic, 0) + 1
                if self.rate == 0.0 and counts[item.topic] % _ACK_BATCH == 0:
                    # keep a KEEP_LAST history from overwriting what a reader has not acked
                    publisher.wait_for_all_acked(Duration(seconds=self.ack_timeout))
            if self.paced and self.pace_inputs <= topics and not self._wait_until(
                    executor, lambda t=log_time: self.answered_ns >= t, self.pace_timeout):
                self.get_logger().warning(
                    f'no answer for the step at {log_time} ns after {self.pace_timeout:g} s')
        return len(self.items)

    def drive(self, executor: SingleThreadedExecutor, stopped: Any) -> bool:
        """Play (see :func:`rlses_ros.node_base.run_node`); True: spin on until a signal."""
        self.stopped = stopped
        count = self.play(executor)
        if stopped():
            return False
        if not self.wait_acknowledged():
            self.get_logger().warning('not every subscriber acknowledged every message')
        self.get_logger().info(f'played {count} messages')
        return not self.exit_when_done

    def shutdown(self) -> None:
        """Nothing to release (called by run_node before the node is destroyed)."""

    def wait_acknowledged(self) -> bool:
        """Wait until every subscriber has acknowledged every message (bounded)."""
        publishers = list(self.publishers_by_topic.values())
        if self.clock_pub is not None:
            publishers.append(self.clock_pub)
        timeout = Duration(seconds=self.ack_timeout)
        acked = [p.wait_for_all_acked(timeout) for p in publishers]  # wait on each one
        return all(acked)


def main(args: Optional[List[str]] = None) -> int:
    """Replay a run; return the exit status (0 when done or stopped by SIGINT / SIGTERM)."""
    return run_node(PlayerNode, args,
                    errors=(ParameterException, ParameterRangeError, RecordError, OSError))


if __name__ == '__main__':
    sys.exit(main())

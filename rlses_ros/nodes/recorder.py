"""
``mcap_recorder``: record the topics of a run into an MCAP file (node ``recorder``).

Messages are recorded as received (raw CDR of a raw subscription), with

* log_time = the message's header stamp (JointState, DiagnosticArray) or Clock time,
  i.e. the simulation time of the step it belongs to (lockstep) or the stamping node's
  clock (real time); for other types (``plant_info``, std_msgs/String) the latest
  ``/clock`` time seen, else the latest stamp seen, else the recorder's own ROS clock
  (lockstep, ``use_sim_time``: 0 before the first /clock; real time: the wall clock, on
  the time line of the real-time stamps), so a record never spans from 1970 to today;
* publish_time = the wall time of reception.

Each channel carries rosbag2's metadata: ``offered_qos_profiles`` and ``topic_type_hash``,
both as the topic's publishers announce them (``get_publishers_info_by_topic``).

Channels are named by the topics' full names, as rosbag2 does, or with ``relative_names``
(``rlses run`` sets it) relative to the recorder's namespace (``/rlses_1a2b/y`` as ``/y``);
the metadata keeps the recorder's ``namespace`` and ``domain_id``, and the player replays
the topics relative to that namespace.

Every 0.5 s (wall time) the node publishes on ``/diagnostics`` (stamped with the latest
simulation time recorded, or its clock before the first stamp) one status named after the
node (``recorder``; ``hardware_id``: its full name) with key/values ``count/<topic>``
(messages recorded so far; ``<topic>`` is the configured name without a leading ``/``, e.g.
``count/y``, ``count/clock``), ``total``, ``output``, ``metadata`` (``written`` or
``pending``) and ``parameters`` (``fetched`` once every fetch of ``node_names`` below has
ended, ``given up`` after ``param_timeout``, else ``pending``), so an orchestrator can tell
when every step is in and when the nodes it is about to stop have given their parameters.
The file is flushed every 0.25 s, so SIGKILL loses at most that much.

After start it fetches the parameters of ``node_names`` through their parameter services
(asynchronously, at most ``param_timeout`` s) and writes the ``rlses_run`` metadata record
once they and ``plant_info`` are known, or when the wait ends; at shutdown it writes the
record again if something (e.g. a late ``plant_info``) changed it.  The metadata also holds
the run's start: ``first_step_stamp_ns``, the stamp of the plant's first step (the first
``plant_state``, or ``y`` when ``plant_state`` is not recorded), where the time line of
``report``, ``export`` and ``plot`` begins, and ``wall_clock_start``, that step's wall-clock
time (ISO 8601, UTC: the stamp itself in real time, its reception in lockstep).  SIGINT /
SIGTERM finish the file cleanly and exit 0.  With ``exit_when_done`` (lockstep) the recorder
also ends by itself once the step marked ``final`` has arrived on every recorded topic that
carries the mark (``y``, ``plant_state``, ``gradient``) and :data:`QUIET_PERIOD` s passed
without a message (``/diagnostics`` aside: the recorder's own, every 0.5 s, and those of
nodes that outlive the run): what a hand-started or launched run needs to end on its own.

The recorder of a run (it has the run's key, :mod:`rlses_ros.nodes.seal`) records only the
run's JointState samples: a foreign one is counted (``dropped/<topic>/foreign`` in its
/diagnostics) and not written, so the record holds the run alone.
"""

import dataclasses
import datetime
import json
import os
import sys
import time
from typing import Any, Callable, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rlses_ros.core.errors import ParameterRangeError, RecordError, TypeNotFoundError
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.records.cdr import cdr_frame_id, cdr_stamp_ns
from rlses_ros.records.msgdefs import message_class
from rlses_ros.records.writer import RunWriter
from std_msgs.msg import String

from .base import declare_validated
from .main import run_node
from .messages import decode_joint_state
from .qos import latched_qos, qos_to_yaml, reader_qos, REALTIME_DEPTH
from .seal import frame_of, RUN_TOPICS, RunSeal
from .tables import DEFAULT_TOPICS, RECORDER_PARAMS

__all__ = ['DEFAULT_TOPICS', 'KNOWN_TYPES', 'RecorderNode', 'main', 'topic_key']

#: message type by the last component of a topic name (others: looked up in the graph)
KNOWN_TYPES = {
    'y': 'sensor_msgs/msg/JointState',
    'theta': 'sensor_msgs/msg/JointState',
    'theta_hat': 'sensor_msgs/msg/JointState',
    'dither': 'sensor_msgs/msg/JointState',
    'gradient': 'sensor_msgs/msg/JointState',
    'plant_state': 'sensor_msgs/msg/JointState',
    'plant_info': 'std_msgs/msg/String',
    'clock': 'rosgraph_msgs/msg/Clock',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}
#: types whose CDR starts with a stamp (header or Clock time)
STAMPED_TYPES = frozenset(('sensor_msgs/msg/JointState', 'rosgraph_msgs/msg/Clock',
                           'diagnostic_msgs/msg/DiagnosticArray'))
#: topics whose last step carries ``header.frame_id = 'final'``
FINAL_TOPICS = ('y', 'plant_state', 'gradient')
#: s without a message after the last final mark before the recorder exits by itself
QUIET_PERIOD = 0.5
DIAGNOSTICS_PERIOD = 0.5
FLUSH_PERIOD = 0.25
POLL_PERIOD = 0.1


def topic_key(name: str) -> str:
    """Return the diagnostics key part of a configured topic name (no leading '/')."""
    return name.lstrip('/')


def topic_qos(key: str, mode: str) -> QoSProfile:
    """
    Return the subscription QoS of a topic.

    Parameters
    ----------
    key : str
        Topic name without leading '/'.
    mode : str
        'lockstep' or 'realtime'.

    Returns
    -------
    QoSProfile
        ``plant_info``: latched; ``clock`` in real time: best effort (matches any
        publisher, e.g. your simulator's); ``diagnostics``: reliable, volatile; others, and
        the plant's lockstep ``clock``: :func:`reader_qos` (lockstep: keep all, so that a
        flood cannot push a sample of the run out, and every step is recorded).

    """
    last = key.rsplit('/', 1)[-1]
    if last == 'plant_info':
        return latched_qos()
    if last == 'clock' and mode == 'realtime':     # (lockstep: the plant's, like the others)
        return QoSProfile(depth=REALTIME_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    if last == 'diagnostics':
        return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return reader_qos(mode)


@dataclasses.dataclass
class _Topic:
    """Recording state of one configured topic."""

    name: str
    qos: QoSProfile
    type_name: Optional[str] = None
    subscription: Any = None
    channel: Optional[str] = None
    count: int = 0


@dataclasses.dataclass
class _ParameterFetch:
    """Progress of fetching one node's parameters through its parameter services."""

    node: str
    list_client: Any
    get_client: Any
    state: str = 'waiting'     # waiting -> listing -> getting -> done | failed
    names: List[str] = dataclasses.field(default_factory=list)
    values: Dict[str, Any] = dataclasses.field(default_factory=dict)


class RecorderNode(Node):
    """Node ``recorder``: raw subscriptions written into a :class:`RunWriter`."""

    #: executable name in error lines (:func:`rlses_ros.nodes.main.run_node`)
    kind = 'mcap_recorder'

    def __init__(self, argv: Optional[List[str]] = None, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        p = declare_validated(self, RECORDER_PARAMS, argv)
        self.output, self.mode = p['output'], p['mode']
        self.relative_names = p['relative_names']
        scenario = ''
        if p['scenario_file']:
            try:
                with open(p['scenario_file'], encoding='utf-8') as stream:
                    scenario = stream.read()
            except OSError as err:
                raise ParameterRangeError(f"recorder.scenario_file: {p['scenario_file']!r} "
                                          f'cannot be read: {err}') from None
        directory = os.path.dirname(os.path.abspath(self.output))
        os.makedirs(directory, exist_ok=True)
        self.seal = RunSeal()           # a run's recorder records only the run's samples
        self.foreign: Dict[str, int] = {}
        self.writer = RunWriter(self.output)
        self.writer.update_metadata(scenario=scenario, seed=p['seed'], mode=self.mode,
                                    namespace=self.get_namespace(),
                                    domain_id=self.context.get_domain_id())
        self.latest_ns: Optional[int] = None
        self.latest_clock_ns: Optional[int] = None
        self.plant_info: Optional[str] = None
        self.topics = {topic_key(name): _Topic(name, topic_qos(topic_key(name), self.mode))
                       for name in p['topics']}
        keys = {key.rsplit('/', 1)[-1]: key for key in self.topics}
        self.step_topic = keys.get('plant_state', keys.get('y'))   # the plant's steps
        self.first_step = None
        for key, topic in self.topics.items():
            topic.type_name = KNOWN_TYPES.get(key.rsplit('/', 1)[-1])
            if topic.type_name:
                self._subscribe(key, topic)
        self.exit_when_done = p['exit_when_done'] and self.mode == 'lockstep'
        self.finals = {key for key in self.topics if key.rsplit('/', 1)[-1] in FINAL_TOPICS}
        self.exit_when_done = self.exit_when_done and bool(self.finals)
        self.last_receive = time.monotonic()
        self.fetches = [self._parameter_fetch(name) for name in p['node_names']]
        self.deadline = time.monotonic() + p['param_timeout']
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, '/diagnostics', topic_qos('diagnostics', self.mode))
        self.create_timer(DIAGNOSTICS_PERIOD, self.diagnostics_callback, clock=steady)
        self.create_timer(FLUSH_PERIOD, self.flush_callback, clock=steady)
        self.poll_timer = self.create_timer(POLL_PERIOD, self.poll_callback, clock=steady)

    # -- recording ------------------------------------------------------------------------
    def _subscribe(self, key: str, topic: _Topic) -> None:
        """Create the raw subscription of a topic whose type is known."""
        msg_type = message_class(topic.type_name)
        topic.subscription = self.create_subscription(
            msg_type, topic.name, self._record_callback(key), topic.qos, raw=True)

    def _record_callback(self, key: str) -> Callable[[bytes], None]:
        """Return the subscription callback of one topic."""
        def callback(data: bytes) -> None:
            self.record(key, data)
        return callback

    def _publisher_metadata(self, channel: str, fallback: QoSProfile) -> tuple:
        """Return (offered QoS as rosbag2 YAML, RIHS01 type hash) of a topic's publishers."""
        infos = self.get_publishers_info_by_topic(channel)
        qos = ''.join(qos_to_yaml(info.qos_profile) for info in infos) or qos_to_yaml(fallback)
        hashes = [str(info.topic_type_hash) for info in infos]
        return qos, (hashes[0] if hashes else None)

    def channel_name(self, resolved: str) -> str:
        """Return the recorded name of a topic (``relative_names``: without the namespace)."""
        prefix = self.get_namespace().rstrip('/')
        if self.relative_names and prefix and resolved.startswith(prefix + '/'):
            return resolved[len(prefix):]
        return resolved

    def record(self, key: str, data: bytes) -> None:
        """Write one received message (raw CDR) of a configured topic."""
        topic = self.topics[key]
        receive_ns = time.time_ns()
        if topic.type_name != 'diagnostic_msgs/msg/DiagnosticArray':   # (its own, 2 Hz, too)
            self.last_receive = time.monotonic()                  # the quiet of the run's data
        if self.seal.enabled and topic.type_name == 'sensor_msgs/msg/JointState' and \
                self._run_topic(topic) and not self._genuine(key, data):
            return
        if topic.type_name in STAMPED_TYPES:
            try:
                log_ns = cdr_stamp_ns(data)
            except RecordError as err:
                self.get_logger().warning(f'{topic.name}: dropped a message: {err}')
                return
            if topic.type_name != 'diagnostic_msgs/msg/DiagnosticArray':
                self.latest_ns = max(log_ns, self.latest_ns or 0)
            if topic.type_name == 'rosgraph_msgs/msg/Clock':
                self.latest_clock_ns = log_ns
            elif key in self.finals and frame_of(cdr_frame_id(data)) == FINAL_FRAME:
                self.finals.discard(key)
        elif self.latest_clock_ns is not None:
            log_ns = self.latest_clock_ns
        elif self.latest_ns is not None:
            log_ns = self.latest_ns
        else:
            log_ns = max(0, self.get_clock().now().nanoseconds)
        if topic.channel is None:
            topic.channel = self.channel_name(topic.subscription.topic_name)
            qos, type_hash = self._publisher_metadata(topic.subscription.topic_name,
                                                      topic.qos)
            self.writer.add_channel(topic.channel, topic.type_name, qos, type_hash)
        self.writer.write(topic.channel, data, log_time=log_ns, publish_time=receive_ns)
        topic.count += 1
        if key == self.step_topic and self.first_step is None:
            self._note_start(log_ns, receive_ns)
        if topic.type_name == 'std_msgs/msg/String' and key.endswith('plant_info'):
            self._store_plant_info(data)

    def _note_start(self, stamp_ns: int, receive_ns: int) -> None:
        """Put the run's start (the plant's first step) into the metadata."""
        self.first_step = stamp_ns
        wall = stamp_ns if self.mode == 'realtime' else receive_ns
        when = datetime.datetime.fromtimestamp(wall / 1e9, datetime.timezone.utc)
        self.writer.update_metadata(first_step_stamp_ns=stamp_ns,
                                    wall_clock_start=when.isoformat(timespec='microseconds'))

    def _run_topic(self, topic) -> bool:
        """Return True for a topic of the run's own nodes (tagged), not one of your system."""
        resolved = topic.subscription.topic_name
        leaf = resolved.rsplit('/', 1)[-1]
        return leaf in RUN_TOPICS and resolved == \
            self.get_namespace().rstrip('/') + '/' + leaf

    def _genuine(self, key: str, data: bytes) -> bool:
        """Return True for a sample tagged by the run (:mod:`rlses_ros.nodes.seal`)."""
        try:
            sample = decode_joint_state(data)
            _, genuine = self.seal.check(key.rsplit('/', 1)[-1], sample.stamp,
                                         sample.frame_id, sample.position, sample.velocity,
                                         sample.effort)
        except Exception:  # noqa: BLE001 (bytes that do not decode are not the run's)
            genuine = False
        if not genuine:
            self.foreign[key] = self.foreign.get(key, 0) + 1
        return genuine

    def _store_plant_info(self, data: bytes) -> None:
        """Keep the plant description (JSON text) for the metadata."""
        text = deserialize_message(data, String).data
        try:
            json.loads(text)
        except ValueError:
            self.get_logger().warning('plant_info is not JSON: stored as it is')
        self.plant_info = text
        self.writer.update_metadata(plant_info=text)

    # -- parameters of the other nodes ------------------------------------------------------
    def _parameter_fetch(self, name: str) -> _ParameterFetch:
        """Create the service clients that fetch one node's parameters."""
        if not name.startswith('/'):
            name = self.get_namespace().rstrip('/') + '/' + name
        return _ParameterFetch(
            node=name,
            list_client=self.create_client(ListParameters, f'{name}/list_parameters'),
            get_client=self.create_client(GetParameters, f'{name}/get_parameters'))

    def _advance_fetch(self, fetch: _ParameterFetch) -> None:
        """Send the next request of a fetch once its service is available."""
        if fetch.state == 'waiting' and fetch.list_client.service_is_ready():
            fetch.state = 'listing'
            future = fetch.list_client.call_async(ListParameters.Request())
            future.add_done_callback(lambda f, fetch=fetch: self._listed(fetch, f))

    def _listed(self, fetch: _ParameterFetch, future: Any) -> None:
        """Ask for the values of the listed parameters."""
        response = future.result()
        if response is None:
            fetch.state = 'failed'
            return
        fetch.names = sorted(response.result.names)
        fetch.state = 'getting'
        future = fetch.get_client.call_async(GetParameters.Request(names=fetch.names))
        future.add_done_callback(lambda f, fetch=fetch: self._got(fetch, f))

    def _got(self, fetch: _ParameterFetch, future: Any) -> None:
        """Store the fetched parameter values."""
        response = future.result()
        if response is None:
            fetch.state = 'failed'
            return
        fetch.values = {name: parameter_value_to_python(value)
                        for name, value in zip(fetch.names, response.values)}
        fetch.state = 'done'

    def _fetches_ended(self) -> bool:
        """Return whether every parameter fetch has ended (done or failed)."""
        return all(f.state in ('done', 'failed') for f in self.fetches)

    def _fetch_status(self) -> str:
        """Return 'fetched' (every fetch ended), 'given up' (param_timeout) or 'pending'."""
        if self._fetches_ended():
            return 'fetched'
        return 'given up' if time.monotonic() >= self.deadline else 'pending'

    def parameters_snapshot(self) -> Dict[str, Dict[str, Any]]:
        """Return node name -> parameters of the recorder and every fetched node."""
        own = self.get_parameters_by_prefix('')
        nodes = {self.get_name(): {name: parameter.value for name, parameter in own.items()}}
        for fetch in self.fetches:
            if fetch.state == 'done':
                nodes[fetch.node.rsplit('/', 1)[-1]] = fetch.values
        return nodes

    def _update_metadata(self) -> None:
        """Put the current parameters and node status into the writer's metadata."""
        missing = [f.node for f in self.fetches if f.state != 'done']
        self.writer.update_metadata(
            parameters=json.dumps(self.parameters_snapshot(), sort_keys=True, default=str),
            nodes_missing=missing)

    def poll_callback(self) -> None:
        """Advance the parameter fetches and graph lookups; write the metadata once ready."""
        for fetch in self.fetches:
            self._advance_fetch(fetch)
        self._resolve_from_graph()
        fetched = self._fetches_ended()
        info_ready = self.plant_info is not None or not any(
            key.endswith('plant_info') for key in self.topics)
        if self.writer.metadata_written is None and (
                (fetched and info_ready) or time.monotonic() >= self.deadline):
            self._update_metadata()
            self.writer.write_metadata()
        subscribed = all(t.type_name is not None for t in self.topics.values())
        if self.writer.metadata_written is not None and fetched and subscribed:
            self.poll_timer.cancel()

    def _resolve_from_graph(self) -> None:
        """
        Subscribe topics of unknown type once a publisher shows their type.

        Such a topic (one of your system's) is read with the reliability and durability its
        publishers offer, as rosbag2 does: best effort if one of them is, volatile if one
        of them is, so that every publisher matches.
        """
        pending = {key: t for key, t in self.topics.items() if t.type_name is None}
        if not pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for key, topic in pending.items():
            name = self.resolve_topic_name(topic.name)
            types = graph.get(name)
            if types:
                topic.type_name = types[0]
                offered = [info.qos_profile for info in self.get_publishers_info_by_topic(name)]
                if any(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in offered):
                    topic.qos.reliability = ReliabilityPolicy.BEST_EFFORT
                if any(q.durability == DurabilityPolicy.VOLATILE for q in offered):
                    topic.qos.durability = DurabilityPolicy.VOLATILE
                try:
                    self._subscribe(key, topic)
                except TypeNotFoundError as err:
                    self.get_logger().error(f'{topic.name}: not recorded: {err}')
                    topic.type_name = ''     # resolved, but not recordable

    def start_line(self) -> str:
        """Return the line logged on start (run_node): output, mode and topics."""
        return (f'recorder (mcap_recorder): {self.mode}, output={self.output}, '
                f'topics={[t.name for t in self.topics.values()]}')

    def run_complete(self) -> bool:
        """Return True once every final step is recorded and the topics are quiet."""
        if not (self.exit_when_done and not self.finals and
                time.monotonic() - self.last_receive >= QUIET_PERIOD):
            return False
        self.diagnostics_callback()          # the final counts, acknowledged before the exit
        return True

    # -- health and flushing -----------------------------------------------------------------
    def diagnostics_callback(self) -> None:
        """Publish the per-topic message counts on /diagnostics."""
        total = sum(t.count for t in self.topics.values())
        values = [KeyValue(key=f'count/{key}', value=str(t.count))
                  for key, t in self.topics.items()]
        values += [KeyValue(key=f'dropped/{key}/foreign', value=str(n))
                   for key, n in sorted(self.foreign.items())]
        values += [KeyValue(key='total', value=str(total)),
                   KeyValue(key='output', value=self.output),
                   KeyValue(key='metadata',
                            value='written' if self.writer.metadata_written else 'pending'),
                   KeyValue(key='parameters', value=self._fetch_status())]
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_name(),
                                  hardware_id=self.get_fully_qualified_name(),
                                  message=f'recorded {total} messages', values=values)
        array = DiagnosticArray(status=[status])
        if self.latest_ns is None:
            array.header.stamp = self.get_clock().now().to_msg()
        else:  # the simulation time recorded so far keeps the file on one timeline
            array.header.stamp.sec, array.header.stamp.nanosec = divmod(
                self.latest_ns, 1_000_000_000)
        self.diagnostics_pub.publish(array)

    def flush_callback(self) -> None:
        """Hand the data written so far to the OS (bounds what a SIGKILL loses)."""
        self.writer.flush()

    def shutdown(self) -> None:
        """Finish the file before the node is destroyed (called by run_node)."""
        self.finish()

    def finish(self) -> None:
        """Write the final metadata, summary and footer; safe to call twice."""
        if self.writer.finished:
            return
        self._update_metadata()
        self.writer.write_metadata()
        self.writer.finish()


def main(args: Optional[List[str]] = None) -> int:
    """Run the recorder until SIGINT / SIGTERM (the file is finished); return the status."""
    return run_node(RecorderNode, args,
                    errors=(ParameterException, ParameterRangeError, RecordError, OSError))


if __name__ == '__main__':
    sys.exit(main())

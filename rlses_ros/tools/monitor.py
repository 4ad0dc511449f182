"""
The run monitor: an in-process rclpy node that follows a run from outside its loop.

One class serves ``rlses run`` (progress line, completion, the live arrays of the summary),
``rlses replay`` (the new record's counts) and the tests: it keeps, by stamp, the first
message of each JointState topic it watches, the latest key/values of every
``/diagnostics`` status (by node name) and the message counts the recorder reports.  It
runs on a context of its own and spins in a background thread (:meth:`RunMonitor.start`),
or is spun by its owner (:meth:`RunMonitor.spin_once`).

In a run's namespace it watches the run's topics and its ``<namespace>/diagnostics``, and
takes a status only from a node of that namespace (its ``hardware_id``, the node's full
name); :meth:`RunMonitor.check_publishers` looks at the publishers of the loop's topics in
the ROS graph and keeps every one that is not the node of the run that publishes the topic
(:meth:`RunMonitor.foreign_report`).
"""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rlses_ros.core.timebase import FINAL_FRAME, stamp_ns
from rlses_ros.nodes.main import make_executor, SPIN_PERIOD
from rlses_ros.nodes.qos import reader_qos
from rlses_ros.nodes.seal import RunSeal
from sensor_msgs.msg import JointState

__all__ = ['RunMonitor', 'DEFAULT_WATCH', 'PUBLISHERS']

#: JointState topics a run's monitor always watches (each costs a delivery per step; the
#: controller's samples are seen on theta_hat, stamped like theta)
DEFAULT_WATCH = ('plant_state', 'theta_hat')
#: node name of an endpoint whose node rmw has not announced (yet)
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'
#: s a publisher may stay without a known node before it counts as foreign
UNKNOWN_GRACE = 3.0
#: s :meth:`RunMonitor.close` waits for the spin thread, then as long for the executor
CLOSE_TIMEOUT = 2.0
#: topics of a run -> the node of the run that publishes them (all others are foreign)
PUBLISHERS = {'y': 'plant', 'plant_state': 'plant', 'plant_info': 'plant', 'clock': 'plant',
              'theta': 'controller', 'theta_hat': 'controller', 'gradient': 'estimator'}


class RunMonitor:
    """
    Follow a run: JointState samples by stamp, /diagnostics by node, recorder counts.

    Parameters
    ----------
    mode : str
        'lockstep' or 'realtime' (the QoS of the watched topics).
    topics : sequence of str
        JointState topics to keep (besides none: pass :data:`DEFAULT_WATCH` for a run).
    recorder_output : str, optional
        Count only the recorder whose ``output`` is this path (default: any recorder).
    name : str
        Node name.
    domain_id : int, optional
        ROS domain (default: ``ROS_DOMAIN_ID`` of the environment).
    step_topic : str
        The topic whose samples are the steps of the run (:attr:`state`, :attr:`final_stamp`):
        ``plant_state``, or ``y`` in a run against your own system.
    namespace : str
        Namespace of the run ('/': none).
    publishers : dict, optional
        Topic -> the run's node that publishes it (default :data:`PUBLISHERS`).
    key : str, optional
        The run's key (:mod:`rlses_ros.nodes.seal`): samples without the run's tag are
        counted in :attr:`foreign_samples` and not kept.

    Attributes
    ----------
    live : dict
        Topic -> {stamp ns: positions} (the first sample of each stamp).
    diagnostics : dict
        Node name -> latest key/values of its /diagnostics status.
    diagnostics_stamps : dict
        Node name -> header stamp (ns) of that status.
    diagnostics_levels : dict
        Node name -> (level, message) of that status.
    recorded : dict
        Topic key (``y``, ``clock``, ...) -> messages the recorder has written.
    final_stamp : int or None
        Stamp of the ``step_topic`` sample that carried the final frame.
    finals : dict
        Topic -> stamp of its message that carried the final frame (watched topics).

    """

    def __init__(self, mode='lockstep', topics=DEFAULT_WATCH, recorder_output=None,
                 name='rlses_run', domain_id=None, namespace='/', publishers=None, key=None,
                 step_topic='plant_state'):
        self.step_topic = step_topic
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.namespace = namespace if namespace not in ('', '/') else '/'
        self.node = rclpy.create_node(name, context=self.context, enable_rosout=False,
                                      namespace=self.namespace)
        self.live = {t: {} for t in dict.fromkeys(topics)}
        self.recorder_output = recorder_output
        self.recorded, self.diagnostics, self.diagnostics_stamps = {}, {}, {}
        self.recorder_dropped = {}    # '<topic>/<reason>' -> samples the recorder dropped
        self.diagnostics_levels = {}
        self.publishers = dict(PUBLISHERS if publishers is None else publishers)
        self.foreign = {}             # topic -> {node full name: description}
        self.seal = RunSeal(key or '')
        self.foreign_samples = {}     # topic -> samples without the run's tag
        self._unknown = {}            # gid -> when first seen without a known node
        self.lock = threading.Lock()
        self.final_stamp = None
        self.finals = {}
        qos = reader_qos(mode)
        for topic, store in self.live.items():
            self.node.create_subscription(JointState, topic, self._keeper(topic, store), qos)
        self.node.create_subscription(DiagnosticArray, self.system_topic('/diagnostics'),
                                      self._diag, 50)
        # the EventsExecutor takes less CPU per message than the single-threaded one: CPU
        # that the nodes of the run need
        self.executor = make_executor('events', context=self.context)
        self.executor.add_node(self.node)
        self.thread = None
        self._stop = False
        self._closed = None         # 'clean' or 'stuck' once closed
        self.errors = []            # exceptions raised in callbacks of the spin thread

    @property
    def state(self):
        """Return the kept ``step_topic`` samples by stamp (the plant's steps)."""
        return self.live.get(self.step_topic, {})

    @property
    def theta_hat(self):
        """Return the kept ``theta_hat`` samples by stamp."""
        return self.live.get('theta_hat', {})

    def _keeper(self, topic, store):
        def keep(msg):
            ns = stamp_ns(msg.header.stamp)
            frame, genuine = self.seal.unseal(topic, msg)
            if not genuine:
                with self.lock:
                    self.foreign_samples[topic] = self.foreign_samples.get(topic, 0) + 1
                return
            store.setdefault(ns, list(msg.position))
            if frame == FINAL_FRAME:
                self.finals[topic] = ns
                if topic == self.step_topic:
                    self.final_stamp = ns
        return keep

    def diagnostic(self, node, key):
        """Return the latest /diagnostics value ``key`` of ``node`` (None if not seen)."""
        with self.lock:
            return self.diagnostics.get(node, {}).get(key)

    def system_topic(self, topic):
        """Return the name of an absolute topic (/clock, /diagnostics) in the run."""
        return topic if self.namespace == '/' else self.namespace + topic

    def _diag(self, msg):
        for status in msg.status:
            if self.namespace != '/' and status.hardware_id.rsplit('/', 1)[0] != self.namespace:
                continue                    # not a node of this run
            values = {kv.key: kv.value for kv in status.values}
            name = status.name.split(':')[0]
            with self.lock:
                self.diagnostics[name] = values
                self.diagnostics_stamps[name] = stamp_ns(msg.header.stamp)
                self.diagnostics_levels[name] = (int.from_bytes(status.level, 'little')
                                                 if isinstance(status.level, bytes)
                                                 else int(status.level), status.message)
            if status.name.startswith('recorder') and self.recorder_output in (
                    None, values.get('output')):
                for key, value in values.items():
                    if key.startswith('count/'):
                        self.recorded[key[6:]] = int(value)
                    elif key.startswith('dropped/'):
                        self.recorder_dropped[key[8:]] = int(value)   # <topic>/<reason>

    def recorder_work(self, topics):
        """
        Return what the recorder has done on ``topics``: (recorded, dropped) per topic.

        Reading and dropping a foreign sample is work too: a recorder that drains a flood
        records nothing new for a while but is not standing still.
        """
        with self.lock:
            dropped = {}
            for key, n in self.recorder_dropped.items():
                topic = key.rsplit('/', 1)[0]
                dropped[topic] = dropped.get(topic, 0) + n
            return {t: (self.recorded.get(t, 0), dropped.get(t, 0))
                    for t in topics if t in self.recorded or t in dropped}

    def check_publishers(self):
        """
        Look at the publishers of the run's topics; keep the foreign ones.

        Foreign: any publisher that is not the run's node of that topic (by name and
        namespace), and every publisher of a topic beyond the first that carries that
        name (a process that took the node's name).  A publisher whose node is not known
        yet (DDS announces endpoints before rmw announces their node) counts once it stayed
        unknown for :data:`UNKNOWN_GRACE` s.  Return :meth:`foreign_report`.
        """
        now = time.monotonic()
        for topic, owner in self.publishers.items():
            name = self.system_topic('/clock') if topic == 'clock' else \
                self.node.resolve_topic_name(topic)
            try:
                infos = self.node.get_publishers_info_by_topic(name)
            except Exception:  # noqa: BLE001 (the context is shutting down)
                return self.foreign_report()
            own = [i for i in infos if i.node_name == owner and
                   i.node_namespace == self.namespace]
            others = [i for i in infos if i not in own] + own[1:]
            for info in others:
                full = info.node_namespace.rstrip('/') + '/' + info.node_name
                gid = ''.join(f'{b:02x}' for b in info.endpoint_gid)[:24]
                if info.node_name == UNKNOWN_NODE:
                    first = self._unknown.setdefault(gid, now)
                    if now - first < UNKNOWN_GRACE:
                        continue
                    full = 'without a ROS node (plain DDS)'

                text = f'node {full} (gid {gid}...)'
                if info in own[1:]:
                    text += f": a second publisher named like the run's {owner}"
                with self.lock:
                    self.foreign.setdefault(topic, {})[full + gid] = text
        return self.foreign_report()

    def foreign_report(self):
        """
        Return {topic: text} of what came from outside the run on each topic so far.

        The foreign publishers seen in the graph, the foreign samples this monitor got and
        those the run's nodes dropped (their ``dropped/<topic>/foreign`` counts).
        """
        with self.lock:
            report = {t: sorted(d.values()) for t, d in self.foreign.items() if d}
            for topic, n in self.foreign_samples.items():
                report.setdefault(topic, []).append(f'{n} foreign samples seen by the monitor')
            for node, values in sorted(self.diagnostics.items()):
                for key, value in values.items():
                    parts = key.split('/')
                    if len(parts) == 3 and parts[0] == 'dropped' and parts[2] == 'foreign':
                        report.setdefault(parts[1], []).append(
                            f'{value} foreign samples dropped by {node}')
        return {topic: '; '.join(texts) for topic, texts in sorted(report.items())}

    def spin_once(self, timeout):
        """Process callbacks for at most ``timeout`` s (when not started in a thread)."""
        self.executor.spin_once(timeout_sec=timeout)

    def watch(self, topic, callback, mode='lockstep'):
        """Subscribe ``callback`` to a JointState ``topic`` with the QoS of ``mode``."""
        return self.node.create_subscription(JointState, topic, callback, reader_qos(mode))

    def start(self):
        """Spin in a background thread (the caller's thread watches the run)."""
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        return self

    def _spin(self):
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=SPIN_PERIOD)
            except Exception as exc:  # noqa: BLE001 (kept for the owner; shutdown races)
                if self._stop:
                    break
                self.errors.append(exc)

    def close(self, timeout=CLOSE_TIMEOUT):
        """
        Stop spinning, destroy the node and shut its context down, in about 2 timeout s.

        Bounded: a spin thread still inside a callback after ``timeout`` s keeps its node
        (destroying a node under a running callback can crash the process; the thread is a
        daemon and ends with it), and the executor is given ``timeout`` s more to finish
        (``shutdown()`` without a bound would wait for the callback for ever).  Return True
        if everything stopped in time, else False with the reason in :attr:`errors`.
        Closing again does nothing.
        """
        if self._closed:
            return self._closed == 'clean'
        self._stop = True
        if self.thread is not None:
            self.thread.join(timeout=timeout)
        stuck = self.thread is not None and self.thread.is_alive()
        clean = self.executor.shutdown(timeout_sec=timeout) and not stuck
        if clean:
            self.node.destroy_node()
        else:
            self.errors.append(RuntimeError(
                f'{self.node.get_name()}: a callback was still running {timeout:g} s after '
                'close(); the monitor node is left to the process exit'))
        rclpy.try_shutdown(context=self.context)
        self._closed = 'clean' if clean else 'stuck'
        return clean

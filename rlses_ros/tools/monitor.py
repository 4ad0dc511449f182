"""
The run monitor: an in-process rclpy node that follows a run from outside its loop.

One class serves ``rlses run`` (progress line, completion, the live arrays of the summary),
``rlses replay`` (the new record's counts) and the tests: it keeps, by stamp, the first
message of each JointState topic it watches, the latest key/values of every
``/diagnostics`` status (by node name) and the message counts the recorder reports.  It
runs on a context of its own and spins in a background thread (:meth:`RunMonitor.start`),
or is spun by its owner (:meth:`RunMonitor.spin_once`).
"""

import threading

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rlses_ros.core.timebase import FINAL_FRAME, stamp_ns
from rlses_ros.nodes.main import make_executor, SPIN_PERIOD
from rlses_ros.nodes.qos import es_qos
from sensor_msgs.msg import JointState

__all__ = ['RunMonitor', 'DEFAULT_WATCH']

#: JointState topics a run's monitor always watches (each costs a delivery per step)
DEFAULT_WATCH = ('plant_state', 'theta_hat')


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

    Attributes
    ----------
    live : dict
        Topic -> {stamp ns: positions} (the first sample of each stamp).
    diagnostics : dict
        Node name -> latest key/values of its /diagnostics status.
    diagnostics_stamps : dict
        Node name -> header stamp (ns) of that status.
    recorded : dict
        Topic key (``y``, ``clock``, ...) -> messages the recorder has written.
    final_stamp : int or None
        Stamp of the ``plant_state`` that carried the final frame.
    finals : dict
        Topic -> stamp of its message that carried the final frame (watched topics).

    """

    def __init__(self, mode='lockstep', topics=DEFAULT_WATCH, recorder_output=None,
                 name='rlses_run', domain_id=None):
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context, enable_rosout=False)
        self.live = {t: {} for t in dict.fromkeys(topics)}
        self.recorder_output = recorder_output
        self.recorded, self.diagnostics, self.diagnostics_stamps = {}, {}, {}
        self.lock = threading.Lock()
        self.final_stamp = None
        self.finals = {}
        qos = es_qos(mode)
        for topic, store in self.live.items():
            self.node.create_subscription(JointState, topic, self._keeper(topic, store), qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 50)
        # the EventsExecutor costs a third of the CPU per message of the single-threaded
        # one, CPU that the nodes of the run need on a small machine
        self.executor = make_executor('events', context=self.context)
        self.executor.add_node(self.node)
        self.thread = None
        self._stop = False
        self.errors = []            # exceptions raised in callbacks of the spin thread

    @property
    def state(self):
        """Return the kept ``plant_state`` samples by stamp (the plant's steps)."""
        return self.live.get('plant_state', {})

    @property
    def theta_hat(self):
        """Return the kept ``theta_hat`` samples by stamp."""
        return self.live.get('theta_hat', {})

    def _keeper(self, topic, store):
        def keep(msg):
            ns = stamp_ns(msg.header.stamp)
            store.setdefault(ns, list(msg.position))
            if msg.header.frame_id == FINAL_FRAME:
                self.finals[topic] = ns
                if topic == 'plant_state':
                    self.final_stamp = ns
        return keep

    def _diag(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            name = status.name.split(':')[0]
            with self.lock:
                self.diagnostics[name] = values
                self.diagnostics_stamps[name] = stamp_ns(msg.header.stamp)
            if status.name.startswith('recorder') and self.recorder_output in (
                    None, values.get('output')):
                for key, value in values.items():
                    if key.startswith('count/'):
                        self.recorded[key[6:]] = int(value)

    def spin_once(self, timeout):
        """Process callbacks for at most ``timeout`` s (when not started in a thread)."""
        self.executor.spin_once(timeout_sec=timeout)

    def watch(self, topic, callback, mode='lockstep'):
        """Subscribe ``callback`` to a JointState ``topic`` with the QoS of ``mode``."""
        return self.node.create_subscription(JointState, topic, callback, es_qos(mode))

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

    def close(self):
        """Stop spinning, destroy the node and shut its context down."""
        self._stop = True
        if self.thread is not None:
            self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

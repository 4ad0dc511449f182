"""
``rlses run --foxglove [PORT]``: every topic of a run, live, over the Foxglove WebSocket protocol.

A :class:`FoxgloveBridge` is an in-process rclpy node (own context, like the run monitor)
with a raw subscription per topic of the run and a WebSocket server of the ``foxglove-sdk``
package (default ``127.0.0.1:8765``; bind another host only on a trusted network).  Each ROS
topic is served as a raw channel of the same name with its ``ros2msg`` schema (the ``.msg``
text with its dependencies, as in the records) and the received ``cdr`` bytes, so Foxglove
decodes it like a ROS 2 connection; log times are the recorder's (the header stamp, else the
latest stamp seen), so the live view and the record share one time line.  Besides, a JSON
channel ``/rlses/plant_state`` carries ``plant_state`` by field name (``y_true``, ``slip``,
``theta_star_0`` ..., and its ``header.stamp``), with ``theta_star_<i>`` and ``y_star``
taken from ``plant_info`` where the plant does not publish them: JointState values are
positional, names are what a layout (``config/foxglove/rlses.json``) can rely on for every
plant.

Lockstep runs last seconds, so ``rlses run`` first waits (:meth:`FoxgloveBridge.
wait_for_client`) until a client has subscribed and its subscriptions have settled; the
nodes' start gates count the bridge's subscriptions as readers, so step 0 reaches it.  Real
time: no wait (like a robot, the run does not wait for a viewer).
"""

import json
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.serialization import deserialize_message
from rlses_ros.nodes.main import make_executor, SPIN_PERIOD
from rlses_ros.nodes.recorder import KNOWN_TYPES, STAMPED_TYPES, topic_qos
from rlses_ros.nodes.tables import DEFAULT_TOPICS
from rlses_ros.records.cdr import cdr_stamp_ns
from rlses_ros.records.msgdefs import message_class, message_definition
from sensor_msgs.msg import JointState

__all__ = ['DEFAULT_PORT', 'DEFAULT_HOST', 'FoxgloveBridge', 'PLANT_STATE_VIEW', 'SETTLE']

DEFAULT_PORT = 8765
DEFAULT_HOST = '127.0.0.1'
#: the JSON view of plant_state (by field name)
PLANT_STATE_VIEW = '/rlses/plant_state'
#: s without a new subscription after which a client's subscriptions count as settled
SETTLE = 0.5
#: messages buffered per client (a lockstep run sends thousands per second)
BACKLOG = 200_000


def _listener_class():
    """Return a ServerListener that records subscriptions (import foxglove lazily)."""
    from foxglove.websocket import ServerListener

    class Subscriptions(ServerListener):
        """Counts subscriptions and the time of the latest one."""

        def __init__(self):
            self.lock = threading.Lock()
            self.topics = set()
            self.latest = None

        def on_subscribe(self, client, channel):
            with self.lock:
                self.topics.add(channel.topic)
                self.latest = time.monotonic()

        def on_unsubscribe(self, client, channel):
            pass

    return Subscriptions


class FoxgloveBridge:
    """
    Serve the topics of a run over the Foxglove WebSocket protocol.

    Parameters
    ----------
    mode : str
        'lockstep' or 'realtime' (the QoS of the subscriptions, as the recorder's).
    port : int
        TCP port of the WebSocket server (0: any free port, see :attr:`port`).
    host : str
        Address to bind (default the loopback only).
    topics : sequence of str
        ROS topics to serve (default: those the recorder records).
    namespace : str
        Namespace of the run: the bridge subscribes there (``/clock`` and ``/diagnostics``
        as ``NS/clock``, ``NS/diagnostics``) and serves each topic under its name in the
        run (``/y``, ``/clock``), so a layout fits every run.

    """

    def __init__(self, mode='lockstep', port=DEFAULT_PORT, host=DEFAULT_HOST,
                 topics=DEFAULT_TOPICS, domain_id=None, namespace='/'):
        import foxglove
        self.mode = mode
        self.topics = tuple(topics)
        self.fox = foxglove.Context()
        self.subscriptions = _listener_class()()
        self.server = foxglove.start_server(
            name='rlses_ros', host=host, port=port, context=self.fox,
            server_listener=self.subscriptions, message_backlog_size=BACKLOG)
        self.host, self.port = host, self.server.port
        self.channels = {}
        self.latest_ns = None
        self.plant_info = {}
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        namespace = namespace if namespace not in ('', '/') else '/'
        self.node = rclpy.create_node('rlses_foxglove', context=self.context,
                                      enable_rosout=False, namespace=namespace)
        prefix = namespace.rstrip('/')
        for name in self.topics:
            key = name.lstrip('/')
            type_name = KNOWN_TYPES.get(key.rsplit('/', 1)[-1])
            if type_name is None:
                continue
            topic = self.node.resolve_topic_name(name)
            if name.startswith('/') and prefix:
                name = prefix + name              # /clock, /diagnostics of the run
            elif prefix and topic.startswith(prefix + '/'):
                topic = topic[len(prefix):]       # served under its name in the run
            self.channels[key] = (foxglove.Channel(
                topic, message_encoding='cdr', context=self.fox, schema=foxglove.Schema(
                    name=type_name, encoding='ros2msg',
                    data=message_definition(type_name).encode('utf-8'))), type_name)
            self.node.create_subscription(message_class(type_name), name,
                                          self._callback(key), topic_qos(key, mode), raw=True)
        self.view = foxglove.Channel(PLANT_STATE_VIEW, message_encoding='json', context=self.fox,
                                     schema={'type': 'object', 'properties': {
                                         'header': {'type': 'object'}},
                                         'additionalProperties': {'type': 'number'}})
        self.executor = make_executor('events', context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    @property
    def url(self):
        """Return the WebSocket URL to open in Foxglove."""
        return f'ws://{"localhost" if self.host == DEFAULT_HOST else self.host}:{self.port}'

    def _callback(self, key):
        channel, type_name = self.channels[key]
        stamped = type_name in STAMPED_TYPES
        last = key.rsplit('/', 1)[-1]

        def forward(data):
            if stamped:
                log_ns = cdr_stamp_ns(data)
                if last != 'diagnostics':
                    self.latest_ns = max(log_ns, self.latest_ns or 0)
            else:
                log_ns = self.latest_ns if self.latest_ns is not None else time.time_ns()
            channel.log(bytes(data), log_time=log_ns)
            if last == 'plant_info':
                self._keep_plant_info(data, type_name)
            elif last == 'plant_state':
                self._view(data, log_ns)
        return forward

    def _keep_plant_info(self, data, type_name):
        try:
            info = json.loads(deserialize_message(data, message_class(type_name)).data)
        except (ValueError, AttributeError):
            return
        if isinstance(info, dict):
            self.plant_info = info

    def _view(self, data, log_ns):
        """Log plant_state by field name, with the optimum of plant_info where it is missing."""
        msg = deserialize_message(data, JointState)
        view = {'header': {'stamp': {'sec': msg.header.stamp.sec,
                                     'nsec': msg.header.stamp.nanosec}}}
        view.update({name: float(value) for name, value in zip(msg.name, msg.position)})
        for i, value in enumerate(self.plant_info.get('theta_star') or []):
            view.setdefault(f'theta_star_{i}', float(value))
        if self.plant_info.get('y_star') is not None:
            view.setdefault('y_star', float(self.plant_info['y_star']))
        self.view.log(view, log_time=log_ns)

    def _spin(self):
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=SPIN_PERIOD)
            except Exception:  # noqa: BLE001 (shutdown races; a bad message is dropped)
                if self._stop:
                    break

    def wait_for_client(self, stopped=lambda: False, timeout=None):
        """
        Wait until a client subscribed and no new subscription came for :data:`SETTLE` s.

        Returns False if ``stopped()`` turned true or ``timeout`` s passed first.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while not stopped():
            with self.subscriptions.lock:
                latest = self.subscriptions.latest
            if latest is not None and time.monotonic() - latest >= SETTLE:
                return True
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(0.05)          # polling the server's subscription state
        return False

    def close(self):
        """Stop the server and the node."""
        self._stop = True
        self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.server.stop()

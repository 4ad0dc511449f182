"""
The floor of ``cpu_benchmark.py``: the real-time loop's messages with no ES work at all.

Three processes that exchange exactly what plant, estimator and controller exchange at each
real-time step, with the same QoS, readers (polled ones included:
``rlses_ros.nodes.base.polled_reader``), executor and spin loop as the nodes, and nothing
else: the plant's timer takes the thetas that came and publishes ``y`` and ``plant_state``;
the estimator answers each ``y`` with a ``gradient`` after taking ``theta`` and ``dither``;
the controller answers each gradient with ``theta``, ``dither``
and ``theta_hat`` (its timer publishes until the first gradient).  No parameters, no model,
no estimate, no run tags, no /diagnostics, no stall timers (``best_effort``: the same
with best-effort writers and readers instead of reliable ones).  What such a process takes is
what rclpy and Fast DDS cost for the step's messages: the part of a node's CPU that no
change to the node's own code can remove.  ``cpu_benchmark.py --floor`` runs it side by
side with the nodes.

    python benchmarks/cpu_floor.py plant|estimator|controller RATE DURATION [best_effort]
"""

import signal
import sys
import time

import rclpy
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rlses_ros.nodes.base import ESNode, polled_reader
from rlses_ros.nodes.main import make_executor, SPIN_PERIOD
from rlses_ros.nodes.messages import encode_joint_state
from rlses_ros.nodes.qos import es_qos, reader_qos
from sensor_msgs.msg import JointState

_NAMES = ('theta_0',)


def _take_all(sub):
    """Take every waiting message of a polled reader; return how many."""
    return sum(1 for _ in ESNode.take_all(sub))


def _publish(pub, ns, frame=''):
    pub.publish(encode_joint_state(ns, _NAMES, (0.5,), frame_id=frame))


def build(node, role, rate, duration, best_effort=False):
    """Create the role's readers, writers and timer on ``node`` (``best_effort``: its QoS)."""
    qos, rqos = es_qos('realtime'), reader_qos('realtime')
    if best_effort:
        qos.reliability = rqos.reliability = ReliabilityPolicy.BEST_EFFORT
    if role == 'plant':
        y = node.create_publisher(JointState, 'y', qos)
        state = node.create_publisher(JointState, 'plant_state', qos)
        theta = polled_reader(node, 'theta', rqos)
        run = {'first': None, 'done': False}

        def tick():
            got = _take_all(theta)
            if run['done'] or (run['first'] is None and not got):
                return
            ns = time.time_ns()
            if run['first'] is None:
                run['first'] = ns
            final = ns - run['first'] >= duration * 1e9
            frame = 'final' if final else ''
            _publish(y, ns, frame)
            _publish(state, ns, frame)
            run['done'] = final
        return node.create_timer(1.0 / rate, tick)
    if role == 'estimator':
        gradient = node.create_publisher(JointState, 'gradient', qos)
        inputs = [polled_reader(node, topic, rqos) for topic in ('theta', 'dither')]

        def on_y(data):
            for sub in inputs:
                _take_all(sub)
            _publish(gradient, time.time_ns())
        return node.create_subscription(JointState, 'y', on_y, rqos, raw=True)
    pubs = [node.create_publisher(JointState, topic, qos)
            for topic in ('theta', 'dither', 'theta_hat')]
    timer = []

    def answer():
        ns = time.time_ns()
        for pub in pubs:
            _publish(pub, ns)

    def on_gradient(data):
        if timer:                     # the gradients drive the loop from now on
            timer.pop().cancel()
        answer()
    node.create_subscription(JointState, 'gradient', on_gradient, rqos, raw=True)
    timer.append(node.create_timer(1.0 / rate, answer))
    return timer


def main(argv):
    """Run one floor process until SIGINT/SIGTERM."""
    role, rate, duration = argv[0], float(argv[1]), float(argv[2])
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(role)
    keep = build(node, role, rate, duration, 'best_effort' in argv[3:])
    executor = make_executor('events')
    executor.add_node(node)
    while not stop and rclpy.ok():
        executor.spin_once(timeout_sec=SPIN_PERIOD)
    del keep
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))

"""
A process that attacks a run from inside its domain and namespace (a test helper).

``python rogue_node.py NAMESPACE MODE COUNT``: an ordinary rclpy node named ``rogue`` that
uses the QoS of the lockstep topics and

* ``steer``: answers every theta_k of the run on ``gradient`` with the stamp of theta_k and a
  value that drags theta_hat to 0.9 (the run's optimum is elsewhere), and repeats the
  latest answer as fast as it can (in real time the controller takes the newest);
* ``future``: once the loop is past step 20, publishes COUNT ``y`` samples stamped on the
  next COUNT steps (the first sample of a stamp wins a slot in the estimator's buffer);
* ``flood``: from step 20 on, publishes COUNT ``y`` samples on the grid just ahead of the
  loop and off the grid as fast as it can, then stops;

then keeps the node up until SIGINT / SIGTERM (its publishers stay in the graph).  It prints
``sent N`` when its attack is over.
"""

import math
import signal
import sys

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

STEP = 10_000_000
#: writers transient local, readers volatile: they match the lockstep and the real-time QoS
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                 reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


def sample(ns, names, values):
    """Return a JointState stamped ``ns``."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ns), 1_000_000_000)
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def main(namespace, mode, count):
    """Attack the run in ``namespace`` (see the module docstring)."""
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *a: stop.append(1))
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node('rogue', namespace=namespace)
    pubs = {t: node.create_publisher(JointState, t, QOS) for t in ('y', 'gradient')}
    seen = {'k': -1}

    def on_theta(msg):
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        seen['k'] = max(seen['k'], ns // STEP)
        if mode == 'steer':
            seen['answer'] = sample(ns, ['theta_0'], [20.0 * (0.9 - msg.position[0])])
            pubs['gradient'].publish(seen['answer'])

    node.create_subscription(JointState, 'theta', on_theta, READER_QOS)
    sent = 0
    while not stop and rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.001)
        k = seen['k']
        if mode == 'steer' and 'answer' in seen:     # again and again: in real time the
            pubs['gradient'].publish(seen['answer'])  # controller takes the newest
        if mode == 'future' and not sent and k >= 20:
            for j in range(1, count + 1):
                pubs['y'].publish(sample((k + j) * STEP, ['y'], [5.0]))
            sent = count
            print(f'sent {sent}', flush=True)
        elif mode == 'flood' and sent < count and k >= 20:
            for j in range(1, 51):
                pubs['y'].publish(sample((k + j) * STEP, ['y'], [math.nan]))
                pubs['y'].publish(sample((k + j) * STEP + 1234, ['y'], [0.0]))
            sent += 100
            if sent >= count:
                print(f'sent {sent}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 0)

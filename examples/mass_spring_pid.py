"""
Your own system, for the walk-through: a PID-controlled mass on a spring as a ROS 2 node.

A plain rclpy node, written as a user would write one (it does not import rlses_ros): it
simulates the loop of ``mass_spring.py`` in real time (exact steps of ``step`` s, caught up
with the wall clock at every timer tick), takes its gains ``kp``, ``ki``, ``kd`` as
parameters that can change while it runs, and publishes its performance on
``tracking_error`` (std_msgs/Float64, m): the RMS tracking error of the square-wave
reference over the last period, ``rate`` times a second.  A set of gains that is negative
or that would make the closed loop unstable (Routh-Hurwitz) is rejected with the reason,
as a careful controller node does; the gains it had stay.

Run it with the venv's Python (``make venv`` first)::

    .venv/bin/python examples/mass_spring_pid.py --ros-args -p kd:=3.0

and tune ``kd`` with ``rlses run config/tune_parameters.yaml`` (README, "Your own
system").  ``.venv/bin/python examples/mass_spring.py`` prints the optimal kd.
"""

import time

from mass_spring import DEFAULTS, MassSpringPID, why_unstable     # beside this file
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import Float64

GAINS = ('kp', 'ki', 'kd')
#: the simulation may fall behind the wall clock by at most this much (s) before it slips
MAX_LAG = 0.5


class MassSpringPIDNode(Node):
    """Node ``mass_spring_pid``: the simulated loop, its gains and its tracking error."""

    def __init__(self):
        super().__init__('mass_spring_pid')
        fixed = ParameterDescriptor(read_only=True)
        physics = {name: self.declare_parameter(name, DEFAULTS[name], fixed).value
                   for name in ('mass', 'damping', 'stiffness', 'amplitude', 'half_period')}
        self.step = self.declare_parameter('step', 0.001, fixed).value
        rate = self.declare_parameter('rate', 100.0, fixed).value
        gains = {name: self.declare_parameter(name, DEFAULTS[name], ParameterDescriptor(
            description=f'PID gain {name} (>= 0, closed loop stable)')).value
            for name in GAINS}
        self.physics = physics
        self.loop = MassSpringPID(**physics, **gains, step=self.step)
        self.add_on_set_parameters_callback(self.validate_callback)
        self.add_post_set_parameters_callback(self.apply_callback)
        self.pub = self.create_publisher(Float64, 'tracking_error', 10)
        self.start = None
        self.timer = self.create_timer(1.0 / rate, self.timer_callback)
        self.get_logger().info(f'mass on a spring, PID gains {gains}; publishing '
                               f'{self.pub.topic_name} at {rate:g} Hz')

    def validate_callback(self, params):
        """Reject gains that are negative or make the closed loop unstable."""
        gains = dict(zip(GAINS, self.loop.gains))
        for param in params:
            if param.name in GAINS:
                gains[param.name] = param.value
        why = why_unstable(self.physics['mass'], self.physics['damping'],
                           self.physics['stiffness'], gains['kp'], gains['ki'], gains['kd'])
        return SetParametersResult(successful=not why, reason=why)

    def apply_callback(self, params):
        """Use accepted gains from the next simulation step on."""
        gains = dict(zip(GAINS, self.loop.gains))
        gains.update({p.name: p.value for p in params if p.name in GAINS})
        self.loop.set_gains(gains['kp'], gains['ki'], gains['kd'])

    def timer_callback(self):
        """Simulate up to the wall clock, then publish the RMS tracking error."""
        now = time.monotonic()
        if self.start is None:
            self.start = now
        behind = now - self.start - self.loop.time
        if behind > MAX_LAG:                        # starved of CPU: slip, do not race
            self.start += behind - MAX_LAG
        while self.loop.time + self.step <= now - self.start:
            self.loop.advance()
        if self.loop.ready:
            self.pub.publish(Float64(data=self.loop.rms()))


def main(args=None):
    """Run the node until SIGINT / SIGTERM."""
    rclpy.init(args=args)
    node = MassSpringPIDNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()

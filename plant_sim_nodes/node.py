"""
Plant nodes: ``static_map_plant``, ``dynamic_plant``, ``abs_wheel_plant``.

One node class serves every plant model (the models share the
:class:`~plant_sim_nodes.plant.Plant` interface).  Subscribes ``theta``; publishes ``y``
(measured, with noise), ``plant_state`` (``y_true`` and the model's state fields), in
lockstep ``/clock`` (the simulation time) and, once and latched, ``plant_info`` (JSON:
optimum and model constants).

Lockstep: the plant is the clock of the run.  When theta_k arrives it publishes /clock =
t_k, y_k and plant_state_k, then advances its state to t_{k+1}.  The last step (duration
reached, or the ABS wheel stopped) carries ``header.frame_id = 'final'``.  A theta with
non-finite values or the wrong length is counted and dropped and the previous theta is
applied for that step.  Restart: a plant started mid-run adopts the step of the first theta
it receives; with the transient-local history of ``theta`` that is the oldest step kept
(step 0 in runs shorter than :data:`~rlses_ros.qos.LOCKSTEP_DEPTH` steps), so it replays
the run so far with the same noise stream and continues exactly where the old plant was
(the repeated y are dropped by the estimator as old).

Real-time: a timer at ``rate`` steps the model with the newest theta, from the first theta
received on (the run's ``duration`` counts from then); the thetas that came are taken at the
tick (the process wakes once per step, not once more per theta).  At each tick the model first
advances over the time since the previous tick (from the stamps, with the theta it held),
then y is measured with the newest theta and stamped with the clock.  A tick less than half
a period after the previous step (a late tick just before an on-time one) is skipped, so the
plant samples once per period.  The plant's steps are the run's time line: records count
from its first step.

A foreign theta (not tagged by the run, :mod:`rlses_ros.nodes.seal`) is dropped; the stall
detector reports a theta that does not come (:mod:`rlses_ros.nodes.stall`).
"""

import json

import numpy as np
from rlses_ros.core.errors import DimensionError
from rlses_ros.core.timebase import FINAL_FRAME, ns_to_time, step_ns
from rlses_ros.nodes.base import ESNode
from rlses_ros.nodes.main import run_node
from rlses_ros.nodes.messages import (decode_joint_state, encode_clock, JointStatePublisher,
                                      MalformedMessage, read_vector)
from rlses_ros.nodes.qos import latched_qos
from rlses_ros.nodes.stall import StallWatchdog
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

__all__ = ['PlantNode', 'static_map_main', 'dynamic_main', 'abs_wheel_main']


class PlantNode(ESNode):
    """A simulated plant behind the ES topics."""

    default_name = 'plant'

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.model = self.build_core()
        self.n = self.model.dimension
        if len(self.p['theta0']) != self.n:
            raise DimensionError(f'{self.get_name()}.theta0: has {len(self.p["theta0"])} '
                                 f'entries: must have {self.n} (the dimension of the map)')
        self.fields = ('y_true',) + tuple(self.model.state_fields)
        self.clock_pub = self.create_publisher(Clock, '/clock', self.qos)   # (lockstep only)
        self.y_pub = JointStatePublisher(self, 'y', ('y',), self.qos)
        self.state_pub = JointStatePublisher(self, 'plant_state', self.fields, self.qos)
        self.info_pub = self.create_publisher(String, 'plant_info', latched_qos())
        if self.mode == 'lockstep':
            self.sub = self.create_subscription(JointState, 'theta',
                                                self.gate.wrap(self.theta_callback),
                                                self.reader_qos, raw=True)
        else:                     # taken at the tick (the process wakes once per step)
            self.sub = self.polled_subscription('theta', self.reader_qos)
            self.theta_input = self.gate.wrap(self.theta_callback)
        self.gate.bind()          # the first theta waits until y, plant_state... are matched
        self.publish_info()
        self.theta = np.array(self.p['theta0'], dtype=float)   # applied when input is bad
        self.step = None          # next step to process (set by the first theta)
        self.finished = False
        self.started = False      # real-time: stepping starts with the first theta
        self.emitted_ns = None    # stamp of the last step published
        self.watchdog = StallWatchdog(self)
        if self.mode == 'lockstep':
            self.dt = self.p['sample_time']
            self.dt_ns = step_ns(self.dt)
            self.steps = int(round(self.p['duration'] / self.dt)) if self.p['duration'] else 0
        else:
            self.dt = 1.0 / self.p['rate']
            self.t0 = None
            self.applied = self.theta           # real time: theta held since the last step
            self.timer = self.create_timer(self.dt, self.timer_callback)

    def core_params(self, p=None):
        """Return the plant's parameters (its sample time is its own: no real-time T)."""
        return dict(self.p if p is None else p)

    def apply_parameters(self, changed):
        """Swap the model parameters keeping its state and its noise stream."""
        state = self.model.state()
        self.model = self.build_core()
        self.model.set_state(state)
        self.publish_info()

    def publish_info(self):
        """Publish the plant description (optimum, constants) on ``plant_info``."""
        info = self.model.info()
        info['executable'] = self.kind
        info['sample_time'] = self.p['sample_time'] if self.mode == 'lockstep' else 1.0 / \
            self.p['rate']
        self.info_pub.publish(String(data=json.dumps(info)))

    def emit(self, ns, theta, final, t=None):
        """
        Measure at stamp ``ns`` (time ``t``: default the stamp's) and publish the step.

        Publishes y, plant_state and /clock.

        y first: it is the one the loop waits for (the estimator can work on it while this
        node publishes the others).
        """
        y, truth = self.model.measure(ns_to_time(ns) if t is None else t, theta)
        final = final or self.model.done
        frame = FINAL_FRAME if final else ''
        self.y_pub.publish(ns, (y,), frame)
        self.state_pub.publish(ns, [truth[f] for f in self.fields], frame)
        if self.mode == 'lockstep':                     # simulation time; real time: the wall
            self.clock_pub.publish(encode_clock(ns))    # clock is everyone's time already
        self.counters['steps'] += 1
        self.emitted_ns = ns
        self.watchdog.step()
        if final:
            self.watchdog.finish()
        return final

    def theta_callback(self, data):
        """Lockstep: step the model with theta_k; real-time: keep the newest theta."""
        self.counters['received/theta'] += 1
        try:
            msg = decode_joint_state(data)
        except MalformedMessage:
            self.drop('theta', 'malformed')
            return
        ns = msg.stamp
        if self.accept_message('theta', msg) is None:
            return
        values, reason = read_vector(msg, self.n)
        if reason:
            self.drop('theta', reason)
        if self.mode == 'realtime':
            if not reason:
                self.theta = values
                self.started = True
            return
        if self.step is None:
            if reason:
                return                            # a bad theta cannot set the step
            self.step = ns // self.dt_ns          # first theta (or restart): adopt its step
        if self.finished or ns < self.step * self.dt_ns:
            self.drop('theta', 'old_or_repeated')
            return
        if ns > self.step * self.dt_ns:
            self.drop('theta', 'unexpected_step')
            return
        if not reason:
            self.theta = values
        final = self.emit(ns, self.theta, self.steps and self.step == self.steps - 1)
        if final:
            self.finished = self.completed = True
            self.get_logger().info(f'run complete after {self.step + 1} steps')
            self.diagnostics_callback()                   # final counters right away
            return
        self.model.advance(ns_to_time(ns), self.theta, self.dt)
        self.step += 1

    def waiting_for(self):
        """Return what the plant waits for when the loop stalls."""
        if self.mode == 'realtime':
            return 'its timer'
        return f'theta of t = {ns_to_time(self.step * self.dt_ns):g} s'

    def timer_callback(self):
        """Real-time step at ``rate`` with the newest theta (once a theta has arrived)."""
        for data in self.take_all(self.sub):
            self.theta_input(data)
        if self.finished or not self.started:
            return
        ns = self.get_clock().now().nanoseconds
        if self.emitted_ns is not None and ns - self.emitted_ns < self.dt * 0.5e9:
            return                              # a late tick just before an on-time one
        self.count_tick()
        if self.t0 is None:
            self.t0 = ns
        else:                                   # from the previous step to this one
            self.model.advance(ns_to_time(self.emitted_ns - self.t0), self.applied,
                               ns_to_time(ns - self.emitted_ns))
        elapsed = ns_to_time(ns - self.t0)
        final = bool(self.p['duration']) and elapsed >= self.p['duration']
        self.applied = self.theta
        if self.emit(ns, self.theta, final, elapsed):
            self.finished = True
            self.get_logger().info(f"run complete after {self.counters['steps']} steps")
            self.diagnostics_callback()

    def diagnostics_stamp_ns(self):
        """Lockstep: the time of the last step published (the node's clock before it)."""
        if self.mode == 'lockstep' and self.emitted_ns is not None:
            return self.emitted_ns
        return super().diagnostics_stamp_ns()

    def diagnostic_values(self):
        """Step counter and the model state."""
        return {'step': self.step, 'done': self.model.done,
                'finished': str(self.finished).lower()}


class StaticMapPlantNode(PlantNode):
    """``static_map_plant``."""

    kind = 'static_map_plant'


class DynamicPlantNode(PlantNode):
    """``dynamic_plant``."""

    kind = 'dynamic_plant'


class ABSWheelPlantNode(PlantNode):
    """``abs_wheel_plant``."""

    kind = 'abs_wheel_plant'


def static_map_main(args=None):
    """Entry point of ``static_map_plant``."""
    raise SystemExit(run_node(StaticMapPlantNode, args))


def dynamic_main(args=None):
    """Entry point of ``dynamic_plant``."""
    raise SystemExit(run_node(DynamicPlantNode, args))


def abs_wheel_main(args=None):
    """Entry point of ``abs_wheel_plant``."""
    raise SystemExit(run_node(ABSWheelPlantNode, args))

"""
Your own system on real processes.

The adapters against running nodes, and ``rlses run`` tuning the example's gain
(``examples/mass_spring_pid.py``) in real time.

Each test has its own ROS domain (conftest.py).  Waits poll a condition with a deadline;
real time is asserted only through values (the gain where the run ended, the values the
target holds), never through how long something took.
"""

import json
import math
from pathlib import Path
import signal
import sys

from conftest import node_argv, TIMEOUT
from geometry_msgs.msg import TwistStamped
import pytest
from rlses_ros.records.reader import read_run
from rlses_ros.tools.procs import find_executable
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from test_own_system import example_module

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parent.parent
SCENARIO = str(REPO / 'config' / 'tune_parameters.yaml')
EXAMPLE = str(REPO / 'examples' / 'mass_spring_pid.py')
mass_spring = example_module('mass_spring')

KD_STAR, RMS_STAR = mass_spring.optimum(**{k: v for k, v in mass_spring.DEFAULTS.items()
                                           if k != 'kd'})
#: a node with an integer and a double parameter, the second bounded by its own validation
INT_TARGET = """
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
rclpy.init()
node = rclpy.create_node('int_target')
node.declare_parameter('count', 4)
node.declare_parameter('x', 0.5)
node.add_on_set_parameters_callback(lambda ps: SetParametersResult(
    successful=all(p.name != 'x' or p.value <= 1.0 for p in ps), reason='x: must be <= 1'))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def example(nodes, kd=3.0):
    """Start the example node with gain ``kd``; return the process."""
    return nodes.start('mass_spring_pid', [sys.executable, EXAMPLE, '--ros-args', '-p',
                                           f'kd:={kd!r}'])


def adapter_argv(executable, node, params):
    """Return the command of an adapter with ``-p`` parameters (YAML values)."""
    return node_argv(executable, node, params={'diagnostics_period': 0.2, **params})


def kd_of(probe):
    """Return the example's current kd (through its parameter service)."""
    return probe.get_parameters('mass_spring_pid', 'kd')[0]


def wait_until_matched(probe, pub, topic):
    """Wait until y_from_topic reads ``pub`` and its ``y`` publisher has matched the probe."""
    probe.wait_for(lambda: pub.get_subscription_count() and (lambda d: d.get('topic') == topic
                   and 'start_gate' not in d)(probe.diagnostics_of('y_from_topic')),
                   'y_from_topic matched both ways')


# -- y_from_topic ---------------------------------------------------------------------------
def test_y_from_a_field_with_header_stamps_drops_non_finite_values(nodes, probe):
    pub = probe.node.create_publisher(TwistStamped, '/cmd', 10)
    y = probe.listen('y', mode='realtime')
    proc = nodes.start('y_from_topic', adapter_argv('y_from_topic', 'y_from_topic', {
        'topic': '/cmd', 'type': 'geometry_msgs/msg/TwistStamped', 'field': 'twist.linear.x',
        'sign': -1, 'scale': 2.0, 'start_gate': "['y:1']", 'start_with_theta': 'false'}))
    probe.processes = [proc]
    wait_until_matched(probe, pub, '/cmd')
    sent = [(1, 0.5), (2, math.nan), (3, 0.25), (3, 9.0), (4, math.inf), (5, -1.5)]
    for sec, value in sent:
        msg = TwistStamped()
        msg.header.stamp.sec = 1000 + sec
        msg.twist.linear.x = value
        pub.publish(msg)
    probe.wait_for(lambda: y.count() >= 3, 'three y')
    assert [ns for ns, _, _ in y.messages] == [s * 10 ** 9 for s in (1001, 1003, 1005)]
    assert [v for _, v, _ in y.messages] == [[-1.0], [-0.5], [3.0]]   # -2 * x, header stamps
    diag = probe.wait_diag('y_from_topic', lambda d: d.get('received') == '6', 'six received')
    assert diag['dropped//cmd/non_finite'] == '2'
    assert diag['dropped//cmd/old_or_repeated'] == '1'               # stamp 1003 again
    assert 'stamped_on_receipt' not in diag


def test_y_from_a_float64_is_stamped_on_receipt(nodes, probe):
    pub = probe.node.create_publisher(Float64, '/cost', 10)
    y = probe.listen('y', mode='realtime')
    proc = nodes.start('y_from_topic', adapter_argv('y_from_topic', 'y_from_topic', {
        'topic': '/cost', 'start_gate': "['y:1']", 'start_with_theta': 'false'}))
    probe.processes = [proc]
    wait_until_matched(probe, pub, '/cost')
    before = probe.node.get_clock().now().nanoseconds
    for value in (1.0, 2.0, 3.0):
        pub.publish(Float64(data=value))
    probe.wait_for(lambda: y.count() >= 3, 'three y')
    after = probe.node.get_clock().now().nanoseconds
    stamps = [ns for ns, _, _ in y.messages]
    assert [v for _, v, _ in y.messages] == [[1.0], [2.0], [3.0]]
    assert before <= stamps[0] < stamps[1] < stamps[2] <= after      # times of receipt


def test_y_starts_with_the_first_theta_like_a_plant(nodes, probe):
    pub = probe.node.create_publisher(Float64, '/cost', 10)
    theta = probe.publisher('theta', mode='realtime')
    y = probe.listen('y', mode='realtime')
    proc = nodes.start('y_from_topic', adapter_argv('y_from_topic', 'y_from_topic', {
        'topic': '/cost', 'start_gate': "['y:1']"}))
    probe.processes = [proc]
    wait_until_matched(probe, pub, '/cost')
    pub.publish(Float64(data=1.0))
    probe.wait_diag('y_from_topic', lambda d: d.get('before_start') == '1', 'one held back')
    probe.wait_for(lambda: theta.get_subscription_count(), 'theta matched')
    theta.publish(JointState(name=['theta_0'], position=[0.0]))
    probe.wait_for(lambda: (pub.publish(Float64(data=2.0)), y.count())[1], 'y after theta')
    assert {v[0] for _, v, _ in y.messages} == {2.0}                 # never the 1.0


def test_y_from_topic_refuses_a_field_that_is_not_a_number(spawn_piped):
    proc = spawn_piped('y_from_topic', adapter_argv('y_from_topic', 'y_from_topic', {
        'topic': '/cmd', 'type': 'geometry_msgs/msg/TwistStamped', 'field': 'twist.linear'}))
    out, err = proc.communicate(timeout=TIMEOUT)
    lines = [line for line in err.decode().splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1, (out, err)
    assert lines[0].startswith("[y_from_topic] error: y_from_topic.field: 'twist.linear'")
    assert 'must be a number field' in lines[0]


# -- theta_to_params ------------------------------------------------------------------------
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_rejected_sets_are_held_reported_and_the_originals_restored(sig, nodes, probe):
    """The example rejects kd < 0: counted, reported, kd held; the signal restores kd = 3."""
    example(nodes, kd=3.0)
    theta = probe.publisher('theta', mode='realtime')
    applied = probe.listen('theta_applied', mode='realtime')
    proc = nodes.start('theta_to_params', adapter_argv('theta_to_params', 'theta_to_params', {
        'target_node': '/mass_spring_pid', 'parameter_names': '[kd]', 'theta0': '[3.0]',
        'rate': 20.0, 'start_gate': "['theta_applied:1']"}))    # the probe gets the original
    probe.processes = [proc]
    probe.wait_diag('theta_to_params', lambda d: d.get('target_ready') == 'true', 'ready')
    probe.wait_for(lambda: theta.get_subscription_count(), 'theta matched')
    probe.wait_for(lambda: applied.last() == [3.0], 'the original, read and published')
    theta.publish(JointState(name=['theta_0'], position=[7.5]))
    probe.wait_for(lambda: kd_of(probe) == 7.5, 'kd = 7.5')
    theta.publish(JointState(name=['theta_0'], position=[-2.0]))      # the target refuses
    diag = probe.wait_diag('theta_to_params', lambda d: d.get('rejected') == '1', 'rejected')
    assert 'kd: -2.0 must be finite and >= 0' in diag['last_rejection']
    assert diag['applied'] == '[7.5]' and diag['original'] == '[3.0]'
    assert kd_of(probe) == 7.5                                        # held
    theta.publish(JointState(name=['theta_0'], position=[math.nan]))  # never sent
    probe.wait_diag('theta_to_params', lambda d: d.get('dropped/theta/non_finite') == '1',
                    'NaN dropped')
    assert kd_of(probe) == 7.5
    proc.send_signal(sig)
    assert proc.wait(timeout=TIMEOUT) == 0
    probe.processes = []
    assert kd_of(probe) == 3.0                                        # restored
    assert applied.last() == [3.0]


def test_integer_parameters_get_the_nearest_integer(nodes, probe):
    nodes.start('int_target', [sys.executable, '-c', INT_TARGET])
    theta = probe.publisher('theta', mode='realtime')
    proc = nodes.start('theta_to_params', adapter_argv('theta_to_params', 'theta_to_params', {
        'target_node': 'int_target', 'parameter_names': '[count, x]', 'theta0': '[0.0, 0.0]',
        'value_max': '[10.0, 2.0]', 'restore_on_exit': 'false'}))
    probe.processes = [proc]
    probe.wait_diag('theta_to_params', lambda d: d.get('target_ready') == 'true', 'ready')
    probe.wait_for(lambda: theta.get_subscription_count(), 'theta matched')
    theta.publish(JointState(name=['theta_0', 'theta_1'], position=[2.6, 0.25]))
    probe.wait_for(lambda: probe.get_parameters('int_target', 'count', 'x') == [3, 0.25],
                   'count = 3 (an integer), x = 0.25')
    theta.publish(JointState(name=['theta_0', 'theta_1'], position=[40.0, 0.3]))
    probe.wait_for(lambda: probe.get_parameters('int_target', 'count', 'x') == [10, 0.3],
                   'count clipped to value_max 10')
    theta.publish(JointState(name=['theta_0', 'theta_1'], position=[5.0, 1.5]))  # x refused
    probe.wait_diag('theta_to_params', lambda d: d.get('rejected') == '1', 'rejected')
    assert probe.get_parameters('int_target', 'count', 'x') == [10, 0.3]  # atomic: both held
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=TIMEOUT) == 0
    probe.processes = []
    assert probe.get_parameters('int_target', 'count', 'x') == [10, 0.3]  # no theta_hat: as is


def test_a_parameter_the_target_lacks_is_one_line_at_start(nodes, spawn_piped, probe):
    example(nodes)
    probe.wait_for(lambda: probe.get_parameters('mass_spring_pid', 'kd') == [3.0], 'example')
    proc = spawn_piped('theta_to_params', adapter_argv('theta_to_params', 'theta_to_params', {
        'target_node': '/mass_spring_pid', 'parameter_names': '[kdd]', 'theta0': '[3.0]'}))
    out, err = proc.communicate(timeout=TIMEOUT)
    lines = [line for line in err.decode().splitlines() if 'error' in line]
    assert proc.returncode == 2 and len(lines) == 1, (out, err)
    assert "theta_to_params.parameter_names: ['kdd'] are not parameters of /mass_spring_pid"\
        in lines[0] and "'kd'" in lines[0]


# -- rlses run against the example ----------------------------------------------------------
def rlses_run(spawn_piped, ros_env, tmp_path, *args):
    """Start ``rlses run config/tune_parameters.yaml`` in this test's domain."""
    return spawn_piped('rlses', find_executable('rlses') + [
        'run', SCENARIO, '-o', str(tmp_path / 'tune.mcap'), '--json', '--quiet',
        '--domain-id', ros_env['ROS_DOMAIN_ID'], *args])


#: the run is stopped once theta_hat has stayed this close to kd* for SETTLED s of its stamps
BAND, SETTLED = 1.0, 10.0


def settled_near_optimum(stream):
    """Return True once theta_hat has stayed within BAND of kd* for SETTLED s (stamps)."""
    messages = sorted((ns, values[0]) for ns, values in stream.by_stamp.copy().items())
    if not messages or messages[-1][0] - messages[0][0] < SETTLED * 1e9:
        return False
    recent = [kd for ns, kd in messages if ns >= messages[-1][0] - SETTLED * 1e9]
    return all(abs(kd - KD_STAR) < BAND for kd in recent)


@pytest.mark.slow
def test_rlses_run_tunes_the_examples_gain_to_its_optimum(nodes, probe, spawn_piped,
                                                          ros_env, tmp_path):
    """
    From kd = 3 the run settles near kd* = 9.63 (the wrong way ends at the bound 0.5).

    The run has no duration: it is stopped (SIGINT) once theta_hat has stayed within BAND
    of kd* for SETTLED s of its own stamps, so that a loaded machine (fewer steps per second
    of wall time) makes the test slower, never wrong.  A run that does not get there fails
    on the wait's bound (300 s, seven times what an idle machine needs).
    """
    example(nodes, kd=3.0)
    probe.wait_for(lambda: probe.get_parameters('mass_spring_pid', 'kd') == [3.0], 'example')
    theta_hat = probe.listen('/tuning/theta_hat', mode='realtime')
    proc = rlses_run(spawn_piped, ros_env, tmp_path, '--duration', '0', '--namespace', '/tuning')
    probe.wait_for(lambda: settled_near_optimum(theta_hat),
                   f'theta_hat within {BAND} of kd* = {KD_STAR:.2f} for {SETTLED} s',
                   timeout=300.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 128 + signal.SIGINT, err.decode()[-3000:]
    summary = json.loads(out)
    assert set(summary['exit_codes'].values()) == {0}, summary['exit_codes']
    metrics = summary['metrics']
    assert metrics['theta_hat_initial'] == [3.0]
    final = metrics['theta_hat_final'][0]
    assert abs(final - KD_STAR) < BAND, metrics                     # 9.63; from 3
    assert metrics['y_improvement'] > 0, metrics                    # the RMS error fell
    assert -metrics['y_final'] < 1.01 * RMS_STAR, metrics           # to 1 % of the best
    assert kd_of(probe) == 3.0                                      # restored at the end
    record = read_run(str(tmp_path / 'tune.mcap'))
    assert record.count('/tracking_error') > SETTLED * 50 and record.count('y') > SETTLED * 50
    assert record.count('theta_applied') > SETTLED * 50             # 50 Hz, at least SETTLED s


@pytest.mark.slow
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_stopping_rlses_run_restores_the_target(sig, nodes, probe, spawn_piped, ros_env,
                                                tmp_path):
    example(nodes, kd=3.0)
    probe.wait_for(lambda: probe.get_parameters('mass_spring_pid', 'kd') == [3.0], 'example')
    applied = probe.listen('/tuning/theta_applied', mode='realtime')     # the run's namespace
    proc = rlses_run(spawn_piped, ros_env, tmp_path, '--duration', '0', '--namespace', '/tuning')
    probe.wait_for(lambda: applied.count() > 20 and kd_of(probe) != 3.0, 'kd being tuned')
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert kd_of(probe) == 3.0, err.decode()[-3000:]

"""mcap_recorder and mcap_player as real processes, fed and checked from this process."""

import json
import math
import os
from pathlib import Path
import signal
import sys
import time
from types import SimpleNamespace
import zlib

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rlses_ros.analysis.export import export_main
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.qos import es_qos, latched_qos
from rlses_ros.records.reader import read_run
from rlses_ros.records.writer import RunWriter
from rlses_ros.tools.procs import find_executable, NodeGroup, ros_env, spawn, stop_all
from rlses_ros.tools.replay import replay_main
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parent.parent
STEPS = 30
STEP_NS = 10_000_000
TIMEOUT = 60.0          # bound of every wait; a healthy run needs a few seconds
PLANT_INFO = json.dumps({'kind': 'QuadraticMap', 'theta_star': [0.5, -0.5], 'y_star': 1.0})


def stamp(ns):
    """Return a builtin_interfaces/Time of ns nanoseconds."""
    sec, nanosec = divmod(ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def sample(topic, k):
    """Return the JointState published on a topic at step k."""
    if topic == 'y':
        msg = JointState(name=['y'], position=[0.25 * k - 1.0])
    else:
        msg = JointState(name=['theta_0', 'theta_1'], position=[0.01 * k, -0.02 * k])
    msg.header.stamp = stamp(k * STEP_NS)
    return msg


def values(msg):
    """Return (stamp ns, names, positions) of a JointState."""
    return (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, list(msg.name),
            list(msg.position))


def expected(topic):
    """Return the values of every sample of a topic."""
    return [values(sample(topic, k)) for k in range(STEPS)]


def domain_for(nodeid):
    """Return a ROS_DOMAIN_ID for one test (distinct per test and per pytest process)."""
    return 20 + (zlib.crc32(nodeid.encode()) + os.getpid()) % 80


@pytest.fixture
def ros(tmp_path, monkeypatch, request):
    """
    Give a test its own domain and namespace, an rclpy node here and a NodeGroup.

    The namespace (``ros.ns``; pass ``ros.remaps`` to every started node) keeps the test
    apart from other ROS processes on this machine that happen to use the same domain.
    """
    log_dir = tmp_path / 'log'
    ns = f'/t{os.getpid()}_{zlib.crc32(request.node.nodeid.encode())}'
    env = ros_env(domain_id=domain_for(request.node.nodeid), log_dir=str(log_dir))
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(REPO), env.get('PYTHONPATH')]))
    for key in ('ROS_DOMAIN_ID', 'ROS_LOG_DIR', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'PYTHONPATH'):
        monkeypatch.setenv(key, env[key])
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('tester', namespace=ns, context=context)
    node.declare_parameter('gain', 0.25)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    group = NodeGroup(env, log_dir=str(log_dir))
    try:
        yield SimpleNamespace(node=node, executor=executor, group=group, tmp=tmp_path,
                              log_dir=log_dir, ns=ns,
                              remaps=['-r', f'__ns:={ns}', '-r', f'/clock:={ns}/clock'])
    finally:
        group.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def logs(ros):
    """Return the process logs of a test, for failure messages."""
    return '\n'.join(f'--- {p.name}\n{p.read_text(errors="replace")[-3000:]}'
                     for p in sorted(ros.log_dir.glob('*.log')))


def spin_until(ros, condition, what, alive=()):
    """Spin this process's node until condition() holds; fail after TIMEOUT or on an exit."""
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out waiting for {what}\n{logs(ros)}')
        for process in alive:
            if process.poll() is not None:
                pytest.fail(f'{process.name} exited ({process.returncode}) before {what}\n'
                            f'{logs(ros)}')
        ros.executor.spin_once(timeout_sec=0.05)


class Feed:
    """Publishers of y, theta and plant_info in the test process."""

    def __init__(self, node):
        self.pubs = {t: node.create_publisher(JointState, t, es_qos('lockstep'))
                     for t in ('y', 'theta')}
        self.info = node.create_publisher(String, 'plant_info', latched_qos())

    def publish_all(self):
        """Publish plant_info and STEPS samples of y and theta."""
        self.info.publish(String(data=PLANT_INFO))
        for k in range(STEPS):
            for topic, pub in self.pubs.items():
                pub.publish(sample(topic, k))


class RecorderStatus:
    """The latest status on /diagnostics of the recorder writing one output file."""

    def __init__(self, node, output):
        self.values = {}
        self.output = str(output)
        node.create_subscription(DiagnosticArray, '/diagnostics', self.callback, 100)

    def callback(self, msg):
        """Keep the key/values of the recorder's status."""
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == 'recorder' and values.get('output') == self.output:
                self.values = values

    def counted(self, steps, metadata=False):
        """Return True once y and theta have `steps` messages (and the metadata is in)."""
        done = all(self.values.get(f'count/{t}') == str(steps) for t in ('y', 'theta'))
        return done and (not metadata or self.values.get('metadata') == 'written')


def start_recorder(ros, output, **parameters):
    """Start mcap_recorder writing output; return its process."""
    scenario = ros.tmp / 'scenario.yaml'
    scenario.write_text('/**:\n  ros__parameters:\n    seed: 7\n')
    args = {'output': str(output), 'seed': '7', 'node_names': '[tester]',
            'scenario_file': str(scenario), 'param_timeout': '30.0'}
    args.update(parameters)
    argv = find_executable('mcap_recorder') + ['--ros-args'] + ros.remaps
    for name, value in args.items():
        argv += ['-p', f'{name}:={value}']
    return ros.group.start('recorder', argv)


def record_steps(ros, output, **parameters):
    """Start a recorder, feed it STEPS steps and wait until it counted them all."""
    status = RecorderStatus(ros.node, output)
    feed = Feed(ros.node)
    recorder = start_recorder(ros, output, **parameters)
    feed.publish_all()
    spin_until(ros, lambda: status.counted(STEPS, metadata=True), 'the recorder counts',
               alive=[recorder])
    return recorder, status


def assert_recorded(run):
    """Check that a record holds exactly the fed y and theta samples."""
    for topic in ('y', 'theta'):
        name = run.find_topic(topic)
        assert [values(m) for m in run.messages[name]] == expected(topic)
        assert run.log_times[name].tolist() == [k * STEP_NS for k in range(STEPS)]


# -- recorder -------------------------------------------------------------------------------
def test_recorder_records_every_message_with_its_stamp(ros):
    output = ros.tmp / 'rec.mcap'
    # 'extra' is no known topic: its type comes from the graph once it has a publisher
    extra = ros.node.create_publisher(String, 'extra', es_qos('lockstep'))
    extra.publish(String(data='from the graph'))
    topics = '["y", "theta", "plant_info", "/clock", "/diagnostics", "extra"]'
    recorder, status = record_steps(ros, output, topics=topics)
    spin_until(ros, lambda: status.values.get('count/extra') == '1', 'the extra topic',
               alive=[recorder])
    codes = ros.group.stop([recorder])
    assert codes['recorder'] == 0, logs(ros)
    run = read_run(str(output))
    assert not run.truncated, run.message
    assert_recorded(run)
    assert run.find_topic('y') == f'{ros.ns}/y'       # recorded under the resolved name
    assert run.types[f'{ros.ns}/y'] == 'sensor_msgs/msg/JointState'
    assert 'durability: 1' in run.qos[f'{ros.ns}/y']  # offered by the transient-local feed
    assert [m.data for m in run.messages[f'{ros.ns}/plant_info']] == [PLANT_INFO]
    info = run.run_info
    assert info['seed'] == '7' and info['mode'] == 'lockstep'
    assert info['scenario'] == (ros.tmp / 'scenario.yaml').read_text()
    assert info['parameters']['tester']['gain'] == 0.25
    assert info['parameters']['recorder']['output'] == str(output)
    assert info['plant_info'] == json.loads(PLANT_INFO)
    assert run.types[f'{ros.ns}/extra'] == 'std_msgs/msg/String'
    assert [m.data for m in run.messages[f'{ros.ns}/extra']] == ['from the graph']
    with AnyReader([output]) as reader:
        counts = {}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    assert counts[f'{ros.ns}/y'] == counts[f'{ros.ns}/theta'] == STEPS


def test_recorder_ends_by_itself_after_the_final_step_while_diagnostics_go_on(ros):
    """exit_when_done: /diagnostics (its own, a node that outlives the run) is not run data."""
    output = ros.tmp / 'done.mcap'
    feed = ros.node.create_publisher(JointState, 'y', es_qos('lockstep'))
    for k in range(STEPS):                       # transient local: the recorder gets them all
        msg = sample('y', k)
        msg.header.frame_id = FINAL_FRAME if k == STEPS - 1 else ''
        feed.publish(msg)
    neighbour = ros.node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    ros.node.create_timer(0.1, lambda: neighbour.publish(      # 10 Hz, never quiet for 0.5 s
        DiagnosticArray(status=[DiagnosticStatus(name='neighbour')])))
    recorder = start_recorder(ros, output, topics='["y", "/diagnostics"]',
                              exit_when_done='true')
    spin_until(ros, lambda: recorder.poll() is not None, 'the recorder ends by itself')
    assert recorder.returncode == 0, logs(ros)
    run = read_run(str(output))
    assert not run.truncated, run.message
    assert run.count('y') == STEPS
    assert run.count('/diagnostics') > 0                         # still recorded


def test_sigkilled_recorder_leaves_a_readable_file(ros):
    output = ros.tmp / 'killed.mcap'
    recorder, _ = record_steps(ros, output)
    deadline = time.monotonic() + TIMEOUT
    while read_run(str(output), decode=False).count('theta') < STEPS:  # flushed by a timer
        assert time.monotonic() < deadline, logs(ros)
        time.sleep(0.05)
    os.killpg(recorder.pid, signal.SIGKILL)
    assert ros.group.stop([recorder])['recorder'] == -signal.SIGKILL
    run = read_run(str(output))
    assert run.truncated
    assert_recorded(run)
    csv_path = ros.tmp / 'killed.csv'
    assert export_main([str(output), '-o', str(csv_path)]) == 0
    assert len(csv_path.read_text().splitlines()) == 1 + STEPS


# -- player ---------------------------------------------------------------------------------
def write_input(path):
    """Write a run to replay: y, theta, plant_info, /clock and /diagnostics."""
    with RunWriter(str(path)) as writer:
        writer.write_message('/plant_info', String(data=PLANT_INFO), log_time=0)
        for k in range(STEPS):
            writer.write_message('/clock', Clock(clock=stamp(k * STEP_NS)))
            for topic in ('y', 'theta'):
                writer.write_message('/' + topic, sample(topic, k))
            writer.write_message('/diagnostics', DiagnosticArray())


class Sink:
    """Subscriptions of this process that collect what the player publishes."""

    def __init__(self, node, topics):
        self.got = {t: [] for t in topics}
        self.clock = []
        for topic in topics:
            node.create_subscription(JointState, topic, self.got[topic].append,
                                     es_qos('lockstep'))
        self.info = []
        node.create_subscription(String, 'plant_info', self.info.append, latched_qos())
        node.create_subscription(
            Clock, 'clock', self.clock.append,       # /clock remapped into the namespace
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))

    def complete(self):
        """Return True once every topic has STEPS messages, plant_info and the last clock."""
        last = self.clock[-1].clock if self.clock else None
        return (all(len(v) == STEPS for v in self.got.values()) and bool(self.info)
                and last == stamp((STEPS - 1) * STEP_NS))


def assert_replayed(sink, topics):
    """Check values, stamps and the /clock timeline of a replay."""
    for topic, source in topics.items():
        assert [values(m) for m in sink.got[topic]] == expected(source)
    assert [m.data for m in sink.info] == [PLANT_INFO]
    clock = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in sink.clock]
    assert clock == sorted(clock)
    assert set(clock) <= {k * STEP_NS for k in range(STEPS)}
    assert clock[-1] == (STEPS - 1) * STEP_NS


def test_player_reproduces_values_stamps_and_clock(ros):
    path = ros.tmp / 'input.mcap'
    write_input(path)
    sink = Sink(ros.node, ['y', 'theta_replayed'])
    argv = find_executable('mcap_player') + ['--ros-args'] + ros.remaps + [
        '-r', 'theta:=theta_replayed', '-p', f'input:={path}',
        '-p', 'rate:=1.0', '-p', 'wait_subscribers:=1']
    player = ros.group.start('player', argv)
    spin_until(ros, lambda: player.poll() is not None and (player.returncode or sink.complete()),
               'the replay')
    assert player.returncode == 0, logs(ros)
    assert_replayed(sink, {'y': 'y', 'theta_replayed': 'theta'})


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_player_mid_replay_with_exit_0(sig, ros):
    path = ros.tmp / 'input.mcap'
    write_input(path)
    sink = Sink(ros.node, ['y', 'theta'])
    argv = find_executable('mcap_player') + ['--ros-args'] + ros.remaps + [
        '-p', f'input:={path}', '-p', 'rate:=0.05', '-p', 'wait_subscribers:=1']
    player = ros.group.start('player', argv)            # 0.2 s of wall time per step
    spin_until(ros, lambda: len(sink.got['y']) >= 3, 'the replay under way', alive=[player])
    player.send_signal(sig)
    assert player.wait(timeout=2.0) == 0, logs(ros)
    assert 3 <= len(sink.got['y']) < STEPS / 2            # it stopped mid-replay


def test_replay_cli_runs_the_player(ros):
    path = ros.tmp / 'input.mcap'
    write_input(path)
    sink = Sink(ros.node, ['y', 'theta'])
    status = replay_main([str(path), '--rate', '0', '--wait-subscribers', '1',
                          '--log-dir', str(ros.log_dir),
                          '--remap', *ros.remaps[1::2]])
    assert status == 0, logs(ros)
    spin_until(ros, sink.complete, 'the replayed messages')
    assert_replayed(sink, {'y': 'y', 'theta': 'theta'})


def test_replay_through_an_estimator_records_its_gradient(ros):
    path, output = ros.tmp / 'closed_loop.mcap', ros.tmp / 'open_loop.mcap'
    with RunWriter(str(path)) as writer:
        writer.write_message('/plant_info', String(data=PLANT_INFO), log_time=0)
        for k in range(STEPS):
            t = k * STEP_NS / 1e9
            theta = 0.01 + 0.02 * math.sin(7.0 * t)
            y = 9.0 - 50.0 * (theta - 0.17) ** 2
            dither = JointState(name=['theta_0'], position=[math.sin(7.0 * t)], velocity=[t],
                                effort=[0.02])                 # the controller's sample
            dither.header.stamp = stamp(k * STEP_NS)
            writer.write_message('/dither', dither)
            for topic, names, value in (('/theta', ['theta_0'], theta), ('/y', ['y'], y)):
                msg = JointState(name=names, position=[value])
                msg.header.stamp = stamp(k * STEP_NS)
                writer.write_message(topic, msg)
    status = replay_main([str(path), '--rate', '0', '--estimator', 'rls', '--params-file',
                          str(REPO / 'config' / 'scalar_rls.yaml'), '-o', str(output),
                          '--log-dir', str(ros.log_dir), '--remap', *ros.remaps[1::2]])
    assert status == 0, logs(ros)
    run = read_run(str(output))
    assert not run.truncated
    gradient = run.find_topic('gradient')
    stamps = [k * STEP_NS for k in range(STEPS)]
    assert sorted(run.log_times[gradient].tolist()) == stamps
    assert all(math.isfinite(m.position[0]) for m in run.messages[gradient])
    assert run.count('y') == run.count('theta') == run.count('dither') == STEPS
    assert 'forgetting' in run.run_info['parameters']['estimator']


def test_replay_through_an_estimator_needs_the_dither(ros, capsys):
    path = ros.tmp / 'no_dither.mcap'
    with RunWriter(str(path)) as writer:
        msg = JointState(name=['y'], position=[1.0])
        writer.write_message('/y', msg)
    status = replay_main([str(path), '--estimator', 'rls', '--params-file',
                          str(REPO / 'config' / 'scalar_rls.yaml'), '-o',
                          str(ros.tmp / 'out.mcap'), '--log-dir', str(ros.log_dir)])
    assert status == 2                                  # a record that cannot be replayed
    assert 'has no dither topic' in capsys.readouterr().err


# -- process helpers ------------------------------------------------------------------------
STUBBORN = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
print('ready', flush=True)
while True:
    time.sleep(1)
"""


def test_stop_all_escalates_to_sigkill(tmp_path):
    stubborn = spawn('stubborn', [sys.executable, '-c', STUBBORN], ros_env())
    polite = spawn('polite', ['sleep', '600'], ros_env(), log_path=str(tmp_path / 'polite.log'))
    try:
        assert stubborn.stdout.readline() == b'ready\n'
    finally:
        codes = stop_all([stubborn, polite], timeout=0.5)
    assert codes == [-signal.SIGKILL, -signal.SIGINT]
    assert stop_all([stubborn, polite]) == codes        # stopping twice is harmless


def test_find_executable_falls_back_to_the_entry_point(monkeypatch):
    monkeypatch.setenv('PATH', '')
    monkeypatch.setattr(sys, 'executable', '/nonexistent/bin/python')
    argv = find_executable('rlses')                     # no console script beside or on PATH
    assert argv[:2] == ['/nonexistent/bin/python', '-c']
    assert 'from rlses_ros.tools.cli import main' in argv[2]
    with pytest.raises(FileNotFoundError, match='no_such_exe_rlses'):
        find_executable('no_such_exe_rlses')


def test_node_group_stops_what_it_started_on_an_exception(tmp_path):
    with pytest.raises(RuntimeError):
        with NodeGroup(ros_env(), log_dir=str(tmp_path)) as group:
            sleeper = group.start('sleeper', ['sleep', '600'])
            raise RuntimeError('a failing run')
    assert sleeper.poll() is not None
    assert group.exit_codes == {'sleeper': -signal.SIGINT}

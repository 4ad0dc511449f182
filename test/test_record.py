"""Tests of rlses_ros.records: rosbag2-style MCAP written, read back by three readers."""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
import pytest
from rclpy.serialization import deserialize_message
from rlses_ros.core.errors import RecordError, TypeNotFoundError
from rlses_ros.nodes.qos import es_qos, latched_qos, qos_to_yaml
from rlses_ros.records import cdr, msgdefs, writer
from rlses_ros.records.arrays import run_data
from rlses_ros.records.cdr import cdr_stamp_ns, serialize
from rlses_ros.records.msgdefs import message_definition
from rlses_ros.records.reader import read_run
from rlses_ros.records.writer import RunWriter
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

STEP_NS = 10_000_000
DELIMITER = '\n' + '=' * 80 + '\n'
REPO = Path(__file__).resolve().parent.parent


def stamp(ns):
    """Return a builtin_interfaces/Time of ns nanoseconds."""
    sec, nanosec = divmod(ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def joint_state(ns, names, values):
    """Return a JointState stamped ns."""
    msg = JointState(name=list(names), position=[float(v) for v in values])
    msg.header.stamp = stamp(ns)
    return msg


def diagnostics(ns, count):
    """Return a DiagnosticArray stamped ns with one status."""
    msg = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN, name='plant', message='ok',
        values=[KeyValue(key='count/y', value=str(count))])])
    msg.header.stamp = stamp(ns)
    return msg


def write_sample_run(path, steps=40, chunk_size=writer.DEFAULT_CHUNK_SIZE):
    """Write y, theta, plant_info, /clock and /diagnostics; return what was written."""
    written = {'/y': [], '/theta': [], '/plant_info': [], '/clock': [], '/diagnostics': []}
    info = json.dumps({'kind': 'QuadraticMap', 'theta_star': [1.0, -2.0], 'y_star': 3.0})
    with RunWriter(str(path), chunk_size=chunk_size) as writer:
        writer.add_channel('/y', 'sensor_msgs/msg/JointState', qos_to_yaml(es_qos()))
        writer.add_channel('/theta', 'sensor_msgs/msg/JointState', qos_to_yaml(es_qos()))
        writer.add_channel('/plant_info', 'std_msgs/msg/String', qos_to_yaml(latched_qos()))
        writer.write_message('/plant_info', String(data=info), log_time=0)
        written['/plant_info'].append((0, String(data=info)))
        for k in range(steps):
            ns = k * STEP_NS
            msgs = {'/clock': Clock(clock=stamp(ns)),
                    '/theta': joint_state(ns, ['theta_0', 'theta_1'], [0.1 * k, -0.2 * k]),
                    '/y': joint_state(ns, ['y'], [k * k * 0.5])}
            if k % 10 == 0:
                msgs['/diagnostics'] = diagnostics(ns, k)
            for topic, msg in msgs.items():
                writer.write_message(topic, msg)
                written[topic].append((ns, msg))
        writer.update_metadata(scenario='/**:\n  ros__parameters:\n    seed: 3\n', seed=3,
                               mode='lockstep', parameters={'plant': {'seed': 3}},
                               plant_info=info)
    return written


def as_values(msg):
    """Return comparable field values of the sample messages."""
    if hasattr(msg, 'position'):                      # JointState (rclpy or decoded)
        return (msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                list(msg.position))
    if hasattr(msg, 'clock'):
        return (msg.clock.sec, msg.clock.nanosec)
    if hasattr(msg, 'data'):
        return msg.data

    def level(value):                                  # rclpy: bytes; decoded: int
        return value[0] if isinstance(value, bytes) else int(value)
    return (msg.header.stamp.sec, [(level(s.level), s.name,
                                    [(kv.key, kv.value) for kv in s.values])
                                   for s in msg.status])


def rosbags_values(msg, topic):
    """Return the values of a rosbags-decoded message in the form of as_values."""
    if topic in ('/y', '/theta'):
        return (msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                [float(v) for v in msg.position])
    if topic == '/clock':
        return (msg.clock.sec, msg.clock.nanosec)
    if topic == '/plant_info':
        return msg.data
    return (msg.header.stamp.sec, [(int(s.level), s.name,
                                    [(kv.key, kv.value) for kv in s.values])
                                   for s in msg.status])


@pytest.fixture
def sample_run(tmp_path):
    """Return the path of a finished sample run and what was written into it."""
    path = tmp_path / 'run.mcap'
    return path, write_sample_run(path)


# -- schemas ----------------------------------------------------------------------------------
def test_schema_is_msg_text_then_dependencies_in_rosbag2_format():
    text = message_definition('sensor_msgs/msg/JointState')
    parts = text.split(DELIMITER)
    assert parts[0] == msgdefs.find_msg_text('sensor_msgs/JointState')
    assert [p.split('\n', 1)[0] for p in parts[1:]] == [
        'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert parts[1].split('\n', 1)[1] == msgdefs.find_msg_text('std_msgs/msg/Header')


def test_schema_dependencies_depth_first_sorted_and_once():
    text = message_definition('diagnostic_msgs/msg/DiagnosticArray')
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert headers == ['MSG: diagnostic_msgs/DiagnosticStatus', 'MSG: diagnostic_msgs/KeyValue',
                       'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert text.count('=' * 80) == 4


def field_lines(text):
    """Return the non-comment, non-empty lines of .msg text without trailing comments."""
    lines = (line.split('#', 1)[0].strip() for line in text.splitlines())
    return [line for line in lines if line]


@pytest.mark.parametrize('type_name', sorted(msgdefs._EMBEDDED_MSG))
def test_embedded_definitions_match_the_installed_msg_files(monkeypatch, type_name):
    installed = msgdefs.find_msg_text(type_name)
    monkeypatch.setattr(msgdefs, '_share_dirs', lambda package: [])
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    embedded = msgdefs.find_msg_text(type_name)
    assert embedded == msgdefs._EMBEDDED_MSG[type_name]
    assert field_lines(embedded) == field_lines(installed)


def test_msg_found_through_ament_prefix_path(monkeypatch, tmp_path):
    folder = tmp_path / 'share' / 'my_msgs' / 'msg'
    folder.mkdir(parents=True)
    (folder / 'Thing.msg').write_text('float64 x\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert msgdefs.find_msg_text('my_msgs/msg/Thing') == 'float64 x\n'
    with pytest.raises(TypeNotFoundError):
        msgdefs.find_msg_text('my_msgs/msg/Missing')


def test_serialize_has_the_exact_cdr_size():
    msg = joint_state(5, ['y'], [0.5])
    data = serialize(msg)
    assert len(data) == cdr.cdr_size(msg)
    assert as_values(deserialize_message(data, JointState)) == as_values(msg)
    assert cdr_stamp_ns(data) == 5


# -- round trip -------------------------------------------------------------------------------
def test_mcap_reader_sees_rosbag2_layout(sample_run):
    path, written = sample_run
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        got = {topic: [] for topic in written}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            cls = msgdefs.message_class(schema.name)
            got[channel.topic].append((message.log_time,
                                       as_values(deserialize_message(message.data, cls))))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert header.library.startswith('rlses_ros')
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    channels = {c.topic: c for c in summary.channels.values()}
    assert channels['/y'].metadata['offered_qos_profiles'] == qos_to_yaml(es_qos())
    assert channels['/plant_info'].metadata['offered_qos_profiles'] == qos_to_yaml(
        latched_qos())
    schemas = {summary.schemas[c.schema_id].name for c in channels.values()}
    assert schemas == {'sensor_msgs/msg/JointState', 'std_msgs/msg/String',
                       'rosgraph_msgs/msg/Clock', 'diagnostic_msgs/msg/DiagnosticArray'}
    for topic, items in written.items():
        assert got[topic] == [(ns, as_values(msg)) for ns, msg in items]
    run = metadata['rlses_run']
    assert run['seed'] == '3' and run['mode'] == 'lockstep'
    assert json.loads(run['parameters']) == {'plant': {'seed': 3}}
    assert json.loads(run['plant_info'])['theta_star'] == [1.0, -2.0]
    assert run['version'] == writer.package_version()
    assert run['scenario'].startswith('/**:')


def test_rosbags_reads_the_bare_mcap(sample_run):
    path, written = sample_run
    got = {topic: [] for topic in written}
    with AnyReader([Path(path)]) as reader:
        for connection, log_time, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            got[connection.topic].append((log_time, rosbags_values(msg, connection.topic)))
    for topic, items in written.items():
        assert sorted(got[topic]) == sorted((ns, as_values(msg)) for ns, msg in items)


def test_read_run_decodes_from_the_schemas_in_the_file(sample_run):
    path, written = sample_run
    run = read_run(str(path))
    assert not run.truncated
    assert 'complete' in run.message
    assert run.profile == 'ros2'
    for topic, items in written.items():
        assert [as_values(m) for m in run.messages[topic]] == [as_values(m) for _, m in items]
        assert run.log_times[topic].tolist() == [ns for ns, _ in items]
    assert run.types['/y'] == 'sensor_msgs/msg/JointState'
    assert run.run_info['parameters'] == {'plant': {'seed': 3}}
    assert run.find_topic('y') == '/y' and run.count('theta') == 40


def test_reading_a_record_needs_no_ros(sample_run):
    """report/export read a record in a process that never imports rclpy."""
    path, _ = sample_run
    script = ('import sys; from rlses_ros.records.arrays import run_data; '
              'from rlses_ros.records.reader import read_run; '
              f'data = run_data(read_run({str(path)!r})); '
              'assert "rclpy" not in sys.modules, "rclpy imported"; '
              'print(len(data), data.theta.shape[1])')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['40', '2']


def test_run_data_aligns_by_stamp_not_arrival(tmp_path):
    path = tmp_path / 'order.mcap'
    with RunWriter(str(path)) as writer:
        # theta of step k+1 arrives before y of step k; one theta_hat is missing
        for k in range(5):
            writer.write_message('/theta', joint_state((k + 1) * STEP_NS, ['theta_0'], [k + 1]))
            writer.write_message('/y', joint_state(k * STEP_NS, ['y'], [10 * k]))
            writer.write_message('/plant_state', joint_state(
                k * STEP_NS, ['y_true', 'u_0'], [10 * k + 0.5, k]))
            if k != 2:
                writer.write_message('/theta_hat', joint_state(k * STEP_NS, ['theta_0'], [-k]))
    arrays = run_data(read_run(str(path)))
    assert arrays.t.tolist() == [k * STEP_NS / 1e9 for k in range(5)]
    assert arrays.y.tolist() == [0, 10, 20, 30, 40]
    assert arrays.y_true.tolist() == [0.5, 10.5, 20.5, 30.5, 40.5]
    # theta at t_0 was never published; theta at t_5 is no plant step and is dropped
    assert arrays.theta[1:, 0].tolist() == [1, 2, 3, 4] and arrays.theta.shape == (5, 1)
    assert arrays.theta[0, 0] != arrays.theta[0, 0]
    assert arrays.theta_hat[2, 0] != arrays.theta_hat[2, 0]
    assert arrays.plant == {'u_0': pytest.approx([0, 1, 2, 3, 4])}
    assert arrays.names == ['theta_0']


def test_finish_twice_and_no_write_after(tmp_path):
    writer = RunWriter(str(tmp_path / 'twice.mcap'))
    writer.write_message('/y', joint_state(0, ['y'], [1.0]))
    writer.finish()
    writer.finish()
    assert writer.finished
    with pytest.raises(RecordError):
        writer.write_message('/y', joint_state(1, ['y'], [1.0]))
    assert not read_run(str(tmp_path / 'twice.mcap')).truncated


def test_not_an_mcap_file_raises(tmp_path):
    path = tmp_path / 'bad.mcap'
    path.write_bytes(b'hello world, not mcap')
    with pytest.raises(RecordError):
        read_run(str(path))


# -- damaged files ----------------------------------------------------------------------------
def test_file_cut_in_half_recovers_the_intact_prefix(tmp_path):
    path = tmp_path / 'small_chunks.mcap'
    written = write_sample_run(path, chunk_size=1024)
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    run = read_run(str(cut))
    assert run.truncated
    assert 'truncated' in run.message
    assert 0 < run.count('/y') < len(written['/y'])
    for topic, messages in run.messages.items():
        expected = [as_values(m) for _, m in written[topic][:len(messages)]]
        assert [as_values(m) for m in messages] == expected


def test_unfinished_file_keeps_everything_flushed(tmp_path):
    path = tmp_path / 'open.mcap'
    writer = RunWriter(str(path))
    for k in range(25):
        writer.write_message('/y', joint_state(k * STEP_NS, ['y'], [k]))
    writer.flush()
    run = read_run(str(path))
    assert run.truncated
    assert [m.position[0] for m in run.messages['/y']] == list(range(25))
    writer.finish()


WRITER_SCRIPT = """
import sys, time
from rlses_ros.records.cdr import serialize
from rlses_ros.records.writer import RunWriter
from sensor_msgs.msg import JointState
path, progress, rate = sys.argv[1], sys.argv[2], float(sys.argv[3])
writer = RunWriter(path)
writer.add_channel('/y', 'sensor_msgs/msg/JointState')
out = open(progress, 'w', buffering=1)
start = time.monotonic()
k = 0
while True:
    now = time.time_ns()
    msg = JointState(name=['y'], position=[float(k)])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 10**9)
    writer.write('/y', serialize(msg), log_time=now)
    out.write(f'{k} {now}\\n')
    k += 1
    time.sleep(max(0.0, start + k / rate - time.monotonic()))
"""


def test_sigkilled_writer_loses_at_most_the_last_second(tmp_path):
    path, progress = tmp_path / 'killed.mcap', tmp_path / 'progress.txt'
    script = tmp_path / 'writer.py'
    script.write_text(WRITER_SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen([sys.executable, str(script), str(path), str(progress), '200'],
                               env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 60.0
        while not (path.exists() and path.stat().st_size > 32 * 1024):
            assert process.poll() is None, 'the writer exited early'
            assert time.monotonic() < deadline, 'the writer wrote nothing'
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    last_k, last_ns = map(int, progress.read_text().split('\n')[-2].split())
    run = read_run(str(path))
    assert run.truncated
    values = [m.position[0] for m in run.messages['/y']]
    assert values == list(range(len(values)))          # an intact prefix
    assert len(values) >= 200                          # more than a second was written
    assert run.log_times['/y'][-1] >= last_ns - 1_000_000_000
    print(f'SIGKILL: {len(values)} of {last_k + 1} messages recovered')

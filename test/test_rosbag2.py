"""
Records as rosbag2 (Jazzy, MCAP storage) writes them, from a real run of the nodes.

Checked with the mcap reader and rosbags: every channel's ``topic_type_hash`` is the RIHS01
hash rclpy reports for the topic's publishers, ``offered_qos_profiles`` is set, the
``rosbag2`` metadata record holds ``ROS_DISTRO``, the statistics record counts every
message, and the log times form one time line (lockstep: simulation time from 0; real time:
the wall clock, also for the unstamped ``plant_info``).
"""

from pathlib import Path

from conftest import quadratic_scenario, write_scenario
from mcap.reader import make_reader
import pytest
from rlses_ros.core.scenario import load_scenario
from rlses_ros.records.msgdefs import message_class, type_hash
from rlses_ros.records.writer import ros_distro, RunWriter
from rlses_ros.tools.run import run_scenario
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState


def rclpy_hash(probe, type_name, topic):
    """Return the RIHS01 hash rclpy reports for a publisher of ``type_name``."""
    probe.node.create_publisher(message_class(type_name), topic, 10)
    infos = probe.node.get_publishers_info_by_topic('/' + topic)
    return str(infos[0].topic_type_hash)


def summary_of(path):
    """Return (summary, {name: metadata}) read with the mcap reader."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        counts = {}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return summary, metadata, counts


def test_type_hash_of_the_installed_description_is_what_rclpy_reports(probe):
    for type_name in ('sensor_msgs/msg/JointState', 'std_msgs/msg/String',
                      'rosgraph_msgs/msg/Clock', 'diagnostic_msgs/msg/DiagnosticArray'):
        expected = rclpy_hash(probe, type_name, 'hash_' + type_name.rsplit('/', 1)[-1].lower())
        assert expected.startswith('RIHS01_') and len(expected) == 7 + 64
        assert type_hash(type_name) == expected, type_name


def test_writer_metadata_and_statistics(tmp_path):
    path = tmp_path / 'w.mcap'
    with RunWriter(str(path)) as writer:
        for k in range(5):
            msg = JointState(name=['y'], position=[float(k)])
            msg.header.stamp.nanosec = k * 10_000_000
            writer.write_message('/y', msg)
    summary, metadata, counts = summary_of(path)
    assert metadata['rosbag2'] == {'ROS_DISTRO': ros_distro()} == {'ROS_DISTRO': 'jazzy'}
    stats = summary.statistics
    assert stats.message_count == 5 == counts['/y']
    assert stats.message_start_time == 0 and stats.message_end_time == 40_000_000
    (channel,) = summary.channels.values()
    assert stats.channel_message_counts == {channel.id: 5}
    assert channel.metadata['topic_type_hash'] == type_hash('sensor_msgs/msg/JointState')


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_recorded_run_reads_like_a_rosbag2_record(mode, probe, tmp_path):
    sections = quadratic_scenario(duration=1.0)
    path = write_scenario(tmp_path / 'scenario.yaml', sections)
    out = tmp_path / f'{mode}.mcap'
    result = run_scenario(load_scenario(path), str(out), realtime=mode == 'realtime',
                          progress=False, log_dir=str(tmp_path / 'run_logs'))
    assert set(result.exit_codes.values()) == {0}, result.exit_codes
    summary, metadata, counts = summary_of(out)
    assert metadata['rosbag2'] == {'ROS_DISTRO': 'jazzy'}
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    expected = {'/y', '/theta', '/theta_hat', '/dither', '/gradient', '/plant_state',
                '/plant_info', '/diagnostics'}
    if mode == 'lockstep':                 # (real time: the wall clock is everyone's time)
        expected.add('/clock')
    assert expected <= set(types)
    assert ('/clock' in types) == (mode == 'lockstep')
    for channel in summary.channels.values():
        name = types[channel.topic]
        assert channel.metadata['topic_type_hash'] == rclpy_hash(
            probe, name, 'check_' + name.rsplit('/', 1)[-1].lower()), channel.topic
        assert channel.metadata['offered_qos_profiles'].startswith('- history: ')
        assert summary.statistics.channel_message_counts[channel.id] == counts[channel.topic]
    assert summary.statistics.message_count == sum(counts.values())
    # rosbags reads the bare file: the same messages and log times
    with AnyReader([Path(out)]) as reader:
        seen = {}
        times = {}
        for connection, log_time, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            seen[connection.topic] = seen.get(connection.topic, 0) + 1
            times.setdefault(connection.topic, []).append(log_time)
    assert seen == counts
    # one time line: plant_info lies within the span of the plant's steps (not at 1970)
    start, end = min(times['/y']), max(times['/y'])
    info = times['/plant_info'][0]
    if mode == 'lockstep':
        assert start == 0 and end == 99 * 10_000_000 and 0 <= info <= end
    else:
        assert start > 1_500_000_000 * 10 ** 9          # the wall clock (after 2017)
        assert abs(info - start) < 60 * 10 ** 9, (info, start)

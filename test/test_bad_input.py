"""
One line for every bad input: every ``rlses`` command exits 2 with one line, no traceback.

The commands run in this process through :func:`rlses_ros.tools.cli.main` (what the console
script runs), so an exception that escaped would fail the test with its traceback; the
cases that start nodes (replay with a node that refuses its parameters, a disk that fills
up during a run) run as real processes.
"""

import json
import math
from pathlib import Path
import resource
import subprocess

from conftest import quadratic_scenario, TIMEOUT, write_scenario
from mcap.writer import Writer
import pytest
from rlses_ros.records.reader import read_run
from rlses_ros.records.writer import RunWriter
from rlses_ros.tools.cli import main
from rlses_ros.tools.procs import find_executable
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

REPO = Path(__file__).resolve().parent.parent
CONFIG = 'config/scalar_rls.yaml'


def write_records(folder):
    """Write the bad records of the tests into ``folder``; return {name: path}."""
    paths = {name: folder / f'{name}.mcap' for name in (
        'empty', 'header_only', 'text', 'foreign', 'wrong_type', 'undecodable', 'good')}
    paths['empty'].write_bytes(b'')
    paths['text'].write_text('time,y\n0,1\n')
    with open(paths['header_only'], 'wb') as stream:
        Writer(stream).start(profile='ros2', library='another tool')
    with open(paths['foreign'], 'wb') as stream:          # an MCAP of another tool
        writer = Writer(stream)
        writer.start(profile='', library='another tool')
        schema = writer.register_schema(name='Event', encoding='jsonschema', data=b'{}')
        channel = writer.register_channel(topic='/events', message_encoding='json',
                                          schema_id=schema)
        for k in range(5):
            writer.add_message(channel_id=channel, log_time=k, publish_time=k,
                               data=b'{"k": %d}' % k)
        writer.finish()
    with RunWriter(str(paths['wrong_type'])) as writer:  # y of another type
        for k in range(5):
            writer.write_message('/y', Float64(data=0.5 * k), log_time=k)
    with RunWriter(str(paths['undecodable'])) as writer:  # the schema says JointState
        writer.add_channel('/y', 'sensor_msgs/msg/JointState')
        for k in range(5):
            writer.write('/y', b'\x00\x01\x00\x00garbage', log_time=k)
    with RunWriter(str(paths['good'])) as writer:
        for k in range(5):
            for topic, names in (('/y', ['y']), ('/theta', ['theta_0']), ('/dither', ['theta_0'])):
                msg = JointState(name=names, position=[0.1 * k])
                if topic == '/dither':
                    msg.velocity, msg.effort = [0.01 * k], [0.02]      # t, amplitude
                msg.header.stamp.nanosec = k * 10_000_000
                writer.write_message(topic, msg)
    return paths


@pytest.fixture
def records(tmp_path):
    """Return the bad (and one good) records of :func:`write_records`."""
    return write_records(tmp_path)


def one_line_error(capsys, argv, *words):
    """Run ``rlses ARGV``: exit 2, nothing on stdout, one line on stderr with ``words``."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (argv, out, err)
    assert len(lines) == 1, (argv, lines)
    assert lines[0].startswith(f'rlses {argv[0]}: '), lines
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


RECORD_CASES = [('empty', 'is empty'), ('header_only', 'not a record of an rlses_ros run'),
                ('text', 'not an MCAP file'), ('foreign', "(topics: ['/events'])"),
                ('wrong_type', 'std_msgs/msg/Float64, not sensor_msgs/msg/JointState'),
                ('undecodable', 'message 0 of /y cannot be decoded'),
                ('missing', 'No such file or directory')]


@pytest.mark.parametrize('command', ['report', 'export', 'plot'])
@pytest.mark.parametrize('name, words', RECORD_CASES)
def test_analysis_of_a_bad_record_is_one_line(command, name, words, records, tmp_path,
                                              capsys):
    path = records.get(name, tmp_path / 'missing.mcap')
    out = {'export': ['-o', tmp_path / 'out.csv'], 'plot': ['-o', tmp_path / 'out.png']}
    one_line_error(capsys, [command, path] + out.get(command, []), str(path), words)
    assert not (tmp_path / 'out.csv').exists() and not (tmp_path / 'out.png').exists()


def test_plot_to_an_unknown_format_is_one_line(records, tmp_path, capsys):
    one_line_error(capsys, ['plot', records['good'], '-o', tmp_path / 'fig.xyz'],
                   "format 'xyz' is not supported", '.png')
    one_line_error(capsys, ['plot', records['good'], '-o', tmp_path / 'fig'],
                   'has no extension')


def test_export_to_an_unwritable_place_is_one_line(records, tmp_path, capsys):
    one_line_error(capsys, ['export', records['good'], '-o', tmp_path / 'no' / 'out.csv'],
                   'out.csv', 'No such file or directory')


def bad_scenarios(folder):
    """Return {name: path} of scenario files that cannot be run."""
    bad = {'yaml': 'plant:\n  ros__parameters:\n    map: [\n',
           'python': 'plant:\n  ros__parameters:\n    map: !!python/object/apply:os.system '
                     '["true"]\n',
           'list': '- plant\n- estimator\n'}
    paths = {}
    for name, text in bad.items():
        paths[name] = folder / f'{name}.yaml'
        paths[name].write_text(text)
    return paths


SCENARIO_CASES = [
    (['missing.yaml'], ['cannot be read']),
    (['@yaml'], ['not valid YAML']),
    (['@python'], ['not valid YAML', 'python/object/apply']),
    (['@list'], ['must be a mapping of node sections']),
    ([CONFIG, '--seed', '-1'], ['plant.seed', '-1', '>= 0']),
    ([CONFIG, '--duration', 'nan'], ['plant.duration', 'nan', 'finite']),
    ([CONFIG, '--duration', '1e9'], ['plant.duration', 'at most 1000000 steps']),
    ([CONFIG, '--set', 'robot.gain=1'], ['NODE must be one of']),
    ([CONFIG, '--set', 'controler.gain=1'], ['NODE must be one of']),
    ([CONFIG, '--set', 'controller.gian=1'], ['controller.gian', "did you mean 'gain'"]),
    ([CONFIG, '--set', '/**.theta0=[]'], ['theta0', 'is empty']),
    ([CONFIG, '--set', '/**.theta0=[.nan]'], ['theta0', 'nan', 'finite']),
    ([CONFIG, '--set', '/**.theta0=' + json.dumps([0.0] * 2000)],
     ['theta0', 'has 2000 entries', 'at most 100']),
    ([CONFIG, '--set', 'rlses_run.plant=foo'], ["'foo' is not a plant executable"]),
    ([CONFIG, '--set', 'rlses_run.estimator=foo'], ["'foo' is not a estimator"]),
    ([CONFIG, '--set', 'plant.map=quadratic', '--set', 'plant.u_star=[0,0,0,0,0,0,0,0,0,0,0]',
      '--set', 'plant.curvature=[1]', '--set', '/**.theta0=[0,0,0,0,0,0,0,0,0,0,0]',
      '--set', '/**.dither_frequency=[]'], ['dither_frequency', 'Nyquist']),
]


@pytest.mark.parametrize('command', ['simulate', 'run'])
@pytest.mark.parametrize('args, words', SCENARIO_CASES)
def test_a_bad_scenario_is_one_line_before_anything_starts(command, args, words, tmp_path,
                                                           capsys, monkeypatch):
    paths = bad_scenarios(tmp_path)
    argv = [command] + [str(paths[a[1:]]) if a.startswith('@') else a for a in args]
    if command == 'run':
        argv += ['--no-record', '--quiet']
    monkeypatch.chdir(REPO)
    one_line_error(capsys, argv, *words)


def test_a_full_quadratic_model_of_too_many_dimensions_is_one_line(tmp_path, capsys,
                                                                   monkeypatch):
    n = 31
    sections = quadratic_scenario(common={'theta0': [0.0] * n, 'dither_frequency': [
        10.0 + i for i in range(n)], 'dither_amplitude': [0.05]})
    sections['plant'].update(u_star=[0.5] * n, curvature=[2.0])
    path = write_scenario(tmp_path / 'big.yaml', sections)
    one_line_error(capsys, ['simulate', path], "hessian: 'full' is not allowed with N = 31",
                   'estimator.')
    sections['estimator'] = {'model': 'tracking'}                  # the default model too
    path = write_scenario(tmp_path / 'big_tracking.yaml', sections)
    one_line_error(capsys, ['simulate', path], "hessian: 'full' is not allowed with N = 31",
                   'estimator.')


@pytest.mark.parametrize('setting, words', [
    ('estimator.riccati_frequency=0.0', ['riccati_frequency: 0.0', 'must be > 0']),
    ('estimator.highpass_frequency=-1.0', ['highpass_frequency: -1.0', 'must be > 0']),
    ('estimator.initial_inverse_hessian=[0.2]', ['initial_inverse_hessian: [0.2]', '< 0']),
    ('estimator.inverse_hessian_bounds=[1.0,0.1]', ['inverse_hessian_bounds: [1.0, 0.1]',
                                                    '0 < gamma_min < gamma_max']),
    ('estimator.no_such_parameter=1.0', ['no_such_parameter']),
])
def test_a_bad_newton_es_parameter_is_one_line_naming_it_and_its_range(setting, words, capsys,
                                                                       monkeypatch):
    monkeypatch.chdir(REPO)
    one_line_error(capsys, ['simulate', 'config/scalar_newton.yaml', '--set', setting],
                   'estimator.', *words)


@pytest.mark.parametrize('value, words', [('300', ['--domain-id: 300', '[0, 232]']),
                                          ('-1', ['--domain-id: -1']),
                                          ('seven', ["'seven' is not an integer"])])
def test_a_bad_domain_id_is_one_line(value, words, capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    one_line_error(capsys, ['run', CONFIG, '--no-record', '--quiet', '--domain-id', value],
                   *words)
    monkeypatch.setenv('ROS_DOMAIN_ID', value)
    one_line_error(capsys, ['run', CONFIG, '--no-record', '--quiet'], 'ROS_DOMAIN_ID')


def test_a_bad_namespace_is_one_line(capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    one_line_error(capsys, ['run', CONFIG, '--no-record', '--quiet', '--namespace', '/a b'],
                   "--namespace: '/a b' is not a ROS namespace")


@pytest.mark.parametrize('name, words', [('empty', 'is empty'), ('text', 'not an MCAP file'),
                                         ('foreign', 'no y recorded'),
                                         ('header_only', 'no messages')])
def test_replay_of_a_bad_record_is_one_line(name, words, records, capsys):
    one_line_error(capsys, ['replay', records[name], '--rate', '0', '--estimator', 'rls',
                            '--params-file', REPO / CONFIG, '-o',
                            records[name].parent / 'o.mcap'], words)


def test_replay_with_a_missing_scenario_is_one_line(records, tmp_path, capsys):
    one_line_error(capsys, ['replay', records['good'], '--estimator', 'rls', '--params-file',
                            tmp_path / 'nope.yaml', '-o', tmp_path / 'o.mcap'],
                   'nope.yaml', 'cannot be read')


# -- with node processes ---------------------------------------------------------------------
@pytest.mark.ros
def test_replay_shows_the_error_line_of_a_node_that_refuses_its_parameters(records, ros_env,
                                                                           tmp_path):
    sections = quadratic_scenario()
    sections['estimator']['forgetting'] = -1.0
    path = write_scenario(tmp_path / 'bad.yaml', sections)
    done = subprocess.run(find_executable('rlses') + [
        'replay', str(records['good']), '--rate', '0', '--estimator', 'rls', '--params-file',
        path, '-o', str(tmp_path / 'o.mcap'), '--quiet'], env=ros_env, capture_output=True,
        text=True, timeout=TIMEOUT)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert 'estimator exited with code 2' in lines[0] and 'estimator.forgetting: -1.0' in lines[0]


@pytest.mark.ros
def test_a_disk_that_fills_up_during_a_run_is_one_line_and_keeps_the_record(ros_env,
                                                                            tmp_path):
    """The recorder's writes fail (EFBIG: a file size limit, like a full disk) mid-run."""
    limit = 256 * 1024
    path = write_scenario(tmp_path / 'long.yaml', quadratic_scenario(duration=60.0))
    output = tmp_path / 'full.mcap'

    def small_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    done = subprocess.run(find_executable('rlses') + [
        'run', path, '-o', str(output), '--quiet', '--domain-id', ros_env['ROS_DOMAIN_ID']],
        env=ros_env, capture_output=True, text=True, timeout=TIMEOUT * 3,
        preexec_fn=small_disk)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr[-3000:]
    assert 'recorder (exit 2)' in lines[0] and 'cannot be written: File too large' in lines[0]
    record = read_run(str(output))                    # what was flushed is readable
    assert record.count('theta') > 100 and output.stat().st_size <= limit
    assert all(math.isfinite(m.position[0]) for m in record.messages[record.find_topic('y')])

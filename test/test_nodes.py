"""
The nodes as OS processes over DDS: convergence, offline equality, parameters, remaps.

Each test runs a scalar quadratic map (maximum 0 at u_star = 0.5, curvature 2) for a few
seconds of simulation time at T = 0.01 s, in its own ROS domain (see conftest.py).
"""

import json
import threading

from conftest import (node_argv, quadratic_scenario, start_loop, STEP_NS, T, TIMEOUT,
                      write_scenario)
import numpy as np
import pytest
from rlses_ros.core.registry import build
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate
from rlses_ros.tools.procs import find_executable
from rlses_ros.tools.run import run_scenario
from sensor_msgs.msg import JointState
import yaml

pytestmark = pytest.mark.ros

LIVE = ('y', 'theta', 'gradient')


def run(path, ros_env, tmp_path, **kwargs):
    """Run a scenario through the node processes (no record); return the RunResult."""
    result = run_scenario(load_scenario(path), record=False, progress=False,
                          domain_id=int(ros_env['ROS_DOMAIN_ID']),
                          log_dir=str(tmp_path / 'run_log'), timeout=TIMEOUT,
                          live_topics=LIVE, **kwargs)
    assert set(result.exit_codes.values()) == {0}, result.exit_codes
    return result


def assert_equals_offline(result, offline):
    """theta_hat, theta, gradient, y and y_true of a ROS run equal the offline run (1e-9)."""
    a = result.arrays
    steps = len(offline.t)
    assert result.steps == steps
    np.testing.assert_array_equal(np.round(a['t'] / T).astype(int), np.arange(steps))
    for topic in LIVE:
        np.testing.assert_array_equal(np.round(a[f'{topic}_t'] / T).astype(int),
                                      np.arange(steps), err_msg=topic)
    np.testing.assert_allclose(a['theta_hat'], offline.theta_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a['theta'], offline.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a['gradient'], offline.gradient, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a['y'][:, 0], offline.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a['plant_state'][:, 0], offline.y_true, rtol=0, atol=1e-9)


@pytest.mark.parametrize('estimator', ['rls_estimator', 'demod_estimator'])
def test_closed_loop_converges_and_equals_offline(estimator, ros_env, tmp_path):
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario(estimator))
    result = run(path, ros_env, tmp_path)
    offline = simulate(path)
    assert_equals_offline(result, offline)
    th = result.arrays['theta_hat'][:, 0]
    assert th[0] == 0.0
    assert abs(th[-1] - 0.5) < 0.01                      # converged to u_star
    assert abs(th[len(th) // 6] - 0.5) > 5 * abs(th[-1] - 0.5)   # ... by moving there
    y_true = result.arrays['plant_state'][:, 0]
    assert y_true[-1] >= -0.0026 and y_true[0] == -0.25     # loss: dither a^2 = 0.0025


@pytest.mark.parametrize('estimator', ['rls_estimator', 'demod_estimator'])
def test_input_delay_pairs_y_with_an_earlier_sample_as_offline(estimator, ros_env, tmp_path):
    """
    input_delay = 3 steps: y_k pairs with theta_k-3 and its dither, in the nodes as offline.

    The first three steps have no sample: their gradient is the initial one (held).
    """
    sections = quadratic_scenario(estimator, duration=2.0,
                                  estimator_params={'input_delay': 3 * T})
    path = write_scenario(tmp_path / 'delayed.yaml', sections)
    result = run(path, ros_env, tmp_path)
    offline = simulate(path)
    assert_equals_offline(result, offline)
    params = offline.params
    core = build(estimator, params['estimator'])
    dither = build('es_controller', params['controller']).dither
    expected = [core.output if k < 3 else core.update(
        offline.t[k - 3], offline.y[k], offline.theta[k - 3], dither.sample(offline.t[k - 3]))
        for k in range(len(offline.t))]
    np.testing.assert_array_equal(offline.gradient, np.array(expected))
    undelayed = simulate(write_scenario(tmp_path / 'plain.yaml', quadratic_scenario(
        estimator, duration=2.0)))
    assert not np.array_equal(undelayed.theta_hat, offline.theta_hat)
    assert abs(offline.theta_hat[-1, 0] - 0.5) < 0.05       # a static map: still converges


def test_rerun_with_noise_is_identical_and_seed_is_honoured(ros_env, tmp_path):
    path = write_scenario(tmp_path / 'noisy.yaml', quadratic_scenario(noise_sigma=0.05,
                                                                      seed=7, duration=2.0))
    first = run(path, ros_env, tmp_path)
    second = run(path, ros_env, tmp_path)
    for key in ('t', 'theta_hat', 'plant_state') + LIVE:
        np.testing.assert_array_equal(first.arrays[key], second.arrays[key], err_msg=key)
    assert_equals_offline(first, simulate(path))
    other = run(path, ros_env, tmp_path, seed=8)          # --seed beats the file's seed
    assert_equals_offline(other, simulate(path, seed=8))
    noise = first.arrays['y'][:, 0] - first.arrays['plant_state'][:, 0]
    assert 0.03 < np.std(noise) < 0.07
    assert np.max(np.abs(other.arrays['y'] - first.arrays['y'])) > 0.05


def test_parameters_change_at_run_time_and_bad_values_are_rejected(nodes, probe, tmp_path):
    path = write_scenario(tmp_path / 'endless.yaml',
                          quadratic_scenario(noise_sigma=0.01, duration=0.0))
    theta_hat = probe.listen('theta_hat')
    start_loop(nodes, probe, path)
    probe.wait_for(lambda: theta_hat.count() > 100 and abs(theta_hat.last()[0] - 0.5) < 0.03,
                   'theta_hat near u_star = 0.5')

    # rejected: out of range / wrong type; the reason names parameter and range
    for node, name, value, words in (
            ('controller', 'rate_limit', -1.0, ['controller.rate_limit', '-1.0', '>= 0']),
            ('controller', 'gain', 'fast', ['controller.gain', "'fast'", 'not a list of']),
            ('estimator', 'forgetting', 0.0, ['estimator.forgetting', '0.0', '> 0']),
            ('plant', 'noise_sigma', -0.5, ['plant.noise_sigma', '-0.5', '>= 0'])):
        (res,) = probe.set_parameters(node, **{name: value})
        assert not res.successful, (node, name)
        for word in words:
            assert word in res.reason, (word, res.reason)
    assert probe.get_parameters('controller', 'rate_limit', 'gain') == [0.0, 2.0]
    assert probe.get_parameters('estimator', 'forgetting') == [5.0]
    assert probe.get_parameters('plant', 'noise_sigma') == [0.01]

    # accepted: the plant's optimum moves, and the loop follows it
    (res,) = probe.set_parameters('plant', u_star=[-0.5])
    assert res.successful, res.reason
    probe.wait_for(lambda: abs(theta_hat.last()[0] + 0.5) < 0.03,
                   'theta_hat near the new u_star = -0.5')

    # accepted: gain 0 stops the integration (theta_hat stays bit for bit constant)
    (res,) = probe.set_parameters('controller', gain=0.0)
    assert res.successful, res.reason
    assert probe.get_parameters('controller', 'gain') == [0.0]
    seen = theta_hat.count()

    def held():
        values = theta_hat.values()[seen:]
        return len(values) > 60 and len({v[0] for v in values[-50:]}) == 1
    probe.wait_for(held, '50 identical theta_hat after gain := 0')
    assert abs(theta_hat.last()[0] + 0.5) < 0.1


def test_remapped_topics_carry_the_loop(nodes, probe, tmp_path):
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario(duration=2.0))
    remaps = {'plant': ['y:=my_y', 'theta:=my_theta'],
              'estimator': ['y:=my_y', 'theta:=my_theta', 'gradient:=my_gradient'],
              'controller': ['theta:=my_theta', 'gradient:=my_gradient']}
    my_y, my_theta = probe.listen('my_y'), probe.listen('my_theta')
    theta_hat, state = probe.listen('theta_hat'), probe.listen('plant_state')
    start_loop(nodes, probe, path, remaps=remaps)
    probe.wait_for(lambda: state.final is not None, 'the last step')
    topics = {name for name, _ in probe.node.get_topic_names_and_types()}
    assert {'/my_y', '/my_theta', '/my_gradient'} <= topics
    assert not {'/y', '/theta', '/gradient'} & topics, topics
    offline = simulate(path)
    steps = len(offline.t)
    assert my_y.steps() == my_theta.steps() == theta_hat.steps() == list(range(steps))
    np.testing.assert_allclose(np.array(theta_hat.values())[:, 0], offline.theta_hat[:, 0],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array(my_y.values())[:, 0], offline.y, rtol=0, atol=1e-9)
    assert abs(theta_hat.last()[0] - 0.5) < 0.02


@pytest.mark.parametrize('executable, node, param, value, allowed', [
    ('es_controller', 'controller', 'rate_limit', -0.5, 'must be >= 0'),
    ('rls_estimator', 'estimator', 'forgetting', -1.0, 'must be > 0'),
    ('static_map_plant', 'plant', 'noise_sigma', -0.1, 'must be >= 0'),
])
def test_parameter_file_out_of_range_exits_2_with_one_line(
        executable, node, param, value, allowed, spawn_piped, tmp_path):
    sections = quadratic_scenario()
    sections[node][param] = value
    path = write_scenario(tmp_path / 'bad.yaml', sections)
    process = spawn_piped(node, node_argv(executable, node, path))
    out, err = process.communicate(timeout=TIMEOUT)
    lines = [line for line in err.decode().splitlines() if line.strip()]
    assert process.returncode == 2, (out, err)
    assert len(lines) == 1, lines
    for word in (f'{node}.{param}', repr(value), allowed):
        assert word in lines[0], (word, lines[0])


def test_realtime_run_reports_rate_and_climbs(ros_env, spawn_piped, tmp_path):
    sections = quadratic_scenario(common={'rate': 100.0})
    path = write_scenario(tmp_path / 'rt.yaml', sections)
    argv = find_executable('rlses') + [
        'run', path, '--realtime', '--duration', '2', '--no-record', '--json', '--quiet',
        '--domain-id', ros_env['ROS_DOMAIN_ID']]
    proc = spawn_piped('rlses', argv)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 0, err.decode()[-3000:]
    summary = json.loads(out)
    assert set(summary['exit_codes'].values()) == {0}
    rates = summary['achieved_rate_hz']
    assert {'controller', 'plant', 'estimator'} <= set(rates)
    assert all(np.isfinite(r) and r > 0 for r in rates.values())
    first, final = summary['theta_hat_first'][0], summary['theta_hat_final'][0]
    assert first == pytest.approx(0.0, abs=0.02)
    assert 0.1 < final < 1.0, summary          # climbed towards u_star = 0.5, not away
    assert summary['steps'] > 100, summary


def test_step_stamps_and_final_frame(nodes, probe, tmp_path):
    """Every message of a lockstep run carries the exact step time; the last one 'final'."""
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario(duration=0.5))
    streams = {t: probe.listen(t) for t in ('y', 'theta', 'theta_hat', 'gradient',
                                            'plant_state')}
    start_loop(nodes, probe, path)
    probe.wait_for(lambda: all(s.count() >= 50 for s in streams.values()), 'every step')
    for topic, stream in streams.items():
        stamps = [ns for ns, _, _ in stream.messages]
        if topic in ('y', 'gradient', 'plant_state'):
            assert stream.final == 49 * STEP_NS, topic
        assert sorted(set(stamps)) == [k * STEP_NS for k in range(50)], topic
        assert len(stamps) == 50, topic                  # each step exactly once


def test_start_gate_holds_the_first_step_until_the_gated_readers_match(nodes, probe,
                                                                       tmp_path):
    """
    The plant holds theta_0 until ``plant_state`` has a matched reader (``start_gate``).

    A reader can see a writer in the graph long before that writer matches it (see
    docs/design.md, "Start"); only the writer knows, so the writer waits.  The loop here is
    complete without a plant_state reader, so without the gate it would run to the end.
    """
    sections = quadratic_scenario(duration=0.5, plant={'start_gate': ['plant_state:1']})
    path = write_scenario(tmp_path / 'gated.yaml', sections)
    start_loop(nodes, probe, path)
    # (the loop's own readers, y's estimator, may match after theta_0 is held: wait for them)
    held = probe.wait_diag('plant', lambda d: 'inputs held' in d.get('start_gate', '') and
                           not d['start_gate'].endswith('(0 inputs held)') and
                           '/y ' not in d['start_gate'], 'theta_0 held, y matched')
    assert held['start_gate'] == 'waiting: /plant_state 0/1 (1 inputs held)', held
    assert held['step'] == 'None' and 'steps' not in held, held     # nothing emitted
    state = probe.listen('plant_state')
    probe.wait_for(lambda: state.final is not None, 'the run to its end')
    assert state.steps() == list(range(50))
    offline = simulate(path)
    np.testing.assert_allclose([v[0] for v in state.values()], offline.y_true, rtol=0,
                               atol=1e-9)
    done = probe.wait_diag('plant', lambda d: d.get('finished') == 'true', 'finished')
    assert 'start_gate' not in done and done['steps'] == '50', done


def test_rlses_run_gates_every_publisher_on_its_readers(tmp_path):
    """`rlses run` counts the readers each publisher must have matched before step 0."""
    from rlses_ros.nodes.tables import DEFAULT_TOPICS
    from rlses_ros.tools.monitor import DEFAULT_WATCH
    from rlses_ros.tools.plan import merge_gates, node_commands, start_gates
    gates = start_gates(DEFAULT_TOPICS, recorder_clock=True, watch=DEFAULT_WATCH + LIVE)
    assert gates == {'plant': ['y:3', 'plant_state:2', '/clock:2'],     # clock: time source
                     'estimator': ['gradient:3'],                        # + recording
                     'controller': ['theta_hat:2', 'dither:2']}   # + the estimator
    assert start_gates(['y', '/clock'], recorder_clock=False) == {
        'plant': ['y:2', '/clock:1'], 'estimator': ['gradient:1'], 'controller': ['dither:1']}
    assert merge_gates('plant', ['y:5', '/clock:1'], ['y:2', 'plant_state:1']) == [
        'y:5', '/clock:1', 'plant_state:1']
    with pytest.raises(Exception, match=r"plant\.start_gate: 'y' is not allowed"):
        merge_gates('plant', ['y'])
    sections = quadratic_scenario(plant={'start_gate': ['y:7']})
    path = write_scenario(tmp_path / 'quad.yaml', sections)
    cmds, _, _ = node_commands(load_scenario(path), 'lockstep', record=str(tmp_path / 'r.mcap'),
                               workdir=str(tmp_path), watch=DEFAULT_WATCH)
    given = {}
    for node, argv in cmds.items():
        extra = argv[len(argv) - argv[::-1].index('--params-file')]     # the run's own file
        given[node] = yaml.safe_load(open(extra, encoding='utf-8'))[node]['ros__parameters']
    assert given['controller']['wait_for_subscribers'] == 3   # plant, estimator, recorder
    assert given['controller']['start_gate'] == ['theta_hat:2', 'dither:2']
    assert given['plant']['start_gate'] == ['y:7', 'plant_state:2', '/clock:2']  # 7: kept
    assert given['estimator']['start_gate'] == ['gradient:2']
    assert 'start_gate' not in given['recorder']


def test_monitor_close_is_bounded_when_a_callback_never_returns(probe):
    """close() returns (False, the reason kept) with a callback stuck; the node is not freed."""
    entered, release = threading.Event(), threading.Event()

    def stuck(msg):
        entered.set()
        release.wait(TIMEOUT)

    try:
        probe.watch('stuck', stuck)
        publisher = probe.publisher('stuck')
        probe.wait_for(lambda: publisher.get_subscription_count() > 0, 'the stuck reader')
        publisher.publish(JointState())
        assert entered.wait(TIMEOUT), 'the callback never ran'
        assert probe.close(timeout=0.2) is False
        assert 'still running' in str(probe.errors[-1])
        assert probe.thread.is_alive()          # (inside the callback: the node was kept)
        assert probe.close() is False           # closing again does nothing
    finally:
        release.set()
    probe.thread.join(TIMEOUT)
    assert not probe.thread.is_alive()


class _Seen:
    """What ``rlses run``'s monitor has seen of a finished lockstep run of ``steps`` steps."""

    def __init__(self, steps, parameters):
        self.state, self.live, self.finals = [0] * steps, {}, set()
        from rlses_ros.tools.run import _STEP_TOPICS
        self.recorded = dict.fromkeys(_STEP_TOPICS, steps)
        self.parameters = parameters

    def diagnostic(self, node, key):
        return self.parameters if (node, key) == ('recorder', 'parameters') else None


@pytest.mark.parametrize('status, since, complete', [
    ('pending', 0.0, False),         # every step recorded, the nodes' parameters not yet
    ('pending', 19.9, False),
    ('pending', 20.1, True),         # fetch_wait over: the run stops, the record keeps what it has
    ('fetched', 0.0, True),
    ('given up', 0.0, True),
    (None, 0.0, False),              # no report from the recorder yet
])
def test_a_run_waits_for_the_recorders_parameter_fetch_before_stopping_the_nodes(
        status, since, complete):
    from rlses_ros.tools.run import _complete, _STEP_TOPICS
    seen = _Seen(5, status)
    recorded = set(_STEP_TOPICS)
    assert _complete(seen, False, recorded, since, stale=0.0, fetch_wait=20.0) is complete
    assert _complete(seen, False, recorded, since, stale=0.0) is True      # no recorder wait
    seen.recorded['y'] = 4                                                 # a step missing
    assert _complete(seen, False, recorded, since, stale=0.0, fetch_wait=20.0) is False


def test_a_recorder_that_drops_a_flood_counts_as_working(probe):
    """
    The run's stall check sees the recorder's foreign drops as work, /diagnostics never.

    A recorder draining a flood of foreign y records nothing new for a while; with only its
    recorded counts as progress the run failed it as stood still (on a loaded machine).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rlses_ros.tools.run import _STEP_TOPICS
    pub = probe.node.create_publisher(DiagnosticArray, '/diagnostics', 10)

    def report(recorded, dropped, diagnostics):
        values = [KeyValue(key='count/y', value=str(recorded)),
                  KeyValue(key='count/diagnostics', value=str(diagnostics)),
                  KeyValue(key='dropped/y/foreign', value=str(dropped)),
                  KeyValue(key='dropped/y/late', value='2')]          # a second reason: summed
        pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            name='recorder', hardware_id='/recorder', values=values)]))

    for recorded, dropped, diagnostics in [(5, 7, 100), (5, 9, 101), (5, 9, 150)]:
        probe.wait_for(lambda: report(recorded, dropped, diagnostics) or (
            probe.diagnostic('recorder', 'count/diagnostics') == str(diagnostics)),
            f'the report {recorded, dropped, diagnostics}')
        assert probe.recorder_work(_STEP_TOPICS) == {'y': (recorded, dropped + 2)}

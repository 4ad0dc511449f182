"""
Hardening of the nodes: bad input, bounds, staleness, restarts, shutdown, parameters.

Each test runs node processes in its own ROS domain (see conftest.py) and fails on a build
without the protection it names: the node-level tests drive one node from the probe with
a fault schedule and compare every output with the core library fed the same schedule.
"""

import json
import math
import os
import signal
import subprocess
import threading

from conftest import (alive, descendants, dither_message, node_argv, quadratic_scenario,
                      start_loop, STEP_NS, T, TIMEOUT, write_scenario)
import numpy as np
import pytest
from rlses_ros.core.registry import build, resolve_params
from rlses_ros.core.simulator import simulate
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.messages import joint_state
from rlses_ros.nodes.seal import frame_of
from rlses_ros.tools.procs import find_executable

pytestmark = pytest.mark.ros

NAN, INF = math.nan, math.inf


def node_params(sections, node, kind):
    """Return the parameters a node of the scenario runs with (``/**``, then its section)."""
    over = dict(sections['/**'])
    over.update(sections.get(node, {}))
    return resolve_params(kind, over, node)


def assert_all_finite(*streams):
    """Check that every message received on the streams has only finite values."""
    for stream in streams:
        for ns, values, _ in stream.messages:
            assert values and all(math.isfinite(v) for v in values), (ns, values)


def assert_consistent(*streams):
    """Check that a stamp received more than once carries the same values every time."""
    for stream in streams:
        for ns, values, _ in stream.messages:
            assert values == stream.by_stamp[ns], (ns, values, stream.by_stamp[ns])


def msg(step, values, name='theta', frame=''):
    """Return a JointState of step ``step`` (names theta_i, or y)."""
    names = ['y'] if name == 'y' else [f'theta_{i}' for i in range(len(values))]
    return joint_state(step * STEP_NS, names, values, frame)


# -- (1) bad input is counted and dropped ---------------------------------------------------
def test_estimator_drops_bad_inputs_and_holds_the_estimate(nodes, probe, tmp_path):
    sections = quadratic_scenario()
    path = write_scenario(tmp_path / 'est.yaml', sections)
    last = 60
    steps = range(last + 1)
    theta = [0.3 + 0.002 * k + 0.05 * math.sin(30.0 * k * T) for k in steps]
    y = [-(th - 0.5) ** 2 for th in theta]
    y_used = list(y)
    y_used[47] = 7.0                              # arrives early, so it is the one used
    bad_y = {10: [NAN], 11: [INF], 12: [1.0, 2.0]}
    bad_theta = {20: [NAN], 21: [0.1, 0.2], 22: [-INF]}
    pubs = {t: probe.publisher(t) for t in ('y', 'theta', 'dither')}
    dither = build('es_controller', node_params(sections, 'controller', 'es_controller')).dither

    def send(k):
        pubs['theta'].publish(msg(k, bad_theta.get(k, [theta[k]])))
        pubs['dither'].publish(dither_message(k, dither))
        if k == 40:
            pubs['theta'].publish(msg(3, [0.0]))                    # old stamp
        frame = FINAL_FRAME if k == last else ''
        if k == 45:
            pubs['y'].publish(msg(47, [7.0], 'y'))                  # early, out of order
        pubs['y'].publish(msg(k, bad_y.get(k, [y[k]]), 'y', frame))
        if k == 30:
            pubs['y'].publish(msg(30, [1e6], 'y'))                  # repeated stamp
        if k == 31:
            pubs['y'].publish(msg(5, [1e6], 'y'))                   # old stamp

    def answered(ns, values, m):
        if ns // STEP_NS < last:
            send(ns // STEP_NS + 1)                                 # lockstep: next step

    gradient = probe.listen('gradient', on_message=answered)
    probe.processes = [nodes.start('estimator', node_argv('rls_estimator', 'estimator',
                                                          path))]
    send(0)
    probe.wait_for(lambda: gradient.final is not None, 'the final gradient')
    held = set(bad_y) | set(bad_theta)
    core = build('rls_estimator', node_params(sections, 'estimator', 'rls_estimator'))
    expected = [core.output if k in held else
                core.update(k * T, y_used[k], theta[k], dither.sample(k * T)) for k in steps]
    assert gradient.steps() == list(steps)
    assert len(gradient.messages) == len(steps)                     # each step once
    np.testing.assert_allclose(np.array(gradient.values()), np.array(expected), rtol=0,
                               atol=1e-12)
    diag = probe.wait_diag('estimator', lambda d: d.get('updates') == str(len(steps) - 6),
                           'all updates counted')
    assert {k: diag.get(k) for k in (
        'dropped/y/non_finite', 'dropped/y/wrong_length', 'dropped/y/old_or_repeated',
        'dropped/theta/non_finite', 'dropped/theta/wrong_length',
        'dropped/theta/old_or_repeated')} == {
        'dropped/y/non_finite': '2', 'dropped/y/wrong_length': '1',
        'dropped/y/old_or_repeated': '3', 'dropped/theta/non_finite': '2',
        'dropped/theta/wrong_length': '1', 'dropped/theta/old_or_repeated': '1'}


def test_controller_drops_bad_gradients_and_holds_theta_hat(nodes, probe, tmp_path):
    sections = quadratic_scenario(controller={'wait_for_subscribers': 1})
    path = write_scenario(tmp_path / 'ctl.yaml', sections)
    last = 40
    grad = {k: 0.5 + 0.05 * k for k in range(last + 1)}
    bad = {5: [NAN], 6: [INF], 7: [1.0, 2.0]}
    pub = probe.publisher('gradient')

    def answer(ns, values, m):
        k = ns // STEP_NS
        if k == 10:
            pub.publish(msg(12, [50.0]))                            # future step
        frame = FINAL_FRAME if k == last else ''
        pub.publish(msg(k, bad.get(k, [grad[k]]), frame=frame))
        if k == 9:
            pub.publish(msg(9, [100.0]))                            # repeated stamp
        if k == 11:
            pub.publish(msg(2, [100.0]))                            # old stamp

    theta = probe.listen('theta', on_message=answer)
    theta_hat = probe.listen('theta_hat')
    probe.processes = [nodes.start('controller', node_argv('es_controller', 'controller',
                                                           path))]
    probe.wait_diag('controller', lambda d: d.get('step') == str(last), 'the last step')
    probe.wait_for(lambda: theta_hat.count() == last + 1, 'every theta_hat')
    core = build('es_controller', node_params(sections, 'controller', 'es_controller'))
    expected, applied = [], []
    for k in range(last + 1):
        expected.append(core.theta_hat.copy())
        applied.append(core.theta(k * T))
        if k not in bad:
            core.update([grad[k]])
    assert theta_hat.steps() == theta.steps() == list(range(last + 1))
    np.testing.assert_allclose(np.array(theta_hat.values()), np.array(expected), rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(np.array(theta.values()), np.array(applied), rtol=0,
                               atol=1e-12)
    th = np.array(theta_hat.values())[:, 0]
    assert th[5] == th[6] == th[7] == th[8]                         # held on the bad steps
    assert th[9] - th[8] == pytest.approx(T * 2.0 * grad[8], rel=1e-9)  # T k g, next step
    diag = probe.diagnostics_of('controller')
    assert {k: diag.get(k) for k in (
        'dropped/gradient/non_finite', 'dropped/gradient/wrong_length',
        'dropped/gradient/old_or_repeated', 'dropped/gradient/unexpected_step')} == {
        'dropped/gradient/non_finite': '2', 'dropped/gradient/wrong_length': '1',
        'dropped/gradient/old_or_repeated': '2', 'dropped/gradient/unexpected_step': '1'}


def test_plant_drops_bad_theta_and_applies_the_last_good_one(nodes, probe, tmp_path):
    last = 40
    sections = quadratic_scenario(duration=(last + 1) * T)
    path = write_scenario(tmp_path / 'plant.yaml', sections)
    theta = {k: 0.1 + 0.01 * k for k in range(last + 1)}
    bad = {5: [NAN], 6: [0.1, 0.2], 7: [INF]}
    pub = probe.publisher('theta')

    def send(k):
        if k == 10:
            pub.publish(msg(12, [9.0]))                             # future step
        pub.publish(msg(k, bad.get(k, [theta[k]])))
        if k == 9:
            pub.publish(msg(9, [100.0]))                            # repeated stamp
        if k == 11:
            pub.publish(msg(3, [100.0]))                            # old stamp

    def answered(ns, values, m):
        if frame_of(m.header.frame_id) != FINAL_FRAME:
            send(ns // STEP_NS + 1)

    y = probe.listen('y', on_message=answered)
    state = probe.listen('plant_state')
    probe.processes = [nodes.start('plant', node_argv('static_map_plant', 'plant', path))]
    send(0)
    probe.wait_for(lambda: y.final is not None and state.count() == last + 1, 'the last step')
    applied = [theta[k] if k not in bad else theta[4] for k in range(last + 1)]
    expected = [-(u - 0.5) ** 2 for u in applied]
    assert y.final == last * STEP_NS and y.steps() == list(range(last + 1))
    np.testing.assert_allclose(np.array(y.values())[:, 0], expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.array(state.values())[:, 0], expected, rtol=0, atol=1e-15)
    diag = probe.wait_diag('plant', lambda d: d.get('finished') == 'true', 'finished')
    assert {k: diag.get(k) for k in (
        'dropped/theta/non_finite', 'dropped/theta/wrong_length',
        'dropped/theta/old_or_repeated', 'dropped/theta/unexpected_step', 'steps')} == {
        'dropped/theta/non_finite': '2', 'dropped/theta/wrong_length': '1',
        'dropped/theta/old_or_repeated': '2', 'dropped/theta/unexpected_step': '1',
        'steps': str(last + 1)}


def test_closed_loop_survives_garbage_on_every_topic(nodes, probe, tmp_path):
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario())
    rng = np.random.default_rng(11)
    garbage = [[NAN], [INF], [-INF], [], [1.0, 2.0], [NAN, 1.0]]
    burst = 30
    for topic, name in (('y', 'y'), ('theta', 'theta'), ('gradient', 'theta')):
        pub = probe.publisher(topic)
        for _ in range(burst):
            k = int(rng.integers(0, 300))
            pub.publish(msg(k, garbage[int(rng.integers(len(garbage)))], name))
    streams = {t: probe.listen(t) for t in ('y', 'theta', 'theta_hat', 'gradient')}
    state = probe.listen('plant_state')
    start_loop(nodes, probe, path)
    probe.wait_for(lambda: state.final is not None, 'the last step')
    probe.wait_for(lambda: streams['theta_hat'].count() == 300, 'every theta_hat')
    assert_all_finite(streams['theta_hat'])
    assert all(len(v) == 1 for _, v, _ in streams['theta_hat'].messages)
    th = np.array(streams['theta_hat'].values())[:, 0]
    assert abs(th[-1] - 0.5) < 0.02                                 # converged anyway
    reasons = ('non_finite', 'wrong_length')
    for node, topic in (('estimator', 'y'), ('estimator', 'theta'), ('plant', 'theta'),
                        ('controller', 'gradient')):
        # (the latest /diagnostics can predate the last step: wait for the count to arrive)
        diag = probe.wait_diag(node, lambda d: int(d.get(f'received/{topic}', 0)) >=
                               burst + 300 - 1, f'every {topic} received')
        assert sum(int(diag.get(f'dropped/{topic}/{r}', 0)) for r in reasons) == burst, diag


# -- (2) bounds, rate limit, covariance -------------------------------------------------
def test_bounds_rate_limit_and_covariance_bound_hold(nodes, probe, tmp_path):
    cov_max = 200.0
    sections = quadratic_scenario(
        u_star=1.0, duration=2.0,
        estimator_params={'model': 'linear', 'forgetting': 20.0, 'initial_covariance': 100.0,
                          'covariance_max': cov_max},
        controller={'theta_max': [0.6], 'rate_limit': 0.5})
    path = write_scenario(tmp_path / 'bounds.yaml', sections)
    theta_hat, state = probe.listen('theta_hat'), probe.listen('plant_state')
    start_loop(nodes, probe, path)
    probe.wait_for(lambda: state.final is not None and theta_hat.count() == 200,
                   'the last step')
    th = np.array(theta_hat.values())[:, 0]
    step = np.diff(th)
    assert th.max() <= 0.6 and th[-1] == 0.6                        # bound holds and acts
    assert np.all(np.abs(step) <= 0.5 * T + 1e-12)                  # rate limit holds
    assert np.sum(np.isclose(step, 0.5 * T, rtol=0, atol=1e-12)) > 60   # ... and acts
    np.testing.assert_allclose(th, simulate(path).theta_hat[:, 0], rtol=0, atol=1e-9)
    ctl = probe.wait_diag('controller', lambda d: d.get('step') == '199', 'the last step')
    assert ctl['saturated'] == '1'
    assert int(ctl['saturation_count']) > 0 and int(ctl['rate_limited_count']) > 60
    est = probe.wait_diag('estimator', lambda d: 'covariance_trace_peak' in d and int(
        d.get('updates', 0)) == 200, 'all updates')
    peak = float(est['covariance_trace_peak'])
    assert 100.0 < peak <= cov_max * (1 + 1e-6)                     # bounded (unbounded: 6e3)
    assert int(est['forgetting_suspended_steps']) > 0
    for key in ('covariance_trace', 'covariance_max_eig', 'excitation_phi_norm'):
        assert math.isfinite(float(est[key])), key
    assert float(est['excitation_phi_norm']) > 0


# -- (3) staleness in real time ---------------------------------------------------------
def test_realtime_stale_gradient_holds_theta_hat_and_resumes(nodes, probe, tmp_path):
    sections = quadratic_scenario(duration=0.0, common={'rate': 100.0, 'stale_timeout': 0.2})
    path = write_scenario(tmp_path / 'rt.yaml', sections)
    theta_hat = probe.listen('theta_hat', mode='realtime')
    procs, cmds = start_loop(nodes, probe, path, mode='realtime')
    probe.wait_for(lambda: theta_hat.count() > 10 and theta_hat.last()[0] > 0.05,
                   'theta_hat climbing')
    probe.wait_diag('controller', lambda d: d.get('gradient_stale') == 'false', 'fresh')
    procs['estimator'].send_signal(signal.SIGKILL)                  # a crash
    procs['estimator'].wait(timeout=TIMEOUT)
    probe.processes = [procs['plant'], procs['controller']]
    probe.wait_diag('controller', lambda d: d.get('gradient_stale') == 'true', 'stale')
    since = probe.diagnostics_stamp('controller')
    values = probe.wait_for(lambda: (lambda v: v if len(v) >= 30 else None)(
        [vals[0] for ns, vals, _ in list(theta_hat.messages) if ns > since]),
        '30 theta_hat after the stale report')
    assert len(set(values)) == 1, values[:5]                        # held, not integrated
    held = values[0]
    assert int(probe.diagnostics_of('controller')['stale_gradient_ticks']) > 0
    nodes.start('estimator_2', cmds['estimator'])
    probe.wait_for(lambda: theta_hat.last()[0] != held, 'theta_hat moving again')
    probe.wait_diag('controller', lambda d: d.get('gradient_stale') == 'false', 'fresh')
    assert all(math.isfinite(v[0]) for _, v, _ in theta_hat.messages)


# -- (4) restarts in lockstep -----------------------------------------------------------
class Relay:
    """Forward a topic to ``<topic>_relay`` from the probe, holding it from one step on."""

    def __init__(self, probe, topic, hold_from):
        self.lock = threading.Lock()
        self.held, self.holding, self.hold_from = [], True, hold_from * STEP_NS
        self.pub = probe.publisher(f'{topic}_relay')
        self.stream = probe.listen(topic, on_message=self.forward)

    def forward(self, ns, values, m):
        with self.lock:
            if self.holding and ns >= self.hold_from:
                self.held.append(m)
                return
        self.pub.publish(m)

    def release(self):
        with self.lock:
            self.holding = False
            for m in self.held:
                self.pub.publish(m)


@pytest.mark.parametrize('victim, relayed, into', [('estimator', 'gradient', 'controller'),
                                                   ('plant', 'theta', 'plant'),
                                                   ('controller', 'theta', 'plant')])
def test_lockstep_node_restarted_mid_run_catches_up(victim, relayed, into, nodes, probe,
                                                    tmp_path):
    """
    Kill a node at step 100 (SIGKILL), start it again: the run ends as if nothing happened.

    The probe relays one topic of the loop and holds it from step 100 on, so the kill lands
    at exactly that step however fast the loop runs.
    """
    sections = quadratic_scenario(noise_sigma=0.01, seed=5, duration=8.0)
    path = write_scenario(tmp_path / 'restart.yaml', sections)
    relay = Relay(probe, relayed, 100)
    streams = {t: probe.listen(t) for t in ('y', 'theta', 'theta_hat', 'gradient',
                                            'plant_state') if t != relayed}
    streams[relayed] = relay.stream
    procs, cmds = start_loop(nodes, probe, path,
                             remaps={into: [f'{relayed}:={relayed}_relay']})
    probe.wait_for(lambda: relay.held, f'{relayed} of step 100 held')
    procs[victim].send_signal(signal.SIGKILL)
    procs[victim].wait(timeout=TIMEOUT)
    assert streams['plant_state'].final is None
    probe.processes = [p for n, p in procs.items() if n != victim]
    probe.processes.append(nodes.start(f'{victim}_2', cmds[victim]))
    relay.release()
    steps = 800
    probe.wait_for(lambda: all(s.count() == steps for s in streams.values()), 'every step')
    assert_all_finite(*streams.values())
    assert_consistent(*streams.values())
    offline = simulate(path)                                        # as if nothing happened
    for topic, ref in (('theta_hat', offline.theta_hat), ('theta', offline.theta),
                       ('gradient', offline.gradient), ('y', offline.y[:, None])):
        np.testing.assert_allclose(np.array(streams[topic].values()), ref, rtol=0,
                                   atol=1e-9, err_msg=topic)
    th = np.array(streams['theta_hat'].values())[:, 0]
    assert abs(th[-1] - 0.5) < 0.05
    if victim == 'estimator':                                       # replayed from step 0
        probe.wait_diag('estimator', lambda d: d.get('updates') == str(steps), 'all updates')
    elif victim == 'controller':                # the history from step 0: nothing adopted
        diag = probe.wait_diag('controller', lambda d: d.get('step') == str(steps - 1),
                               'the last step')
        assert 'resumed_at_step' not in diag
    else:
        probe.wait_diag('plant', lambda d: d.get('steps') == str(steps), 'all steps')


# -- (5) shutdown -----------------------------------------------------------------------
@pytest.mark.parametrize('sig, estimator, plant', [
    (signal.SIGINT, 'rls_estimator', 'static_map_plant'),
    (signal.SIGTERM, 'demod_estimator', 'dynamic_plant')])
def test_signal_stops_busy_nodes_with_exit_0(sig, estimator, plant, nodes, probe, tmp_path):
    """Each node ends on its own (exit 0), not by the escalation to SIGKILL (no time bound)."""
    sections = quadratic_scenario(estimator, duration=0.0)
    sections['rlses_run']['plant'] = plant
    path = write_scenario(tmp_path / 'endless.yaml', sections)
    theta_hat = probe.listen('theta_hat')
    procs, _ = start_loop(nodes, probe, path)
    probe.wait_for(lambda: theta_hat.count() > 50, 'the loop running')
    for process in procs.values():
        process.send_signal(sig)
    codes = {}
    for name, process in procs.items():
        try:
            codes[name] = process.wait(timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            codes[name] = f'still running after {TIMEOUT} s'
    assert codes == {'plant': 0, 'estimator': 0, 'controller': 0}


def test_sigterm_stops_idle_nodes_with_exit_0(nodes, probe, tmp_path):
    path = write_scenario(tmp_path / 'idle.yaml', quadratic_scenario())
    wheel = dict(quadratic_scenario())
    wheel['/**'] = dict(wheel['/**'], theta0=[0.1])
    wheel['plant'] = {'duration': 3.0}                 # (the wheel has no map parameters)
    wheel_path = write_scenario(tmp_path / 'wheel.yaml', wheel)
    procs = {'controller': nodes.start('controller', node_argv(
                 'es_controller', 'controller', path, params={'wait_for_subscribers': 5})),
             'plant': nodes.start('plant', node_argv('abs_wheel_plant', 'plant', wheel_path))}
    probe.processes = list(procs.values())
    for name in procs:
        probe.wait_diag(name, lambda d: True, 'up')
    for process in procs.values():
        process.send_signal(signal.SIGTERM)
    for process in procs.values():
        assert process.wait(timeout=TIMEOUT) == 0


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_to_rlses_run_stops_every_node(sig, nodes, probe, tmp_path):
    path = write_scenario(tmp_path / 'endless.yaml', quadratic_scenario(duration=0.0))
    theta_hat = probe.listen('/sig/theta_hat')            # the run's namespace
    run = nodes.start('rlses', find_executable('rlses') + [
        'run', path, '--no-record', '--quiet', '--json', '--namespace', '/sig',
        '--domain-id', os.environ['ROS_DOMAIN_ID']])
    probe.processes = [run]
    probe.wait_for(lambda: theta_hat.count() > 50, 'the loop running')
    children = descendants(run.pid)
    assert len(children) == 3, children                   # plant, estimator, controller
    run.send_signal(sig)
    assert run.wait(timeout=TIMEOUT) == 128 + sig         # (raises if still running)
    assert not [pid for pid in children if alive(pid)]
    text = (tmp_path / 'logs' / 'rlses.log').read_text()
    summary, end = json.JSONDecoder().raw_decode(text[text.index('{'):])
    assert summary['exit_codes'] == {'plant': 0, 'estimator': 0, 'controller': 0}
    assert f'stopped by {signal.Signals(sig).name}' in text[text.index('{') + end:]
    assert summary['steps'] > 50


# -- (6) parameters ---------------------------------------------------------------------
@pytest.mark.parametrize('executable, node, param, value, words', [
    ('demod_estimator', 'estimator', 'highpass_frequency', '0.0', ['0.0', 'must be > 0']),
    ('dynamic_plant', 'plant', 'tau', '-1.0', ['-1.0', 'must be > 0']),
    ('abs_wheel_plant', 'plant', 'road', 'ice', ["'ice'", "one of 'dry'"]),
    ('es_controller', 'controller', 'gain', '.nan', ['nan', 'finite']),
    ('es_controller', 'controller', 'theta0', '[0.0, .inf]', ['inf', 'finite']),
    ('rls_estimator', 'estimator', 'sample_time', '2.0', ['2.0', '<= 1']),
    ('static_map_plant', 'plant', 'executor', 'threads', ["'threads'", "one of 'events'"]),
    ('static_map_plant', 'plant', 'start_gate', "['y']", ["'y'", "'TOPIC:N'"]),
    ('es_controller', 'controller', 'start_gate', "['gradient:1']",
     ["'gradient'", 'a topic this node publishes', "'/theta'"]),
])
def test_bad_parameter_at_start_exits_2_with_one_line(executable, node, param, value, words,
                                                      spawn_piped, tmp_path):
    path = write_scenario(tmp_path / 'ok.yaml', {'/**': quadratic_scenario()['/**']})
    process = spawn_piped(node, node_argv(executable, node, path, params={param: value}))
    out, err = process.communicate(timeout=TIMEOUT)
    lines = [line for line in err.decode().splitlines() if line.strip()]
    assert process.returncode == 2, (out, err)
    assert len(lines) == 1, lines
    for word in [f'{node}.{param}'] + words:
        assert word in lines[0], (word, lines[0])


CODE = "__import__('os').system('touch {}')"


def test_nothing_evaluates_code_from_parameters_or_messages(nodes, probe, spawn_piped,
                                                            tmp_path):
    mark = tmp_path / 'MARK'
    code = CODE.format(mark)
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario())
    bare = write_scenario(tmp_path / 'bare.yaml', {'/**': quadratic_scenario()['/**']})
    rlses = find_executable('rlses')
    evil = tmp_path / 'evil.yaml'
    evil.write_text('plant:\n  ros__parameters:\n    map: !!python/object/apply:os.system '
                    f"['touch {mark}']\n")
    runs = [spawn_piped('set', rlses + ['run', path, '--no-record', '--quiet',
                                        '--set', f'controller.gain={code}']),
            spawn_piped('yaml', rlses + ['run', path, '--no-record', '--quiet', '--set',
                                         'plant.map=!!python/object/apply:os.system '
                                         f"['touch {mark}']"]),
            spawn_piped('file', rlses + ['run', str(evil), '--no-record', '--quiet']),
            spawn_piped('plant', node_argv('static_map_plant', 'plant', bare,
                                           params={'map': f'"{code}"'}))]
    estimator = nodes.start('estimator', node_argv('rls_estimator', 'estimator', path))
    probe.processes = [estimator]
    results = [(p.name, p.wait(timeout=TIMEOUT), p.stderr.read().decode()) for p in runs]
    for name, code_, err in results:
        assert code_ == 2, (name, err)
    assert 'controller.gain' in results[0][2] and 'plant.map' in results[3][2]
    # at run time: a string parameter and messages that carry code
    (res,) = probe.set_parameters('estimator', regressor=code)
    assert not res.successful and 'estimator.regressor' in res.reason
    (res,) = probe.set_parameters('estimator', sample_time=0.02)     # read-only
    assert not res.successful and 'sample_time' in res.reason
    assert probe.get_parameters('estimator', 'regressor', 'sample_time') == ['filtered', T]
    pubs = {t: probe.publisher(t) for t in ('y', 'theta', 'dither')}
    dither = build('es_controller', node_params(quadratic_scenario(), 'controller',
                                                'es_controller')).dither

    def send(k):
        pubs['theta'].publish(joint_state(k * STEP_NS, [code], [0.1], code))
        sample = dither_message(k, dither)
        sample.name, sample.header.frame_id = [code], code
        pubs['dither'].publish(sample)
        pubs['y'].publish(joint_state(k * STEP_NS, [code], [0.0], code))

    gradient = probe.listen('gradient', on_message=lambda ns, v, m: ns < 2 * STEP_NS and send(
        ns // STEP_NS + 1))
    send(0)
    probe.wait_for(lambda: gradient.count() == 3, 'the three gradients')
    assert probe.wait_diag('estimator', lambda d: d.get('updates') == '3', 'updates')
    assert not mark.exists()

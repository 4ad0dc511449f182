"""
Outsiders in a run's domain and namespace cannot steer it or freeze it without a word.

Each test runs ``rlses run`` (or the nodes) as real processes next to a rogue process
(``rogue_node.py``) or a probe that publishes where it should not, and fails without the
guard it names: the run's tag on every sample (steering, pre-sent stamps), keep-all
readers (a flood that would push the genuine sample out), the stall detector, the held
output of the estimator, and the restart of a controller at the loop's step.
"""

import json
import math
import os
from pathlib import Path
import signal
import sys

from conftest import (descendants, dither_message, node_argv, quadratic_scenario, STEP_NS, T,
                      TIMEOUT, write_scenario)
import numpy as np
import pytest
from rlses_ros.core.registry import build, resolve_params
from rlses_ros.core.simulator import simulate
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.estimator import LEAD
from rlses_ros.nodes.messages import joint_state
from rlses_ros.records.arrays import run_data
from rlses_ros.records.reader import read_run
from rlses_ros.tools.procs import find_executable

pytestmark = pytest.mark.ros

ROGUE = str(Path(__file__).with_name('rogue_node.py'))


def run_with_rogue(nodes, spawn_piped, ros_env, tmp_path, mode, count=0, realtime=False,
                   duration=20.0, stall_timeout=10.0, timeout=TIMEOUT * 5):
    """Run a scalar run in /victim next to a rogue; return (code, summary, stderr, path)."""
    path = write_scenario(tmp_path / 'victim.yaml', quadratic_scenario(
        noise_sigma=0.01, duration=duration,
        common={'rate': 100.0, 'stall_timeout': stall_timeout}))
    rogue = nodes.start('rogue', [sys.executable, ROGUE, '/victim', mode, str(count)])
    run = spawn_piped('rlses', find_executable('rlses') + [
        'run', path, '--namespace', '/victim', '--quiet', '--json', '-o',
        str(tmp_path / 'victim.mcap'), '--domain-id', ros_env['ROS_DOMAIN_ID']] + (
            ['--realtime'] if realtime else []))
    out, err = run.communicate(timeout=timeout)
    assert rogue.poll() is None, (tmp_path / 'logs' / 'rogue.log').read_text()
    summary = json.loads(out) if run.returncode == 0 else {}
    return run.returncode, summary, err.decode(), path


def assert_as_offline(tmp_path, path):
    """Check that the run's record holds exactly the offline run of its scenario."""
    record = run_data(read_run(str(tmp_path / 'victim.mcap')))
    offline = simulate(path)
    assert len(record) == len(offline.t)
    np.testing.assert_allclose(record.theta_hat, offline.theta_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(record.y, offline.y, rtol=0, atol=1e-9)


# -- (2) only the run's publishers count -----------------------------------------------------
def test_a_process_answering_every_theta_on_gradient_does_not_steer_the_run(
        nodes, spawn_piped, ros_env, tmp_path):
    code, summary, err, path = run_with_rogue(nodes, spawn_piped, ros_env, tmp_path, 'steer')
    assert code == 0, err
    assert_as_offline(tmp_path, path)                        # (untagged: theta_hat -> 0.9)
    foreign = summary['foreign_publishers']
    assert 'node /victim/rogue' in foreign['gradient'], foreign
    assert 'foreign samples dropped by controller' in foreign['gradient'], foreign


def test_a_real_time_run_is_not_steered_either(nodes, spawn_piped, ros_env, tmp_path):
    """Real time: the controller takes the newest gradient, and the rogue's come fastest."""
    code, summary, err, _ = run_with_rogue(nodes, spawn_piped, ros_env, tmp_path, 'steer',
                                           realtime=True, duration=6.0)
    assert code == 0, err
    assert abs(summary['theta_hat_final'][0] - 0.5) < 0.2, summary      # (steered: 0.9)
    assert 'foreign samples dropped by controller' in summary['foreign_publishers'][
        'gradient']


def test_pre_sent_future_stamps_take_no_slot_of_the_run(nodes, spawn_piped, ros_env,
                                                        tmp_path):
    code, summary, err, path = run_with_rogue(nodes, spawn_piped, ros_env, tmp_path,
                                              'future', count=2000)
    assert code == 0, err
    assert_as_offline(tmp_path, path)
    assert 'dropped by estimator' in summary['foreign_publishers']['y']


def test_a_flood_slows_the_loop_but_cannot_freeze_or_bend_it(nodes, spawn_piped, ros_env,
                                                             tmp_path):
    """
    Publish NaN and off-grid y as fast as a process can, for many steps.

    With readers that keep the last 2000 samples the flood pushes the genuine y of the
    current step out of the estimator's queue and the loop stops for good.  The nodes' stall
    timeout is 120 s instead of 10: how long the loop waits behind the flood depends on the
    machine's load (two busy loops beside the test: > 10 s), a loop stopped for good still
    ends the run (exit 1) well within the run's bound (and this test's: 4 min under load 9).
    """
    code, summary, err, path = run_with_rogue(nodes, spawn_piped, ros_env, tmp_path, 'flood',
                                              count=150_000, stall_timeout=120.0,
                                              timeout=TIMEOUT * 10)
    assert code == 0, err
    assert_as_offline(tmp_path, path)
    assert 'dropped by estimator' in summary['foreign_publishers']['y']


def test_stamps_far_ahead_are_dropped_before_they_are_buffered(nodes, probe, tmp_path):
    """A node without a run key (started by hand): far-future stamps take no buffer."""
    sections = quadratic_scenario()
    path = write_scenario(tmp_path / 'est.yaml', sections)
    pubs = {t: probe.publisher(t) for t in ('y', 'theta', 'dither')}
    dither = build('es_controller', resolve_params('es_controller', dict(
        sections['/**'], **sections['controller']), 'controller')).dither
    gradient = probe.listen('gradient')
    probe.processes = [nodes.start('estimator', node_argv('rls_estimator', 'estimator',
                                                          path))]
    probe.wait_for(lambda: pubs['y'].get_subscription_count(), 'the estimator')
    for k in range(LEAD + 1, LEAD + 501):            # ahead of the loop's first step (0)
        pubs['y'].publish(joint_state(k * STEP_NS, ['y'], [9.0]))
    pubs['dither'].publish(dither_message(0, dither))
    pubs['theta'].publish(joint_state(0, ['theta_0'], [0.1]))
    for k in range(LEAD + 501, LEAD + 1001):         # ahead of it once it is known
        pubs['y'].publish(joint_state(k * STEP_NS, ['y'], [9.0]))
    pubs['y'].publish(joint_state(0, ['y'], [-0.16]))
    probe.wait_for(lambda: gradient.count() == 1, 'the gradient of step 0')
    diag = probe.wait_diag('estimator', lambda d: int(d.get('dropped/y/far_ahead', 0)) == 1000,
                           'every far-ahead y dropped')
    assert 'dropped/y/buffer_full' not in diag


# -- (3) a loop that cannot freeze silently ----------------------------------------------------
@pytest.mark.parametrize('stopped', [('rls_estimator',),
                                     ('rls_estimator', 'es_controller', 'static_map_plant')])
def test_a_stalled_loop_ends_the_run_naming_the_stalled_node(stopped, nodes, probe,
                                                             spawn_piped, ros_env, tmp_path):
    """
    Stop the estimator: the run ends with exit 1 naming it.

    Alone, the other nodes' stall detectors report it (or the run's own watch does, first);
    with every node stopped nothing reports, and the run's watch (no new step) alone ends it.
    """
    path = write_scenario(tmp_path / 'endless.yaml', quadratic_scenario(
        duration=0.0, common={'stall_timeout': 2.0}))
    theta_hat = probe.listen('/st/theta_hat')
    run = spawn_piped('rlses', find_executable('rlses') + [
        'run', path, '--namespace', '/st', '--quiet', '--no-record',
        '--domain-id', ros_env['ROS_DOMAIN_ID']])
    probe.wait_for(lambda: theta_hat.count() > 50, 'the loop running')
    pids = {name: [pid for pid in descendants(run.pid)
                   if name in Path(f'/proc/{pid}/cmdline').read_text()] for name in stopped}
    assert all(len(p) == 1 for p in pids.values()), pids
    for (pid,) in pids.values():
        os.kill(pid, signal.SIGSTOP)              # (SIGKILL at the end still ends it)
    out, err = run.communicate(timeout=TIMEOUT)
    lines = err.decode().strip().splitlines()
    assert run.returncode == 1 and len(lines) == 1, err
    assert 'is stalled' in lines[0], lines
    if len(stopped) == 1:
        assert 'estimator is stalled' in lines[0], lines
        assert 'reports ERROR: stalled' in lines[0] or 'no new step' in lines[0], lines
    else:
        assert 'no new step' in lines[0], lines


def test_a_recorder_that_stands_still_fails_the_run_instead_of_a_short_record(
        nodes, probe, spawn_piped, ros_env, tmp_path):
    """Stop the recorder mid-run: the run ends with exit 1 naming what the record lacks."""
    path = write_scenario(tmp_path / 'quad.yaml', quadratic_scenario(duration=10.0))
    theta_hat = probe.listen('/rec/theta_hat')
    run = spawn_piped('rlses', find_executable('rlses') + [
        'run', path, '--namespace', '/rec', '--quiet', '-o', str(tmp_path / 'short.mcap'),
        '--domain-id', ros_env['ROS_DOMAIN_ID']])
    probe.wait_for(lambda: theta_hat.count() > 50, 'the loop running')
    (recorder,) = [pid for pid in descendants(run.pid)
                   if 'mcap_recorder' in Path(f'/proc/{pid}/cmdline').read_text()]
    os.kill(recorder, signal.SIGSTOP)             # (the run's SIGKILL at the end still ends it)
    out, err = run.communicate(timeout=TIMEOUT * 3)
    lines = err.decode().strip().splitlines()
    assert run.returncode == 1 and len(lines) == 1, err
    assert 'the record is incomplete' in lines[0] and '/1000' in lines[0], lines
    assert theta_hat.count() == 1000                        # the loop itself ran to its end


def test_every_loop_node_reports_its_own_stall_and_its_recovery(nodes, probe, tmp_path):
    """
    The stall detector of each node, without ``rlses run``: stop the estimator.

    The controller (waiting for a gradient) and the plant (waiting for theta) each report
    ERROR ``stalled`` on /diagnostics, naming what they wait for; once the estimator goes
    on, both report the loop moving again (the stall counted, no longer current).
    """
    from conftest import start_loop
    path = write_scenario(tmp_path / 'endless.yaml', quadratic_scenario(
        duration=0.0, common={'stall_timeout': 1.0}))
    state = probe.listen('plant_state')
    procs, _ = start_loop(nodes, probe, path)
    probe.wait_for(lambda: state.count() > 50, 'the loop running')
    procs['estimator'].send_signal(signal.SIGSTOP)
    try:
        controller = probe.wait_diag('controller', lambda d: 'stalled' in d, 'a stall')
        plant = probe.wait_diag('plant', lambda d: 'stalled' in d, 'a stall')
        assert 'waiting for the gradient of t =' in controller['stalled'], controller
        assert 'waiting for theta of t =' in plant['stalled'], plant
        assert probe.level_of('controller') == 2 and probe.level_of('plant') == 2
    finally:
        procs['estimator'].send_signal(signal.SIGCONT)
    steps = state.count()
    probe.wait_for(lambda: state.count() > steps + 50, 'the loop moving again')
    for node in ('controller', 'plant'):
        diag = probe.wait_diag(node, lambda d: 'stalled' not in d, 'the stall over')
        assert diag['stall_count'] == '1', (node, diag)
        assert probe.level_of(node) < 2, node


def test_the_estimator_holds_its_last_output_on_a_dropped_input(nodes, probe, tmp_path):
    """Newton output: a NaN y holds the published step (position and velocity)."""
    sections = quadratic_scenario(estimator_params={'output': 'newton', 'trust_radius': 4.0})
    path = write_scenario(tmp_path / 'newton.yaml', sections)
    last = 30
    theta = [0.3 + 0.002 * k + 0.05 * math.sin(30.0 * k * T) for k in range(last + 1)]
    y = [-(th - 0.5) ** 2 for th in theta]
    y[15] = math.nan
    pubs = {t: probe.publisher(t) for t in ('y', 'theta', 'dither')}
    dither = build('es_controller', resolve_params('es_controller', dict(
        sections['/**'], **sections['controller']), 'controller')).dither

    def send(k):
        pubs['theta'].publish(joint_state(k * STEP_NS, ['theta_0'], [theta[k]]))
        pubs['dither'].publish(dither_message(k, dither))
        pubs['y'].publish(joint_state(k * STEP_NS, ['y'], [y[k]],
                                      FINAL_FRAME if k == last else ''))

    gradient = probe.listen('gradient', on_message=lambda ns, v, m: ns // STEP_NS < last and
                            send(ns // STEP_NS + 1))
    probe.processes = [nodes.start('estimator', node_argv('rls_estimator', 'estimator',
                                                          path))]
    send(0)
    probe.wait_for(lambda: gradient.final is not None, 'the final gradient')
    over = dict(sections['/**'], **sections['estimator'])
    core = build('rls_estimator', resolve_params('rls_estimator', over, 'estimator'))
    expected, raw = [], []
    for k in range(last + 1):
        if k != 15:
            core.update(k * T, y[k], theta[k], dither.sample(k * T))
        expected.append(core.output.copy())
        raw.append(core.gradient.copy())
    got = np.array(gradient.values())
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-12)
    assert got[15, 0] == got[14, 0]                          # held: the last output ...
    assert abs(raw[14][0] - got[15, 0]) > 1e-3               # ... not the raw gradient


def test_a_controller_restarted_after_the_history_resumes_at_the_loops_step(
        nodes, probe, tmp_path):
    """
    Kill the controller at step 2100 of 2500 (its gradient history then starts at step 100).

    A controller that started at step 0 again would publish theta_0 (old for the plant) and
    drop the history as ``unexpected_step``: the loop would stop for good.
    """
    from test_hardening import Relay
    from conftest import start_loop
    steps, kill_at = 2500, 2100
    path = write_scenario(tmp_path / 'long.yaml', quadratic_scenario(duration=steps * T))
    relay = Relay(probe, 'theta', kill_at)
    state = probe.listen('plant_state')
    procs, cmds = start_loop(nodes, probe, path, remaps={'plant': ['theta:=theta_relay']})
    probe.wait_for(lambda: relay.held, f'theta of step {kill_at} held')
    procs['controller'].send_signal(signal.SIGKILL)
    procs['controller'].wait(timeout=TIMEOUT)
    probe.processes = [procs['plant'], procs['estimator'],
                       nodes.start('controller_2', cmds['controller'])]
    relay.release()
    probe.wait_for(lambda: state.count() == steps and state.final is not None,
                   'every step to the end')
    diag = probe.wait_diag('controller', lambda d: d.get('step') == str(steps - 1),
                           'the restarted controller at the last step')
    resumed = int(diag['resumed_at_step'])       # the oldest gradient kept (about 2000 back)
    assert kill_at - 2000 <= resumed <= kill_at - 1000, resumed
    assert all(math.isfinite(v[0]) for v in state.values())


def test_a_restarted_controller_whose_readers_match_late_sends_no_second_step_0(
        nodes, probe, tmp_path):
    """
    The history of ``gradient`` reaches a restarted controller before its readers match.

    Its step 0 (held by ``wait_for_subscribers``) must then not go out: it would carry the
    theta_hat of the step it caught up to, stamped 0 (seen once under load).  The probe
    adds the missing reader only once the controller has integrated the history.
    """
    from test_hardening import assert_consistent, Relay
    from conftest import start_loop
    sections = quadratic_scenario(noise_sigma=0.01, seed=5, duration=8.0)
    path = write_scenario(tmp_path / 'restart.yaml', sections)
    relay = Relay(probe, 'theta', 100)
    procs, cmds = start_loop(nodes, probe, path, remaps={'plant': ['theta:=theta_relay']})
    probe.wait_for(lambda: relay.held, 'theta of step 100 held')
    procs['controller'].send_signal(signal.SIGKILL)
    procs['controller'].wait(timeout=TIMEOUT)
    first = len(relay.stream.messages)
    late = list(cmds['controller'])             # its readers now + one more (the probe's)
    params = late.index('--params-file', late.index('--params-file') + 1) + 1
    text = Path(late[params]).read_text()
    assert 'wait_for_subscribers: 2' in text, text
    Path(late[params]).write_text(text.replace('wait_for_subscribers: 2',
                                               'wait_for_subscribers: 3'))
    probe.processes = [procs['plant'], procs['estimator'], nodes.start('controller_2', late)]
    probe.wait_diag('controller', lambda d: d.get('started') == 'false' and   # (the new one)
                    int(d.get('step', 0)) >= 99, 'the history taken, step 0 still held')
    extra = probe.listen('theta')                              # the second reader of theta
    probe.wait_diag('controller', lambda d: d.get('started') == 'true', 'step 0 settled')
    relay.release()
    state = probe.listen('plant_state')
    probe.wait_for(lambda: state.final is not None, 'the run to its end')
    again = [(ns, v) for ns, v, _ in relay.stream.messages[first:] if ns == 0]
    assert all(v == relay.stream.by_stamp[0] for _, v in again), again
    assert_consistent(relay.stream, extra)
    np.testing.assert_allclose(np.array(relay.stream.values()), simulate(path).theta,
                               rtol=0, atol=1e-9)

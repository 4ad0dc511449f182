"""
Real time: one source of the dither, records on the run's time line, an end at the last step.

The runs are real-time loops of node processes on the wall clock (scalar quadratic map,
maximum 0 at u_star = 0.5 from theta0 = 0, see conftest.py), each in its own ROS domain.
Nothing here depends on how fast the machine is: the assertions are about where theta_hat
goes, what the record holds and in which order, never about rates or latencies.
"""

import csv
import datetime
import json
import math

from conftest import quadratic_scenario, TIMEOUT, write_scenario
import numpy as np
import pytest
from rlses_ros.analysis.export import export_main
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.seal import frame_of
from rlses_ros.records.arrays import run_data
from rlses_ros.records.reader import read_run
from rlses_ros.tools.plan import node_commands
from rlses_ros.tools.procs import find_executable

pytestmark = pytest.mark.ros

U_STAR = 0.5


def realtime_scenario(tmp_path, estimator, duration=3.0, phase=None):
    """Write a 100 Hz real-time scenario; ``phase``: a dither phase of the controller only."""
    controller = {'dither_phase': [phase]} if phase is not None else None
    sections = quadratic_scenario(estimator, duration=duration, controller=controller,
                                  common={'rate': 100.0})
    return write_scenario(tmp_path / f'rt_{estimator}.yaml', sections)


@pytest.mark.parametrize('estimator', ['rls_estimator', 'demod_estimator'])
@pytest.mark.parametrize('phase, order', [
    (0.0, ('controller', 'estimator', 'plant')),
    (math.pi, ('plant', 'estimator', 'controller')),
])
def test_realtime_converges_whatever_the_dither_phase_and_start_order(
        estimator, phase, order, nodes, probe, tmp_path):
    """
    The estimator takes the dither from the controller, so no start time or clock matters.

    The nodes start one after another (each once the one before reports on /diagnostics),
    so the controller's dither clock starts seconds after or before the estimator's own.
    With the dither phase pi, which only the controller knows, an estimator that evaluated
    a dither of its own (on its clock, from its parameters) would demodulate with the
    opposite sign and drive theta_hat away from u_star.
    """
    path = realtime_scenario(tmp_path, estimator, phase=phase)
    # watch: the controller's first theta_hat waits for the probe's reader too (volatile)
    cmds, _, _ = node_commands(load_scenario(path), 'realtime', workdir=str(tmp_path),
                               watch=('theta_hat',))
    theta_hat = probe.listen('theta_hat', mode='realtime')
    for name in order:
        probe.processes.append(nodes.start(name, cmds[name]))
        probe.wait_diag(name, lambda d: True, f'{name} running')
    probe.wait_for(lambda: theta_hat.final is not None, "the controller's final theta_hat",
                   timeout=TIMEOUT + 10)
    final = theta_hat.by_stamp[theta_hat.final][0]
    assert abs(final - U_STAR) < 0.05, final                 # a wrong sign goes below 0
    values = [v[0] for _, v, _ in theta_hat.messages]
    assert values[0] == pytest.approx(0.0, abs=0.02)
    assert min(values) > -0.05, min(values)                  # never the wrong way
    est = probe.wait_diag('estimator', lambda d: int(d.get('updates', 0)) > 0, 'updates')
    assert 'dropped/dither/non_finite' not in est and 'dropped/dither/wrong_length' not in est


def test_realtime_record_counts_from_the_first_plant_step_and_ends_at_the_last(
        ros_env, spawn_piped, tmp_path):
    """
    `rlses run --realtime`: one row per plant step from t = 0; it prints what it recorded.

    The controller stops at the plant's last step: its last theta_hat in the record is the
    one stamped with that step and marked 'final', and it equals the row of the last step,
    the controller's own final state and the printed final theta_hat.
    """
    path = realtime_scenario(tmp_path, 'demod_estimator', duration=2.0)
    record = tmp_path / 'rt.mcap'
    argv = find_executable('rlses') + [
        'run', path, '--realtime', '-o', str(record), '--json', '--quiet',
        '--domain-id', ros_env['ROS_DOMAIN_ID']]
    proc = spawn_piped('rlses', argv)
    out, err = proc.communicate(timeout=4 * TIMEOUT)
    assert proc.returncode == 0, err.decode()[-3000:]
    summary = json.loads(out)
    run = read_run(str(record))
    data = run_data(run)
    state = run.find_topic('plant_state')
    assert len(data) == run.count('plant_state') == summary['steps'] > 10
    assert data.t[0] == 0.0 and np.all(np.diff(data.t) > 0)
    assert data.t[-1] >= 2.0                                 # the plant ends at duration
    assert data.stamps[0] == int(run.run_info['first_step_stamp_ns']) > 1e18   # wall clock
    start = datetime.datetime.fromisoformat(run.run_info['wall_clock_start'])
    assert start.timestamp() == pytest.approx(data.stamps[0] / 1e9, abs=1e-6)
    last_stamp = int(run.log_times[state][-1])
    assert frame_of(run.messages[state][-1].header.frame_id) == FINAL_FRAME

    theta_hat = run.find_topic('theta_hat')
    last = run.messages[theta_hat][-1]                       # the last one received
    assert frame_of(last.header.frame_id) == FINAL_FRAME
    assert int(run.log_times[theta_hat][-1]) == last_stamp
    assert summary['theta_hat_final'] == [last.position[0]] == data.theta_hat[-1].tolist()
    controller = [s for m in run.messages[run.find_topic('/diagnostics')] for s in m.status
                  if s.name.startswith('controller')][-1]
    values = {kv.key: kv.value for kv in controller.values}
    assert values['finished'] == 'true'
    assert float(values['theta_hat'].strip('[]')) == pytest.approx(last.position[0],
                                                                   abs=1e-6)
    assert abs(last.position[0] - U_STAR) < 0.2              # on its way up

    csv_path = tmp_path / 'rt.csv'
    assert export_main([str(record), '-o', str(csv_path)]) == 0
    with open(csv_path, newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(data) and float(rows[0]['t']) == 0.0
    assert [float(r['t']) for r in rows] == data.t.tolist()

"""Through the node processes: Newton-based ES; the tracking RLS-ES (changing plant, lag test)."""

import os

from conftest import quadratic_scenario, T, TIMEOUT, write_scenario
import numpy as np
import pytest
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate
from rlses_ros.tools.run import run_scenario
import yaml

pytestmark = pytest.mark.ros

LIVE = ('y', 'theta', 'gradient')


def run_and_compare(path, ros_env, tmp_path):
    """Run a scenario through the nodes; assert it equals the offline run; return both."""
    result = run_scenario(load_scenario(path), record=False, progress=False,
                          domain_id=int(ros_env['ROS_DOMAIN_ID']),
                          log_dir=str(tmp_path / 'run_log'), timeout=TIMEOUT, live_topics=LIVE)
    assert set(result.exit_codes.values()) == {0}, result.exit_codes
    offline = simulate(path)
    a = result.arrays
    assert result.steps == len(offline.t)
    np.testing.assert_array_equal(np.round(a['t'] / T).astype(int), np.arange(len(offline.t)))
    for key, ref in (('theta_hat', offline.theta_hat), ('theta', offline.theta),
                     ('gradient', offline.gradient)):
        np.testing.assert_array_equal(a[key], ref, err_msg=key)           # bit for bit
    np.testing.assert_array_equal(a['plant_state'][:, 0], offline.y_true)
    return result, offline


def test_newton_demod_estimator_node_equals_offline(ros_env, tmp_path):
    sections = quadratic_scenario('newton_demod_estimator', duration=2.0, estimator_params={
        'highpass_frequency': 2.0, 'lowpass_frequency': 5.0, 'riccati_frequency': 2.0,
        'initial_inverse_hessian': [-0.5], 'inverse_hessian_bounds': [0.001, 10.0]})
    sections['rlses_run']['estimator'] = 'newton_demod_estimator'
    sections['controller']['gain'] = 2.0
    path = write_scenario(tmp_path / 'newton.yaml', sections)
    result, offline = run_and_compare(path, ros_env, tmp_path)
    th = offline.theta_hat[:, 0]
    assert th[-1] > th[0] + 0.03 and np.all(np.diff(th[100:]) > -1e-3)   # climbing to 0.5


def test_tracking_rls_on_a_moving_optimum_equals_offline(ros_env, tmp_path):
    """The default estimator, the optimum steps and y gets an offset: same through the nodes."""
    sections = quadratic_scenario('rls_estimator', duration=3.0, noise_sigma=0.01,
                                  estimator_params={'model': 'tracking'}, plant={
                                      'optimum_shift_kind': 'step', 'optimum_shift': [-0.2],
                                      'optimum_shift_time': 1.5, 'output_offset': 0.5,
                                      'output_offset_time': 2.0})
    path = write_scenario(tmp_path / 'tracking.yaml', sections)
    result, offline = run_and_compare(path, ros_env, tmp_path)
    state = result.arrays['plant_state']                   # y_true, theta_star_0, y_star
    np.testing.assert_array_equal(state[:, 1], offline.plant['theta_star_0'])
    np.testing.assert_array_equal(state[:, 2], offline.plant['y_star'])
    star = offline.plant['theta_star_0']
    assert star[0] == 0.5 and star[-1] == pytest.approx(0.3)
    assert abs(offline.theta_hat[-1, 0] - 0.3) < 0.05                   # follows the step


def test_tracking_rls_with_the_lag_test_retells_through_the_nodes_as_offline(ros_env, tmp_path):
    """The dynamic study behind an untold lag, lag_test on: the retell (0.73 s) as offline."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, 'config', 'dynamic_rls.yaml'), encoding='utf-8') as f:
        sections = {k: v['ros__parameters'] for k, v in yaml.safe_load(f).items()}
    sections['plant'].update(tau=0.02, duration=1.5)
    sections['estimator']['lag_test'] = True
    path = write_scenario(tmp_path / 'lag.yaml', sections)
    result, offline = run_and_compare(path, ros_env, tmp_path)
    told = simulate(path, overrides=['estimator.lag_test=false'])
    k = int(round(0.73 / T))                               # the retell's step: uphill
    np.testing.assert_array_equal(offline.gradient[:k], told.gradient[:k])
    assert offline.gradient[k, 0] > 0.01 > -0.005 > told.gradient[k, 0]

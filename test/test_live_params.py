"""
A live parameter change keeps the estimator's state (estimate, covariance, input lag).

The probe plays the plant of a dynamic scenario step by step (the real controller and RLS
estimator run as processes, in lockstep), so it can change ``forgetting`` and then
``input_lag`` of the running estimator between two exactly known steps.  The gradients the
node publishes must equal those of the core fed the same schedule with the same changes at
the same steps, continuing from its state: not those of a run without the changes, and not
those of a core rebuilt from scratch at the change.
"""

from conftest import node_argv, STEP_NS, T, write_scenario
import numpy as np
import pytest
from rlses_ros.core.registry import build, resolve_params
from rlses_ros.core.timebase import FINAL_FRAME
from rlses_ros.nodes.messages import joint_state

pytestmark = pytest.mark.ros

STEPS = 150
CHANGES = {40: {'forgetting': 0.5}, 90: {'input_lag': 0.2}}

SECTIONS = {
    '/**': {'sample_time': T, 'theta0': [0.0], 'dither_amplitude': [0.02],
            'dither_frequency': [3.0], 'diagnostics_period': 0.2},
    'rlses_run': {'plant': 'dynamic_plant', 'estimator': 'rls_estimator'},
    'plant': {'map': 'quadratic', 'u_star': [0.3], 'curvature': [100.0], 'y_star': 1.0,
              'tau': 0.1, 'noise_sigma': 0.02, 'seed': 2, 'duration': STEPS * T},
    'estimator': {'input_lag': 0.1, 'forgetting': 0.05, 'trust_radius': 2.0},
    'controller': {'gain': 10.0, 'wait_for_subscribers': 2},
}


def params(node, kind):
    """Return the parameters a node of SECTIONS runs with."""
    return resolve_params(kind, dict(SECTIONS['/**'], **SECTIONS.get(node, {})), node)


def offline(changes, keep_state=True):
    """Return the estimator outputs of the loop run with ``changes`` at their steps."""
    plant = build('dynamic_plant', params('plant', 'dynamic_plant'))
    controller = build('es_controller', params('controller', 'es_controller'))
    est_params = params('estimator', 'rls_estimator')
    estimator = build('rls_estimator', est_params)
    out = []
    for k in range(STEPS):
        t = k * T
        theta, dither = controller.output(t)
        y, _ = plant.measure(t, theta)
        plant.advance(t, theta, T)
        if k in changes:                     # what the node does in apply_parameters
            est_params = dict(est_params, **changes[k])
            new = build('rls_estimator', est_params)
            if keep_state:
                new.set_state(estimator.state())
            estimator = new
        out.append(estimator.update(t, y, theta, dither))
        controller.update(out[-1])
    return np.array(out)


def test_live_changes_of_forgetting_and_input_lag_keep_the_estimator_state(
        nodes, probe, tmp_path):
    path = write_scenario(tmp_path / 'dynamic.yaml', SECTIONS)
    theta = probe.listen('theta')
    gradient = probe.listen('gradient')
    y_pub = probe.publisher('y')
    probe.processes = [nodes.start(name, node_argv(exe, name, path)) for name, exe in (
        ('estimator', 'rls_estimator'), ('controller', 'es_controller'))]
    plant = build('dynamic_plant', params('plant', 'dynamic_plant'))
    for k in range(STEPS):
        probe.wait_for(lambda: k * STEP_NS in theta.by_stamp, f'theta of step {k}')
        applied = np.array(theta.by_stamp[k * STEP_NS])
        y, _ = plant.measure(k * T, applied)
        plant.advance(k * T, applied, T)
        if k in CHANGES:                     # between step k-1 and step k of the estimator
            (result,) = probe.set_parameters('estimator', **CHANGES[k])
            assert result.successful, result.reason
        y_pub.publish(joint_state(k * STEP_NS, ['y'], [y],
                                  FINAL_FRAME if k == STEPS - 1 else ''))
    probe.wait_for(lambda: gradient.final is not None, 'the final gradient')
    published = np.array(gradient.values())
    assert gradient.steps() == list(range(STEPS))
    expected = offline(CHANGES)
    np.testing.assert_allclose(published, expected, rtol=0, atol=1e-12)
    # the changes acted, and the state was kept (a fresh estimator would differ)
    unchanged = offline({})
    assert np.max(np.abs(published[45:90] - unchanged[45:90])) > 1e-6
    fresh = offline(CHANGES, keep_state=False)
    assert np.max(np.abs(published[40:45] - fresh[40:45])) > 1e-3
    assert probe.get_parameters('estimator', 'forgetting', 'input_lag') == [0.5, 0.2]

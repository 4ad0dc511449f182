"""Helpers of the tracking estimator's tests: a mid-run copy of the estimator, a strict batch."""

import numpy as np
from rlses_ros.core.batch import simulate_batch
from rlses_ros.core.registry import build
from rlses_ros.core.simulator import build_run, simulate

__all__ = ['assert_batch_equals_singles', 'copied_mid_run']


def copied_mid_run(scenario, seed, duration, plant_kind, steps, copy_at, before=None,
                   after=None):
    """
    Run ``scenario`` offline for ``steps`` steps; at step ``copy_at`` copy the estimator.

    The copy is a new estimator given the original's ``state()``; from then on both get the
    same samples and every output of the copy must equal the original's bit for bit.
    ``before(est, copy)`` runs on the fresh copy before ``set_state``, ``after(est, copy)``
    right after it.  Return (est, copy, the estimator's parameters).
    """
    _, params = build_run(scenario, seed, duration)
    plant = build(plant_kind, params['plant'])
    controller = build('es_controller', params['controller'])
    p = params['estimator']
    est, copy = build('rls_estimator', p), None
    T = params['plant']['sample_time']
    for k in range(steps):
        t = k * T
        theta, dither = controller.output(t)
        y, _ = plant.measure(t, theta)
        plant.advance(t, theta, T)
        if k == copy_at:
            copy = build('rls_estimator', p)
            if before is not None:
                before(est, copy)
            copy.set_state(est.state())
            if after is not None:
                after(est, copy)
        out = est.update(t, y, theta, dither)
        if copy is not None:
            np.testing.assert_array_equal(copy.update(t, y, theta, dither), out)
        controller.update(out)
    return est, copy, p


def assert_batch_equals_singles(items):
    """Simulate ``items`` as one strict batch; every row equals its single run bit for bit."""
    batch = simulate_batch(items, strict=True)
    for item, b in zip(items, batch):
        assert not isinstance(b, Exception), b
        s = simulate(*item)
        for name in ('theta_hat', 'theta', 'gradient', 'y'):
            np.testing.assert_array_equal(getattr(b, name), getattr(s, name), err_msg=name)
    return batch

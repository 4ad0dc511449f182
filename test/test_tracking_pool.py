"""
The lag test's restart: the local fit pooled with a curvature prior, and the settle refit.

A retell restarts every model from a local fit through the retold lag
(rlses_ros/core/rls_tracking_lag.py).  Its curvature is pooled with a prior N(0,
PRIOR_POOL x curvature_prior) (rlses_ros/core/rls_tracking_pool.py): an undetermined H is
pinned near 0 and g is resolved given it; a determined H is kept.  Once a lag has been
retold, a refit can also be due at the end of a rest's test window whatever the travel, its
curvature the publishing model's (SETTLE_REFIT, off by default: measured, not kept).
"""

import os

import numpy as np
import pytest
from rlses_ros.analysis.metrics import settle_time
from rlses_ros.core.rls_tracking import TrackingRLSEstimator
import rlses_ros.core.rls_tracking_lag as lagmod
from rlses_ros.core.rls_tracking_lag import kernel_fit
from rlses_ros.core.rls_tracking_pool import PRIOR_POOL
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate
from tracking_helpers import assert_batch_equals_singles

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DYNAMIC = os.path.join(ROOT, 'config', 'dynamic_rls.yaml')
A, C, SIGMA = np.array([0.02]), np.array([0.24]), 0.05
G, H = -0.085, -0.009               # dither units (the paper map 4.8 a past theta*)


def _buffer(d, h, seed=3):
    """Return (pos (K, 1), y) of samples at d (dither units) of y = 9.3 + G d + h d^2/2."""
    rng = np.random.default_rng(seed)
    y = 9.3 + G * d + 0.5 * h * d * d + SIGMA * rng.normal(size=d.size)
    return (C + A * d)[:, None], y


def _fits(pos, y, model=None):
    est = TrackingRLSEstimator(1, 0.01, lag_test=True, forgetting=0.05)
    raw = kernel_fit(est, est.lt_cubic, pos, y, C, A, est.w)
    return est, raw, est._local_fit(pos, y, C, A, est.w, est.P0, model)


def _sd(est, P, k):
    """Return the standard deviation of coefficient k at noise SIGMA (P in the RLS units)."""
    return float(np.sqrt(P[k, k] * est.w) * SIGMA)


def test_an_undetermined_curvature_is_pinned_and_the_gradient_resolved_given_it():
    """A rest on a flat side (1.2 s of a 0.6 a lagged dither, one path sample): H -> 0."""
    pos, y = _buffer(np.concatenate([0.6 * np.sin(0.03 * np.arange(120)), [2.5]]), H)
    est, (x0, P0), (x, P) = _fits(pos, y)
    prior = PRIOR_POOL * est.P0[2, 2]
    assert PRIOR_POOL == 100.0 and prior == pytest.approx(16.0)
    assert P0[2, 2] > 50 * prior                         # the fit leaves H undetermined
    assert abs(x[2]) < 0.05 * abs(x0[2])                 # pinned near 0 (not 2 x0: a sign)
    assert 0.9 * prior < P[2, 2] <= prior                # with the prior's variance
    assert _sd(est, P, 1) < 0.5 * _sd(est, P0, 1)         # g resolved given H
    assert abs(x[1] - G) < 2.5 * _sd(est, P, 1)
    assert x[1] == pytest.approx(-0.0953, abs=2e-3)      # (this seed's value)


def test_a_determined_curvature_is_kept():
    """A landing with its path (+-6 a): the pooled fit is the fit's, H the map's."""
    h = -0.05
    d = np.concatenate([0.6 * np.sin(0.03 * np.arange(300)), np.linspace(-6, 6, 400)])
    est, (x0, P0), (x, P) = _fits(*_buffer(d, h))
    assert P0[2, 2] < 0.02 * PRIOR_POOL * est.P0[2, 2]
    assert x[2] == pytest.approx(x0[2], rel=0.03)
    assert x[2] == pytest.approx(h, rel=0.1)
    assert x[1] == pytest.approx(x0[1], abs=0.2 * _sd(est, P0, 1))


def test_a_settle_refit_takes_the_publishing_model_s_curvature():
    """Given the model's (x, P), the refit's H is the model's where the model is certain."""
    pos, y = _buffer(np.concatenate([0.6 * np.sin(0.03 * np.arange(120)), [2.5]]), H)
    model = (np.array([9.3, -0.05, -0.04, 0.0]), np.diag([1.0, 1.0, 1e-4, 1.0]))
    est, _, (x, P) = _fits(pos, y, model)
    assert x[2] == pytest.approx(-0.04, abs=1e-5)
    assert P[2, 2] == pytest.approx(1e-4, rel=1e-3)
    assert abs(x[1] - G) < 2.5 * _sd(est, P, 1)


def test_a_settle_refit_is_due_once_at_the_end_of_a_rest_s_window_after_a_retell(monkeypatch):
    """Not before a retell, not before the window's end, once per rest, whatever the travel."""
    for on, retold in ((False, True), (True, False), (True, True)):
        monkeypatch.setattr(lagmod, 'SETTLE_REFIT', on)
        est = TrackingRLSEstimator(1, 0.01, lag_test=True)
        est.reset()
        est._a = np.ones(1)
        est.lt_retold = retold
        K, end = est.lt_memory, est.lt_rest + int(round(est.lt_window))
        fired = []
        for k in range(end + 300):
            est.centre = np.full((est.m, 1), 0.5)               # at rest, no travel
            est.lt_head = (k + 1) % K
            due, _ = est._lag_due(np.zeros(est.m))
            if due:
                fired.append(k)
        assert fired == ([end] if on and retold else []), (on, retold, fired)


def run(tau, seed, duration, overrides=()):
    return simulate(DYNAMIC, seed=seed, duration=duration,
                    overrides=[f'plant.tau={tau}'] + list(overrides))


def test_an_untold_long_lag_settles_on_the_retold_model_s_steps():
    """Paper map behind tau 0.45 untold, seed 1: 6.32 s before the pooling, now < 3.5 s."""
    r = run(0.45, 1, 8.0)
    st = settle_time(r.t, r.theta_hat, np.asarray(r.theta_star, dtype=float))
    assert st is not None and st < 3.5


@pytest.mark.parametrize('settle', [False, True])
def test_a_stacked_batch_with_pooled_restarts_and_settle_refits_equals_its_single_runs(
        monkeypatch, settle):
    monkeypatch.setattr(lagmod, 'SETTLE_REFIT', settle)
    dyn = load_scenario(DYNAMIC)
    items = [(dyn.with_overrides([('plant', 'tau', tau)]), seed, 6.0)
             for tau, seed in ((0.45, 1), (0.1, 2), (0.45, 4))]
    assert_batch_equals_singles(items)

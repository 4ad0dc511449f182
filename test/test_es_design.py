"""Seeded tests that pin the ES design (issue 5): default RLS-ES, literal paper, classical."""

import os

import numpy as np
import pytest
from rlses_ros.rls import RecursiveLeastSquares, RLSGradientEstimator
from rlses_ros.simulator import simulate

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')


def cfg(name):
    """Path of a scenario in config/."""
    return os.path.join(CONFIG, name)


def settle_time(r, tol=0.02):
    """First time after which theta_hat stays within +-tol (relative) of theta*."""
    ts = r.theta_star
    bad = np.any(np.abs(r.theta_hat - ts) > tol * np.abs(ts), axis=1)
    if bad[-1]:
        return np.inf
    idx = np.nonzero(bad)[0]
    return 0.0 if idx.size == 0 else r.t[idx[-1] + 1]


# -- estimator core -------------------------------------------------------------------------
def test_quadratic_model_is_exact_on_a_quadratic_map():
    """Noise-free quadratic: the local model recovers gradient and Hessian at theta_hat."""
    est = RLSGradientEstimator(2, 0.01, 0.98, 1e9, model='quadratic', output='newton',
                               dither_amplitude=[0.05, 0.05], dither_frequency=[7.0, 9.1],
                               trust_radius=100.0)
    H = np.array([[-3.0, 1.0], [1.0, -2.0]])
    ts = np.array([0.3, -0.2])
    for k in range(300):
        t = k * 0.01
        th_hat = np.array([0.1 + 0.02 * np.sin(t), 0.05 * np.cos(t)])
        th = th_hat + est.dither.value(t)
        step = est.update(t, 1.0 + 0.5 * (th - ts) @ H @ (th - ts), th)
    np.testing.assert_allclose(est.gradient, H @ (th_hat - ts), rtol=5e-3, atol=1e-3)
    np.testing.assert_allclose(est.curvature, H, rtol=5e-2, atol=5e-2)
    # Newton step = theta* - theta_hat (sign, factor and centre all pinned)
    np.testing.assert_allclose(step, ts - th_hat, rtol=0.1, atol=5e-3)


def test_recentring_keeps_batch_least_squares():
    """transform() is an exact change of coordinates of the weighted LS solution."""
    rng = np.random.default_rng(0)
    a = RecursiveLeastSquares(3, 0.5, 1e6, 0.01)
    A = np.array([[1.0, 0.3, 0.1], [0.0, 1.0, 0.2], [0.0, 0.0, 1.0]])
    phis, zs = rng.standard_normal((200, 3)), rng.standard_normal(200)
    for phi, z in zip(phis, zs):
        a.update(z, phi)
    a.transform(A)
    w = np.exp(-0.5 * 0.01 * np.arange(200)[::-1])
    sol = np.linalg.lstsq(phis * np.sqrt(w)[:, None], zs * np.sqrt(w), rcond=None)[0]
    np.testing.assert_allclose(a.x, A @ sol, rtol=1e-6, atol=1e-6)


def test_rls_equals_batch_with_forgetting():
    """Existing contract: RLS = batch weighted least squares with forgetting (1e-9)."""
    rng = np.random.default_rng(3)
    lam_beta, T = 0.98, 0.01
    rls = RecursiveLeastSquares(2, lam_beta, 10.0, T)
    phis, zs = rng.standard_normal((300, 2)), rng.standard_normal(300)
    for phi, z in zip(phis, zs):
        rls.update(z, phi)
    lam = np.exp(-lam_beta * T)
    w = rls.weight * lam ** np.arange(300)[::-1]          # per-sample weight w lambda^(N-j)
    R = (phis * w[:, None]).T @ phis + lam ** 300 * np.eye(2) / 10.0   # + prior
    sol = np.linalg.solve(R, (phis * w[:, None]).T @ zs)
    np.testing.assert_allclose(rls.x, sol, rtol=1e-9, atol=1e-9)


def test_covariance_max_bounds_windup():
    """Vanishing excitation: P grows like e^{beta t} without the bound, stays bounded with it."""
    free = RecursiveLeastSquares(1, 0.98, 1.0, 0.01)
    bound = RecursiveLeastSquares(1, 0.98, 1.0, 0.01, covariance_max=10.0)
    for k in range(2000):
        phi = np.exp(-k * 0.01)          # excitation vanishes
        free.update(0.0, [phi])
        bound.update(0.0, [phi])
    assert free.P[0, 0] > 1e7            # ~ e^{0.98 * 20}
    assert bound.P[0, 0] <= 10.0 * 1.02
    assert bound.forgetting_suspended > 0


# -- literal paper ----------------------------------------------------------------------
def test_literal_paper_scalar_rls_without_dither_does_not_move():
    r = simulate(cfg('paper/scalar_rls.yaml'), seed=1, duration=5.0)
    assert np.all(r.theta_hat == 0.01)
    assert np.all(r.gradient == 0.0)


# -- default design ---------------------------------------------------------------------
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_default_rls_settles_on_scalar_map(seed):
    r = simulate(cfg('scalar_rls.yaml'), seed=seed, duration=12.0)
    assert settle_time(r) <= 8.0
    assert abs(r.theta_hat[-1, 0] - 0.16688) < 0.0033
    loss = np.mean(r.y_star - r.y_true[int(0.75 * len(r.t)):]) / r.y_star
    assert 0.0 < loss < 0.005


def test_default_rls_first_move_is_uphill_and_bounded():
    """One-step check: the first published step points to theta* and respects R."""
    r = simulate(cfg('scalar_rls.yaml'), seed=1, duration=0.3)
    assert np.all(r.gradient[5:, 0] > 0)                 # u < u*: uphill is +
    assert np.max(np.abs(r.gradient)) <= 4.0 * 0.02 + 1e-12   # trust radius R a
    # theta_hat_{k+1} = theta_hat_k + T k step_k (no extra delay, gain 10)
    np.testing.assert_allclose(np.diff(r.theta_hat[:, 0]), 0.01 * 10.0 * r.gradient[:-1, 0],
                               rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize('n', [1, 2, 3, 4, 5])
def test_default_rls_approaches_optimum_on_quadratic_maps(n):
    """Dims 1..5: the error shrinks to < 35 % of its start in 15 s (n = 1: < 10 %)."""
    us = [0.3, -0.2, 0.5, 0.25, -0.4][:n]
    r = simulate(cfg('scalar_rls.yaml'), seed=1, duration=15.0, overrides=[
        'plant.map=quadratic', f'plant.u_star={us}', f'plant.curvature={[100.0] * n}',
        'plant.y_star=1.0', f'/**.theta0={[0.0] * n}', f'/**.dither_amplitude={[0.02] * n}',
        '/**.dither_frequency=[]'])
    err = np.abs(r.theta_hat[-1] - us) / np.abs(us)
    assert np.all(err < (0.1 if n == 1 else 0.35))


# -- classical ------------------------------------------------------------------------------
def test_classical_converges_on_noise_free_quadratic():
    r = simulate(cfg('scalar_classical.yaml'), seed=1, duration=40.0, overrides=[
        'plant.map=quadratic', 'plant.u_star=[0.3]', 'plant.curvature=[100.0]',
        'plant.noise_sigma=0.0', '/**.theta0=[0.0]', 'controller.gain=0.001',
        '/**.dither_amplitude=[0.01]', '/**.dither_frequency=[7.0]',
        'estimator.demod_amplitude=[]', 'estimator.highpass_frequency=2.0',
        'estimator.lowpass_frequency=2.0'])
    # averaged dynamics: theta_hat' = k c (theta* - theta_hat), rate k c = 0.1/s
    expected = 0.3 * (1 - np.exp(-0.1 * r.t))
    assert abs(r.theta_hat[2000, 0] - expected[2000]) < 0.02
    assert abs(r.theta_hat[-1, 0] - 0.3) < 0.015

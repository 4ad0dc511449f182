"""Seeded tests that pin the ES design: default RLS-ES, the literal paper, classical ES."""

import os

import numpy as np
import pytest
from rlses_ros.analysis.metrics import compute_metrics, settle_time
from rlses_ros.core.dither import Dither
from rlses_ros.core.registry import build
from rlses_ros.core.rls import RecursiveLeastSquares
from rlses_ros.core.rls_quadratic import QuadraticRLSEstimator
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import build_run, simulate

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')

#: a quadratic map y = y* - c (u - u*)^2 / 2 with the declared defaults of the rest
QUADRATIC = """
/**:
  ros__parameters:
    theta0: {theta0}
    dither_amplitude: {amplitude}
rlses_run:
  ros__parameters:
    plant: {plant}
plant:
  ros__parameters:
    map: quadratic
    u_star: {u_star}
    curvature: {curvature}
    y_star: 1.0
    noise_sigma: 0.0
    duration: {duration}{tau}
estimator:
  ros__parameters:
    initial_covariance: {p0}
    input_lag: {lag}
"""


def cfg(name):
    """Return the path of a scenario in config/."""
    return os.path.join(CONFIG, name)


def quadratic(n=1, u_star=(0.3,), curvature=100.0, theta0=None, amplitude=0.02,
              duration=3.0, p0=1e6, lag=0.0, plant='static_map_plant', extra=()):
    """Return a noise-free quadratic-map scenario (defaults of every other parameter)."""
    theta0 = [0.0] * n if theta0 is None else list(theta0)
    text = QUADRATIC.format(theta0=theta0, amplitude=[amplitude] * n, u_star=list(u_star),
                            curvature=[curvature] * n, duration=duration, p0=p0, lag=lag,
                            plant=plant,
                            tau='\n    tau: 0.1' if plant == 'dynamic_plant' else '')
    sc = load_scenario(text, text=True)
    return sc.with_overrides(list(extra)) if extra else sc


# -- estimator core -------------------------------------------------------------------------
def test_quadratic_model_is_exact_on_a_quadratic_map():
    """Noise-free quadratic: the local model recovers gradient and Hessian at theta_hat."""
    est = QuadraticRLSEstimator(2, 0.01, forgetting=0.98, initial_covariance=1e9,
                                output='newton', trust_radius=100.0)
    dither = Dither(2, [0.05, 0.05], [7.0, 9.1])
    H = np.array([[-3.0, 1.0], [1.0, -2.0]])
    ts = np.array([0.3, -0.2])
    for k in range(300):
        t = k * 0.01
        th_hat = np.array([0.1 + 0.02 * np.sin(t), 0.05 * np.cos(t)])
        th = th_hat + dither.value(t)
        step = est.update(t, 1.0 + 0.5 * (th - ts) @ H @ (th - ts), th, dither.sample(t))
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


# -- literal paper ----------------------------------------------------------------------
def test_literal_paper_scalar_rls_without_dither_does_not_move():
    """Section IV without dither and h(0) = 0: phi = 0, so theta never moves."""
    r = simulate(cfg('paper/scalar_rls.yaml'), seed=1, duration=5.0)
    assert np.all(r.theta_hat == 0.01)
    assert np.all(r.gradient == 0.0)


# -- default design on the paper's studies ----------------------------------------------------
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_default_rls_settles_on_scalar_map(seed):
    """VI-A map: settles (+-2 %) in under 1.5 s and loses < 0.5 % of y* (target a)."""
    m = compute_metrics(simulate(cfg('scalar_rls.yaml'), seed=seed))
    assert m['settle_time'] is not None and m['settle_time'] < 1.5
    assert 0.0 < m['y_loss'] < 0.005


@pytest.mark.parametrize('seed', [1, 2])
def test_default_rls_settles_on_vector_map(seed):
    """VI-B map: every component settles (+-2 %) in under 4 s."""
    m = compute_metrics(simulate(cfg('vector_rls.yaml'), seed=seed))
    assert m['settle_time'] is not None and m['settle_time'] < 4.0
    assert m['y_loss'] < 0.005


def test_default_rls_abs_brakes_near_peak_friction():
    """ABS, wet road: stop distance within 5 % of the ideal; slip estimate in band < 1.5 s."""
    m = compute_metrics(simulate(cfg('abs_rls.yaml'), seed=1))
    assert m['distance_ratio'] < 1.05
    assert m['slip_estimate_settle_time'] is not None
    assert m['slip_estimate_settle_time'] < 1.5


def test_default_rls_first_move_is_uphill_and_bounded():
    """The first published steps point to theta*, respect R and integrate without delay."""
    r = simulate(cfg('scalar_rls.yaml'), seed=1, duration=0.15)   # (at theta* after 0.2 s)
    assert np.all(r.gradient[5:, 0] > 0)                 # u < u*: uphill is +
    assert np.max(np.abs(r.gradient)) <= 4.0 * 0.02 + 1e-12   # trust radius R = 4 a
    assert np.sum(np.isclose(r.gradient[:, 0], 4.0 * 0.02)) > 5   # ... which acts
    # theta_hat_{k+1} = theta_hat_k + T k step_k (no extra delay, gain 10)
    np.testing.assert_allclose(np.diff(r.theta_hat[:, 0]), 0.01 * 10.0 * r.gradient[:-1, 0],
                               rtol=1e-12, atol=1e-15)


def test_newton_step_is_the_distance_to_the_optimum():
    """
    Noise-free quadratic: the published step_k equals theta* - theta_hat_k.

    Pins the sign, the factor (no curvature left in it) and the centre (theta_hat_k of the
    same step, not of the one before: that would be off by the factor 1 - k T = 0.9).  The
    prior is made vague (P0 1e12): the default P0 1e6 acts on coefficients in theta units
    and biases the curvature by ~0.5 % here (see docs/paper_reproduction.md).
    """
    r = simulate(quadratic(p0=1e12), seed=1)
    err = 0.3 - r.theta_hat[:, 0]
    inside = (np.abs(err) > 1e-5) & (np.abs(err) < 2 * 0.02) & (r.t > 0.3)
    assert inside.sum() > 50
    np.testing.assert_allclose(r.gradient[inside, 0], err[inside], rtol=1e-3)
    assert abs(r.theta_hat[-1, 0] - 0.3) < 1e-6


@pytest.mark.parametrize('n', [1, 2, 3, 4, 5])
def test_default_rls_converges_on_quadratic_maps(n):
    """Dims 1..5, dither scaled to a = sqrt(2 sigma / c): every component settles."""
    c = 100.0
    u_star = [0.3, -0.2, 0.5, 0.25, -0.4][:n]
    theta0 = [u - 0.3 for u in u_star]
    amplitude = round(float(np.sqrt(2 * 0.05 / c)), 4)                   # 0.0316
    r = simulate(quadratic(n, u_star, c, theta0, amplitude, 6.0), seed=1)
    st = settle_time(r.t, r.theta_hat - u_star, np.zeros(n), tol=0.02)     # +-0.02 absolute
    assert st is not None and st < 3.0
    assert np.max(np.abs(r.theta_hat[-1] - u_star)) < 1e-3


def _replay(scenario, r, **override):
    """Feed a run's (t, y, theta) to a fresh estimator; return it and its residuals."""
    _, params = build_run(scenario, seed=1)
    params['estimator'].update(override)
    est = build('rls_estimator', params['estimator'])
    dither = build('es_controller', params['controller']).dither
    res = []
    for t, y, th in zip(r.t, r.y, r.theta):
        est.update(t, y, th, dither.sample(t))
        res.append(y - est.rls.x @ est.phi)
    return est, np.abs(np.array(res))


def test_input_lag_model_is_exact_on_a_dynamic_quadratic_plant():
    """Lag plant x' = (theta - x)/tau, y = h(x) quadratic: input_lag = tau is exact."""
    sc = quadratic(duration=3.0, p0=1e12, lag=0.1, plant='dynamic_plant',
                   extra=['/**.dither_frequency=[3.0]'])
    r = simulate(sc, seed=1)
    est, res = _replay(sc, r)
    assert np.max(res[100:]) < 1e-6                      # the data fit the lagged model
    np.testing.assert_allclose(est.curvature, [[-100.0]], rtol=1e-6)
    x_hat = est.centre[0]                                # lag[theta_hat]: the plant's view
    np.testing.assert_allclose(est.gradient, [-100.0 * (x_hat - 0.3)], atol=1e-6)
    assert abs(r.theta_hat[-1, 0] - 0.3) < 1e-4
    # the static model (input_lag 0) on the same data is biased: it does not fit
    _, res0 = _replay(sc, r, input_lag=0.0)
    assert np.max(res0[100:]) > 1e-3


# -- classical ------------------------------------------------------------------------------
def test_classical_converges_on_noise_free_quadratic():
    """Section III with M = 2/a: the averaged law theta_hat' = k c (theta* - theta_hat)."""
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

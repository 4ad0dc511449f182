"""Core library: filters, RLS against batch least squares, maps, controller, validation."""

import numpy as np
from plant_sim_nodes.dynamic import DynamicPlant
from plant_sim_nodes.maps import quadratic, StaticMapPlant
import pytest
from rlses_ros.core.controller import ESController
from rlses_ros.core.demod import DemodulationEstimator
from rlses_ros.core.dither import Dither
from rlses_ros.core.errors import DimensionError, ParameterRangeError
from rlses_ros.core.filters import HighPass, LowPass
from rlses_ros.core.rls import RecursiveLeastSquares
from rlses_ros.core.rls_linear import LinearRLSEstimator
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate

T = 0.01


# -- filters ---------------------------------------------------------------------------------
@pytest.mark.parametrize('a', [0.6, 0.8, 5.0])
def test_lowpass_step_response_is_exact(a):
    f = LowPass(a, T)
    out = np.array([f.update(1.0) for _ in range(300)])
    t = T * np.arange(1, 301)
    np.testing.assert_allclose(out, 1.0 - np.exp(-a * t), rtol=0, atol=1e-12)


@pytest.mark.parametrize('a', [0.6, 1.0, 5.0])
def test_highpass_step_response_is_exact(a):
    f = HighPass(a, T)
    out = np.array([f.update(1.0) for _ in range(300)])
    t = T * np.arange(300)          # output at t_k^+ after the step at t_0
    np.testing.assert_allclose(out, np.exp(-a * t), rtol=0, atol=1e-12)


@pytest.mark.parametrize('a, w', [(0.8, 3.0), (1.0, 10.0), (5.0, 1.0)])
def test_filters_sinusoid_steady_state(a, w):
    """Steady state equals the exact ZOH transfer functions, and a/(s+a), s/(s+a) to O(wT)."""
    lp, hp = LowPass(a, T), HighPass(a, T)
    t = T * np.arange(int(60 / T))
    u = np.sin(w * t)
    y_lp = np.array([lp.update(v) for v in u])
    y_hp = np.array([hp.update(v) for v in u])
    tail = t > 40
    e, zi = np.exp(-a * T), np.exp(-1j * w * T)
    g_lp = (1 - e) / (1 - e * zi)                    # y_k = x_{k+1}
    g_hp = 1 - (1 - e) * zi / (1 - e * zi)           # y_k = u_k - x_k
    for y, g_d, g_c in ((y_lp, g_lp, a / (1j * w + a)), (y_hp, g_hp, 1j * w / (1j * w + a))):
        ref = np.abs(g_d) * np.sin(w * t + np.angle(g_d))
        np.testing.assert_allclose(y[tail], ref[tail], atol=1e-9)
        assert abs(g_d - g_c) < 0.6 * w * T            # sampling: at most a half-step shift
    # a one-step delay would show as a phase error of w*T, larger than the half step allowed
    assert abs(np.angle(g_lp) - np.angle(a / (1j * w + a))) < 0.51 * w * T + 1e-12


def test_an_empty_list_of_a_parameter_file_means_empty():
    # rcl hands `theta_min: []` of a YAML parameter file over as 'not set' (None)
    from rlses_ros.core.params import validate
    from rlses_ros.core.registry import executable
    specs = {s.name: s for s in executable('es_controller').all_specs}
    assert validate(specs['theta_min'], None, 'controller') == []
    assert validate(specs['theta_min'], [1], 'controller') == [1.0]
    with pytest.raises(ParameterRangeError, match=r'controller\.gain: None is not a list'):
        validate(specs['gain'], None, 'controller')


def test_filters_reject_bad_frequencies():
    with pytest.raises(ParameterRangeError, match=r'frequency.*must be > 0'):
        LowPass(0.0, T)
    with pytest.raises(ParameterRangeError, match=r'filter_frequency.*must be > 0'):
        LinearRLSEstimator(1, T, filter_frequency=-1.0)
    with pytest.raises(ParameterRangeError, match=r'sample_time'):
        HighPass(1.0, float('nan'))


# -- RLS -------------------------------------------------------------------------------------
def _batch_wls(Z, Phi, beta, p0, dt, h0):
    """Return argmin sum_i lam^(k-i) w (z_i - h'phi_i)^2 + lam^k (h-h0)' P0^-1 (h-h0)."""
    lam = np.exp(-beta * dt)
    w = (1 - lam) / beta
    k = len(Z)
    weights = w * lam ** (k - 1 - np.arange(k))
    R = lam ** k * np.linalg.inv(p0) + (Phi.T * weights) @ Phi
    r = lam ** k * np.linalg.inv(p0) @ h0 + (Phi.T * weights) @ Z
    return np.linalg.solve(R, r), np.linalg.inv(R)


@pytest.mark.parametrize('n, beta', [(1, 0.98), (2, 0.98), (3, 0.5), (5, 5.0)])
def test_rls_equals_batch_weighted_least_squares(n, beta):
    rng = np.random.default_rng(42 + n)
    h_true = rng.normal(size=n)
    p0 = np.diag(rng.uniform(1, 100, n))
    h0 = rng.normal(size=n)
    rls = RecursiveLeastSquares(n, beta, np.diag(p0), T, initial_estimate=h0)
    Phi = rng.normal(size=(400, n))
    Z = Phi @ h_true + 0.1 * rng.normal(size=400)
    for k in range(400):
        rls.update(Z[k], Phi[k])
        if k in (0, 10, 399):
            h_ref, P_ref = _batch_wls(Z[:k + 1], Phi[:k + 1], beta, p0, T, h0)
            np.testing.assert_allclose(rls.x, h_ref, rtol=0, atol=1e-9)
            np.testing.assert_allclose(rls.P, P_ref, rtol=1e-9, atol=1e-9)


def test_scalar_rls_is_the_papers_scalar_law():
    """N = 1: one step of p' = beta p - p^2 phi^2, h' = p eps phi for small T."""
    beta, p, h, phi, z = 0.98, 10.0, 0.5, 0.3, 1.2
    dt = 1e-5
    rls = RecursiveLeastSquares(1, beta, p, dt, initial_estimate=[h])
    rls.update(z, [phi])
    p_dot = (rls.P[0, 0] - p) / dt
    h_dot = (rls.x[0] - h) / dt
    assert p_dot == pytest.approx(beta * p - p ** 2 * phi ** 2, rel=1e-3)
    assert h_dot == pytest.approx(p * (z - h * phi) * phi, rel=1e-3)


def test_rls_gradient_estimator_recovers_linear_map_gradient():
    """Check z = s/(s+wl)[y], phi = s/(s+wl)[theta] keep z = h' phi exact (linear map)."""
    g = np.array([2.0, -3.0])
    est = LinearRLSEstimator(2, T, forgetting=0.5, initial_covariance=1e8,
                             filter_frequency=1.0)
    for k in range(500):
        t = k * T
        theta = np.array([0.1 * np.sin(7 * t), 0.1 * np.sin(10 * t)])
        est.update(t, 4.0 + g @ theta, theta)
    # only the prior (P0^-1 = 1e-8, decayed) separates the estimate from g
    np.testing.assert_allclose(est.gradient, g, rtol=1e-5)


def test_covariance_bound_stops_windup():
    rls = RecursiveLeastSquares(2, 0.98, 10.0, T)
    bounded = RecursiveLeastSquares(2, 0.98, 10.0, T, covariance_max=50.0)
    for _ in range(2000):                 # no excitation: P grows like e^{beta t}
        rls.update(0.0, [0.0, 0.0])
        bounded.update(0.0, [0.0, 0.0])
    assert np.trace(rls.P) / 2 == pytest.approx(10 * np.exp(0.98 * 20), rel=1e-6)
    assert np.trace(bounded.P) / 2 <= 50.0 / np.exp(-0.98 * T) + 1e-9
    assert bounded.forgetting_suspended > 0


@pytest.mark.parametrize('kwargs, pattern', [
    ({'forgetting': 0.0}, r'forgetting: 0.0 is out of range: must be > 0'),
    ({'forgetting': -1.0}, r'forgetting: -1.0 is out of range: must be > 0'),
    ({'initial_covariance': [1.0, 2.0, 3.0]}, r'initial_covariance: has 3 entries'),
    ({'initial_covariance': -1.0}, r'initial_covariance.*must be > 0'),
])
def test_rls_rejects_bad_hyperparameters(kwargs, pattern):
    args = {'n': 2, 'forgetting': 0.98, 'initial_covariance': 1.0, 'sample_time': T}
    args.update(kwargs)
    with pytest.raises((ParameterRangeError, DimensionError), match=pattern):
        RecursiveLeastSquares(**args)


# -- classical estimator, controller ---------------------------------------------------------
def test_demodulation_recovers_gradient_of_linear_map():
    est = DemodulationEstimator(2, T, highpass_frequency=0.6, lowpass_frequency=0.8)
    dither = Dither(2, [0.01, 0.01], [7.0, 10.0])
    g = np.array([1.5, -0.5])
    grads = []
    for k in range(int(40 / T)):
        t = k * T
        sample = dither.sample(t)
        s = np.array([0.01 * np.sin(7 * t), 0.01 * np.sin(10 * t)])
        np.testing.assert_array_equal(sample.value, s)
        grads.append(est.update(t, 3.0 + g @ s, s, sample))
    # the cross products (w_i - w_j = 3 rad/s) ripple through the 0.8 rad/s low-pass:
    # compare the average over the last 20 s
    np.testing.assert_allclose(np.mean(grads[-2000:], axis=0), g, atol=0.02)


def test_controller_integrates_gain_times_gradient_with_dither():
    c = ESController([1.0, 2.0], T, gain=[0.5, 2.0], dither_amplitude=[0.1, 0.2],
                     dither_frequency=[3.0, 4.0])
    c.update([1.0, -1.0])
    np.testing.assert_allclose(c.theta_hat, [1.0 + T * 0.5, 2.0 - T * 2.0])
    t = 0.3
    np.testing.assert_allclose(c.theta(t), c.theta_hat + [0.1 * np.sin(0.9), 0.2 * np.sin(1.2)])


def test_controller_bounds_and_rate_limit():
    c = ESController([0.0], T, gain=1.0, theta_min=[-0.05], theta_max=[0.05], rate_limit=1.0)
    c.update([1000.0])
    assert c.theta_hat[0] == pytest.approx(T * 1.0)       # rate limit 1/s
    for _ in range(100):
        c.update([1000.0])
    assert c.theta_hat[0] == 0.05 and c.saturation_count > 0


def test_controller_rejects_mismatched_dimensions():
    with pytest.raises(DimensionError, match=r'gain: has 3 entries: must have 1 or 2'):
        ESController([0.0, 0.0], T, gain=[1.0, 1.0, 1.0])
    with pytest.raises(DimensionError, match=r'dither_frequency: has 3 entries'):
        ESController([0.0, 0.0], T, dither_frequency=[1.0, 2.0, 3.0])


# -- maps ------------------------------------------------------------------------------------
def test_paper_scalar_optimum():
    plant = StaticMapPlant('paper_scalar')
    u, y = plant.optimum()
    assert u[0] == pytest.approx(np.log(1.05 * 23 / 0.52) / 23, rel=1e-12)
    assert u[0] == pytest.approx(0.16688, abs=1e-5)
    assert y == pytest.approx(9.4061, abs=1e-4)
    eps = 1e-5
    assert plant.value([u[0] + eps]) < y and plant.value([u[0] - eps]) < y
    assert plant.value([0.3]) == pytest.approx(8.93, abs=0.01)     # the paper's "theta*"


def test_paper_vector_optimum():
    plant = StaticMapPlant('paper_vector')
    u, y = plant.optimum()
    np.testing.assert_allclose(u, [0.2, 0.3])
    assert y == pytest.approx(14.0)
    assert plant.value(u) == pytest.approx(14.0)
    for d in ([1e-4, 0], [0, 1e-4], [-1e-4, 0]):
        assert plant.value(u + np.array(d)) < 14.0


def test_quadratic_optimum_any_dimension():
    p = {'y_star': 2.0, 'curvature': [1.0, 2.0, 3.0], 'u_star': [0.5, -1.0, 2.0]}
    u, y = quadratic.optimum(p)
    plant = StaticMapPlant('quadratic', **p)
    assert plant.value(u) == y == 2.0
    assert plant.value(u + [1.0, 0, 0]) == pytest.approx(1.5)


def test_dynamic_plant_lag_is_exact():
    plant = DynamicPlant('quadratic', tau=0.1, theta0=[0.0], u_star=[0.0], curvature=[1.0])
    for k in range(50):
        plant.advance(k * T, [1.0], T)
    assert plant.x[0] == pytest.approx(1 - np.exp(-50 * T / 0.1), abs=1e-12)


def test_noise_is_seeded():
    a = StaticMapPlant('paper_scalar', noise_sigma=0.05, seed=3)
    b = StaticMapPlant('paper_scalar', noise_sigma=0.05, seed=3)
    c = StaticMapPlant('paper_scalar', noise_sigma=0.05, seed=4)
    ya = [a.measure(0, [0.1])[0] for _ in range(5)]
    assert ya == [b.measure(0, [0.1])[0] for _ in range(5)]
    assert ya != [c.measure(0, [0.1])[0] for _ in range(5)]


# -- closed loops on a noise-free quadratic --------------------------------------------------
_QUAD = """
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.0, 0.0]
    dither_amplitude: [0.05, 0.05]
    dither_frequency: [7.0, 10.0]
rlses_run:
  ros__parameters:
    plant: static_map_plant
    estimator: {est}
plant:
  ros__parameters:
    map: quadratic
    u_star: [0.5, -0.3]
    curvature: [2.0, 2.0]
    duration: {dur}
estimator:
  ros__parameters: {est_params}
controller:
  ros__parameters:
    gain: {gain}
"""


_EST = {'rls_estimator': '{model: quadratic, forgetting: 2.0, initial_covariance: 10.0, '
                         'filter_frequency: 1.0}',
        'demod_estimator': '{highpass_frequency: 1.0, lowpass_frequency: 1.0}'}


@pytest.mark.parametrize('est, gain, dur', [('rls_estimator', 1.0, 60.0),
                                            ('demod_estimator', 1.0, 60.0)])
def test_es_converges_on_noise_free_quadratic(est, gain, dur):
    sc = load_scenario(_QUAD.format(est=est, gain=gain, dur=dur, est_params=_EST[est]),
                       text=True)
    run = simulate(sc)
    np.testing.assert_allclose(run.theta_hat[-1], [0.5, -0.3], atol=0.01)
    # and it climbed: the start is 0.34 below the maximum
    assert run.y_true[-1] > -0.01


def test_before_update_sees_each_sample_the_estimator_gets():
    """The hook gets step k's (t, y, theta) before the update; a no-op hook changes nothing."""
    sc = load_scenario(_QUAD.format(est='rls_estimator', gain=1.0, dur=1.0,
                                    est_params=_EST['rls_estimator']), text=True)
    plain = simulate(sc, seed=1)
    seen = []

    def hook(plant, estimator, t, y, theta, dither):
        seen.append((t, y, np.array(theta), estimator.gradient.copy()))

    run = simulate(sc, seed=1, before_update=hook)
    np.testing.assert_array_equal(run.theta_hat, plain.theta_hat)
    assert len(seen) == len(run.t)
    np.testing.assert_array_equal([s[0] for s in seen], run.t)
    np.testing.assert_array_equal([s[1] for s in seen], run.y)
    np.testing.assert_array_equal([s[2] for s in seen], run.theta)
    # before the update: the estimate the hook sees is the previous step's
    np.testing.assert_array_equal([s[3] for s in seen[1:]], run.gradient_estimate[:-1])

"""The tracking RLS's output level: a local linear trend (level and rate) follows a drift."""

import numpy as np
import pytest
from rlses_ros.analysis.metrics import optimum_track, time_in_band
from rlses_ros.core.dither import DitherSample
from rlses_ros.core.errors import ParameterRangeError
from rlses_ros.core.rls_tracking import TrackingRLSEstimator
from rlses_ros.core.simulator import simulate


def held_at_optimum(T, drift, rate_memory=0.3, sigma=0.001, duration=8.0, seed=4):
    """
    Return (estimator, a-priori level errors of the last 2 s) with theta_hat held at theta*.

    y = 1 + drift t - 50 (theta - 0.3)^2 + noise, dithered at 7 Hz with amplitude 0.02.
    """
    a = 0.02
    est = TrackingRLSEstimator(1, T, rate_memory=rate_memory)
    rng = np.random.default_rng(seed)
    errors = []
    for k in range(int(round(duration / T))):
        t = k * T
        unit = np.sin(2 * np.pi * 7.0 * t)
        theta = 0.3 + a * unit
        y = 1.0 + drift * t - 50.0 * (theta - 0.3) ** 2 + sigma * rng.standard_normal()
        if t >= duration - 2.0:                       # the level predicted for this sample
            x = est.x[0, 0]
            level = x[0] + T * x[est._rate]
            errors.append(1.0 + drift * t - 25.0 * a * a - level)   # mean y over the dither
        est.update(t, y, [theta], DitherSample(np.array([unit]), np.array([a])))
    return est, np.array(errors)


@pytest.mark.parametrize('T', [0.005, 0.01, 0.02])
@pytest.mark.parametrize('drift', [0.3, -0.05])
def test_the_rate_is_the_drift_and_the_level_does_not_lag(T, drift):
    """At any sample rate the rate estimate is the drift (sign, no factor T) and no lag is left."""
    est, errors = held_at_optimum(T, drift)
    rate = est.x[:, 0, est._rate]                     # both twins
    assert rate == pytest.approx([drift, drift], rel=0.1)
    assert abs(np.mean(errors)) < 0.05 * abs(drift) * 0.2    # << the random walk's lag
    assert est.restarts == 0 and est.level_jumps == 0


def test_without_the_rate_the_level_lags_a_drift_by_its_memory():
    """rate_memory 0: the level is a random walk; it lags a drift rho by rho x level_memory."""
    est, errors = held_at_optimum(0.01, 0.3, rate_memory=0.0)
    assert est.x[0, 0, est._rate] == 0.0
    assert np.mean(errors) == pytest.approx(0.3 * 0.2, rel=0.15)


def test_rate_memory_is_range_checked():
    with pytest.raises(ParameterRangeError, match='rate_memory'):
        TrackingRLSEstimator(1, 0.01, rate_memory=-1.0)


#: a rotated quadratic N 3 at 50 Hz, curvatures over two decades, started 5 a off theta*
ROTATED_N3 = [
    'plant.map=rotated_quadratic', 'plant.u_star=[0.2, -0.3, 0.25]',
    'plant.curvature=[30.0, 200.0, 1000.0]', 'plant.rotation=0.6', 'plant.y_star=5.0',
    '/**.sample_time=0.02', '/**.theta0=[0.26, -0.36, 0.31]',
    '/**.dither_amplitude=[0.02, 0.02, 0.02]', '/**.dither_frequency=[]']

#: drifts at low noise, started 5 dither amplitudes off theta*, y drifting from 3 s: scenario,
#: overrides, the least share in band. A random-walk level lagged the drift by drift x
#: level_memory: the change test fired at rest (paper map at 200 Hz: 23 restarts, 41 % in
#: band; quadratic c 284: 93 %) or the lag's misfit held theta_hat off (rotated N 3 at 50 Hz:
#: 19 % in band, no restart)
DRIFTS = {
    'paper_200Hz': ('config/scalar_rls.yaml', [
        '/**.sample_time=0.005', '/**.theta0=[0.27]', 'plant.noise_sigma=0.001',
        'plant.output_drift=0.2'], 0.95),
    'quadratic_c284': ('config/scalar_rls.yaml', [
        'plant.map=quadratic', 'plant.u_star=[0.27]', 'plant.curvature=[284.0]',
        'plant.y_star=1.0', '/**.theta0=[0.37]', 'plant.noise_sigma=0.003',
        'plant.output_drift=-0.3'], 0.95),
    'rotated_n3_50Hz': ('config/vector_rls.yaml', ROTATED_N3 + [
        'plant.noise_sigma=0.002', 'plant.output_drift=0.5'], 0.9),
}


@pytest.mark.parametrize('name', sorted(DRIFTS))
def test_a_drift_at_low_noise_is_followed(name):
    """theta_hat holds +-2 % through a drift; no change is detected once the rate is learnt."""
    path, extra, share = DRIFTS[name]
    restarts = []

    def hook(plant, est, t, y, theta, dither):
        if est.restarts > len(restarts):
            restarts.append(t)

    r = simulate(path, seed=1, duration=20.0, before_update=hook,
                 overrides=extra + ['plant.output_offset_time=3.0'])
    assert [t for t in restarts if t > 4.5] == []
    assert time_in_band(r.t, r.theta_hat, optimum_track(r), start=1.0) >= share


def _first_in_band(rate_memory):
    """Return the time a noise-free rotated N 3 approach at 50 Hz first enters +-2 %."""
    r = simulate('config/vector_rls.yaml', seed=1, duration=4.0, overrides=ROTATED_N3 + [
        'plant.noise_sigma=0.0', f'estimator.rate_memory={rate_memory}'])
    star = optimum_track(r)
    inside = np.all(np.abs(r.theta_hat - star) <= 0.02 * np.abs(star), axis=1)
    return r.t[np.argmax(inside)] if inside.any() else np.inf


def test_the_rate_costs_an_approach_nothing():
    """
    The rate is held while theta_hat moves: the approach is the random-walk level's.

    Learnt on the path, the rate took up the model's own misfit (no drift) and the plant
    entered the band at 2.08 s instead of 1.62 s.
    """
    fresh = _first_in_band(0.0)
    assert np.isfinite(fresh)
    assert abs(_first_in_band(0.3) - fresh) < 0.1

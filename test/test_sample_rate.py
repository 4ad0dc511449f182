"""The tracking RLS-ES's tests and noise level are functions of time, not of the step count."""

import os

import numpy as np
import pytest

from rlses_ros.analysis.metrics import compute_metrics
from rlses_ros.core import simulator
from rlses_ros.core.dither import DitherSample
from rlses_ros.core.rls_tracking import TrackingRLSEstimator

HERE = os.path.dirname(os.path.abspath(__file__))
SCALAR = os.path.join(HERE, '..', 'config', 'scalar_rls.yaml')


def _run(monkeypatch, sample_time, sigma):
    """Run the scalar scenario offline for 3 s; return (run, the estimator it used)."""
    built = {}
    original = simulator.build_cores

    def capture(*args, **kwargs):
        cores = original(*args, **kwargs)
        built['estimator'] = cores[1]
        return cores

    monkeypatch.setattr(simulator, 'build_cores', capture)
    run = simulator.simulate(SCALAR, 3, 3.0, [f'/**.sample_time={sample_time}',
                                              f'plant.noise_sigma={sigma}'])
    return run, built['estimator']


def test_noise_free_approach_at_400_hz_neither_restarts_nor_jumps(monkeypatch):
    # A static noise-free map does not change: at 0.0025 s, with "at rest" counted per step
    # (0.05 dither amplitudes a step = 20 amplitudes/s), theta_hat was "at rest" on its
    # approach and the change test and a level jump fired on the misfit of the quadratic.
    for dt in (0.0025, 0.01):
        run, est = _run(monkeypatch, dt, 0.0)
        assert (est.restarts, est.level_jumps) == (0, 0), dt
        assert abs(run.theta_hat[-1][0] - 0.16688) < 0.02 * 0.16688, dt


def _slow_misfit_noise(sample_time):
    """Return the noise estimate after 5 s at rest on a quadratic plus a slow 1.3 Hz wave."""
    est = TrackingRLSEstimator(1, sample_time)
    for k in range(int(round(5.0 / sample_time))):
        t = k * sample_time
        unit = np.sin(30.0 * t)
        theta = 0.5 + 0.02 * unit
        y = 2.0 - 50.0 * (theta - 0.5) ** 2 + 0.05 * np.sin(2.0 * np.pi * 1.3 * t)
        est.update(t, y, np.array([theta]), DitherSample(np.array([unit]), np.array([0.02])))
    return float(est.noise()[0])


def test_noise_estimate_of_a_slow_misfit_does_not_scale_with_the_rate():
    # No white noise, a slowly varying error: differences of consecutive errors saw it
    # scaled by T^2 (0.0025 s: 6.9e-7 against 1.9e-5 at 0.01 s), so the change test and
    # the level jumps were 27x more sensitive at 400 Hz. Differences over 0.01 s see the
    # same misfit at every rate (measured 1.5e-5 and 1.9e-5).
    ratio = _slow_misfit_noise(0.0025) / _slow_misfit_noise(0.01)
    assert 0.5 < ratio < 2.0


@pytest.mark.parametrize('dt', [0.0025, 0.005, 0.01])
def test_noise_estimate_counts_white_noise_fully_at_every_rate(monkeypatch, dt):
    # sigma 0.05: sigma^2 = 0.0025; the misfit of the quadratic adds at most about as much
    # again (measured 0.0040 at 0.01 s); a factor 2 off either way is a wrong estimator.
    est = _run(monkeypatch, dt, 0.05)[1]
    assert 0.0025 <= float(est.noise()[0]) < 2.5 * 0.0025
    assert np.isfinite(est.x).all()


def test_scalar_settle_time_does_not_depend_on_the_sample_rate(monkeypatch):
    # The same plant, noise sigma and seed at 400, 200 and 100 Hz: per step, the two samples
    # taken at theta0 before theta_hat moves weighed T each, and the curvature the fit learns
    # from the path (and so where the approach brakes) changed with T: this seed settled in
    # 4.36, 0.32 and 0.21 s.
    settle = {dt: compute_metrics(_run(monkeypatch, dt, 0.05)[0])['settle_time']
              for dt in (0.0025, 0.005, 0.01)}
    assert None not in settle.values(), settle
    assert max(settle.values()) - min(settle.values()) < 0.03, settle
    assert max(settle.values()) <= 0.21, settle

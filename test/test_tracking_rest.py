"""
The tracking RLS-ES's refit at rest (``rest_refit``): a landing's model local in position.

Its fit recovers a cubic map's gradient and curvature exactly; its gate sees a map that is
not quadratic and no other; on the paper scalar map from starts other than the study's it
refits and settles where the path-learnt model creeps; on a quadratic map it changes nothing;
its state round-trips and a stacked batch equals its single runs.
"""

import os

import numpy as np
import pytest
from rlses_ros.analysis.metrics import settle_time
from rlses_ros.core.registry import build, executable
from rlses_ros.core.rls_tracking import TrackingRLSEstimator
from rlses_ros.core.rls_tracking_rest import cubic_evidence, cubic_triples, kernel_fit
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate
from tracking_helpers import assert_batch_equals_singles, copied_mid_run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCALAR = os.path.join(ROOT, 'config', 'scalar_rls.yaml')
VECTOR = os.path.join(ROOT, 'config', 'vector_rls.yaml')
QUADRATIC = ['plant.map=quadratic', 'plant.u_star=[0.3]', 'plant.curvature=[100.0]']


def run(theta0, seed, duration, on, extra=()):
    """Return (RunData, the estimator at the end) of the scalar study from theta0."""
    seen = {}

    def hook(plant, est, t, y, theta, dither):
        seen['est'] = est

    r = simulate(SCALAR, seed=seed, duration=duration, before_update=hook,
                 overrides=[f'/**.theta0=[{theta0}]', f'estimator.rest_refit={on}']
                 + list(extra))
    return r, seen['est']


def settle(r):
    """Return the settle time (inf: never) of a run."""
    st = settle_time(r.t, r.theta_hat, np.asarray(r.theta_star, dtype=float))
    return np.inf if st is None else st


def test_the_fit_recovers_a_cubic_map_s_gradient_and_curvature_exactly():
    """Noise-free samples of a cubic in N 2 (dither units): g, H at the centre, every factor."""
    est = TrackingRLSEstimator(2, 0.01)
    a, c = np.array([0.02, 0.05]), np.array([0.3, -0.1])
    rng = np.random.default_rng(3)
    d = rng.uniform(-3.0, 3.0, (200, 2))
    g, H = np.array([0.4, -0.7]), np.array([[-1.5, 0.3], [0.3, -0.8]])
    y = 2.0 + d @ g + 0.5 * np.einsum('ki,ij,kj->k', d, H, d) + 0.05 * d[:, 0] ** 3 \
        - 0.02 * d[:, 0] * d[:, 1] ** 2
    x, P = kernel_fit(est, cubic_triples(2), c + a * d, y, c, a, est.w)
    g_fit, H_fit = est.unpack(x)
    np.testing.assert_allclose(g_fit, g, atol=1e-7)
    np.testing.assert_allclose(H_fit, H, atol=1e-7)
    # the level: the mean over the dither (the regressor delta_i^2/2 - 1/4)
    assert x[0] == pytest.approx(2.0 + 0.25 * (H[0, 0] + H[1, 1]), abs=1e-7)
    assert np.all(np.linalg.eigvalsh(P[:-1, :-1]) > 0)


def test_the_gate_sees_a_map_that_is_not_quadratic_and_no_other():
    """The cubic terms' drop of the residuals: the noise's on a quadratic, large on a cubic."""
    est = TrackingRLSEstimator(1, 0.01)
    a, c = np.array([0.02]), np.array([0.1])
    rng = np.random.default_rng(5)
    d = rng.uniform(-8.0, 2.0, (400, 1))
    noise = 0.05 * rng.standard_normal(400)
    quad = 1.0 - 0.1 * d[:, 0] ** 2 + noise
    drops = cubic_evidence(est, cubic_triples(1), c + a * d, quad, c, a)
    assert 0.0 <= drops < 0.0025 * 10.5                 # below sigma^2 x the z 3 quantile
    cubic = quad + 0.01 * d[:, 0] ** 3
    assert cubic_evidence(est, cubic_triples(1), c + a * d, cubic, c, a) > 100 * 0.0025


def test_off_by_default_and_off_leaves_no_state():
    assert executable('rls_estimator').resolve({'theta0': [0.0]})['rest_refit'] is False
    est = TrackingRLSEstimator(1, 0.01)
    assert est.refits == 0 and not any(k.startswith('rf_') for k in est.state())


@pytest.mark.parametrize('theta0, seeds, bound',
                         [(0.0884, (2, 10), 1.0), (-0.0684, (3, 5), 1.6)])
def test_other_starts_on_the_paper_scalar_map_refit_and_settle(theta0, seeds, bound):
    """Half and 1.5 x the study's distance (start_distance.py s 0.5, 1.5): seeded runs."""
    for seed in seeds:
        off, est_off = run(theta0, seed, 12.0, 'false')
        on, est = run(theta0, seed, 12.0, 'true')
        assert settle(on) <= bound < 3.5 <= settle(off), seed
        assert est.refits >= 1 and est_off.refits == 0
        assert est.restarts == 0                        # a refit is not a detected change


def test_a_quadratic_map_is_not_refit_and_the_run_is_unchanged():
    """From 14 dither amplitudes: the path-learnt model is exact, so it is kept bit for bit."""
    for seed in (1, 2):
        off, _ = run(0.01, seed, 6.0, 'false', QUADRATIC)
        on, est = run(0.01, seed, 6.0, 'true', QUADRATIC)
        assert est.refits == 0
        np.testing.assert_array_equal(on.theta_hat, off.theta_hat)


def test_the_state_round_trips_mid_run_and_the_run_continues_identically():
    """A copy made from state() after the refit continues bit for bit."""
    sc = load_scenario(SCALAR).with_overrides([('/**', 'theta0', [-0.0684]),
                                               ('estimator', 'rest_refit', True)])

    def before(est, copy):                        # the state to copy carries a refit
        assert est.refits >= 1

    est, copy, p = copied_mid_run(sc, 2, 4.0, 'static_map_plant', 400, 250, before)
    assert copy.refits == est.refits
    np.testing.assert_array_equal(copy.x, est.x)
    off = build('rls_estimator', dict(p, rest_refit=False))
    fresh = build('rls_estimator', p)
    fresh.set_state(off.state())                       # no refit state: starts afresh
    assert fresh.rf_count == 0


def test_a_stacked_batch_with_refits_equals_its_single_runs():
    """Rows that refit, rows that do not, N 1 and N 2: strict stacking."""
    sc = load_scenario(SCALAR).with_overrides([('estimator', 'rest_refit', True)])
    vec = load_scenario(VECTOR).with_overrides([('estimator', 'rest_refit', True),
                                                ('/**', 'theta0', [0.3, 0.5])])
    items = [(sc.with_overrides([('/**', 'theta0', [th])]), seed, 3.0)
             for th, seed in ((-0.0684, 2), (0.0884, 3), (0.01, 1), (-0.0684, 4))]
    items += [(vec, 1, 3.0), (vec, 2, 3.0)]
    assert_batch_equals_singles(items)


def test_a_detected_change_empties_the_buffer_and_a_refit_does_not():
    """After a detected change the buffer holds the new map only; a stacked row its own."""
    est = TrackingRLSEstimator(1, 0.01, rest_refit=True)
    est.rf_count, est.rf_cen[:5], est.rf_origin[:] = 5, 0.1, 0.1
    y_bm = np.ones((2, 1))
    est._restart(y_bm, np.array([True]), detected=False)          # a refit's restart
    assert est.rf_count == 5 and np.isfinite(est.rf_origin).all()
    est._restart(y_bm, np.array([True]))                          # a detected change
    assert est.rf_count == 0 and np.isnan(est.rf_cen).all() and np.isnan(est.rf_origin).all()
    rows = [TrackingRLSEstimator(1, 0.01, rest_refit=True) for _ in range(2)]
    for e in rows:
        e.rf_count, e.rf_cen[:5], e.rf_origin[:] = 5, 0.1, 0.1
    batch = TrackingRLSEstimator.stack(rows)
    batch._restart(np.ones((2, 2, 1)), np.array([[False], [True]]))
    assert batch.rf_count.tolist() == [5, 0]
    assert np.isfinite(batch.rf_cen[0, :5]).all() and np.isnan(batch.rf_cen[1]).all()
    assert np.isfinite(batch.rf_origin[0]).all() and np.isnan(batch.rf_origin[1]).all()


def test_after_a_step_of_a_quadratic_map_the_buffer_of_one_map_is_not_refit():
    """The optimum steps 5 a at 4 s: seed 3's two-map buffer refit; the new map's alone not."""
    step = QUADRATIC + ['plant.optimum_shift_kind=step', 'plant.optimum_shift=[0.1]',
                        'plant.optimum_shift_time=4.0']
    for seed in (1, 3):
        off, _ = run(0.3, seed, 8.0, 'false', step)
        on, est = run(0.3, seed, 8.0, 'true', step)
        assert est.restarts == 1 and est.refits == 0, seed
        np.testing.assert_array_equal(on.theta_hat, off.theta_hat)


def test_a_stacked_batch_with_a_change_and_refits_equals_its_single_runs():
    """The paper scalar step (theta* + 0.1 at 3 s): a change, then a refit of one map."""
    sc = load_scenario(SCALAR).with_overrides([
        ('estimator', 'rest_refit', True), ('plant', 'optimum_shift_kind', 'step'),
        ('plant', 'optimum_shift', [0.1]), ('plant', 'optimum_shift_time', 3.0)])
    assert_batch_equals_singles([(sc, seed, 5.0) for seed in (1, 2, 3)])

"""
The tracking RLS-ES's lag test (``lag_test``): off it changes nothing, on it tells the lag.

The dynamic study (config/dynamic_rls.yaml, told input_lags [0.1]) behind a lag it is not
told: with the lag test the estimator retells the lag it finds and settles where the told
model does not; its state round-trips mid-run; a stacked batch equals its single runs.
"""

import os

import numpy as np
import pytest
from rlses_ros.analysis.metrics import settle_time
from rlses_ros.core.errors import ParameterRangeError
from rlses_ros.core.registry import build, executable
from rlses_ros.core.rls_tracking import TrackingRLSEstimator
from rlses_ros.core.rls_tracking_lag import LAG_GRID
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate
from tracking_helpers import assert_batch_equals_singles, copied_mid_run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DYNAMIC = os.path.join(ROOT, 'config', 'dynamic_rls.yaml')
ON, OFF = ['estimator.lag_test=true'], ['estimator.lag_test=false']


def run(tau, seed, duration, extra=OFF):
    """Return (RunData, the estimator at the end) of the dynamic study behind tau."""
    seen = {}

    def hook(plant, est, t, y, theta, dither):
        seen['est'] = est

    r = simulate(DYNAMIC, seed=seed, duration=duration,
                 overrides=[f'plant.tau={tau}'] + list(extra), before_update=hook)
    return r, seen['est']


def settle(r):
    """Return the settle time (inf: never) of a run."""
    st = settle_time(r.t, r.theta_hat, np.asarray(r.theta_star, dtype=float))
    return np.inf if st is None else st


def test_lag_test_off_is_the_estimator_of_before_bit_for_bit():
    """Off (the default), the run equals the one before the lag test existed (pinned)."""
    assert executable('rls_estimator').resolve({'theta0': [0.0]})['lag_test'] is False
    r, est = run(0.3, 3, 6.0)
    # the values of main 252df51 (before the lag test), this run
    assert r.theta_hat[-1, 0] == pytest.approx(0.20867927106674541, abs=1e-12)
    assert r.theta_hat[300, 0] == pytest.approx(0.21399565234618637, abs=1e-12)
    assert float(np.sum(r.theta_hat)) == pytest.approx(122.55895196768336, abs=1e-9)
    assert not any(k.startswith('lt_') for k in est.state())
    on, _ = run(0.3, 3, 6.0, ON)
    assert abs(on.theta_hat[-1, 0] - r.theta_hat[-1, 0]) > 1e-3   # (the pin can fail)


@pytest.mark.parametrize('tau, bound', [(0.02, 3.5), (0.3, 5.0)])
def test_an_untold_lag_is_retold_and_settles_where_the_told_model_does_not(tau, bound):
    for seed in (1, 2):
        off, told = run(tau, seed, 8.0)
        on, est = run(tau, seed, 8.0, ON)
        assert settle(off) == np.inf and told.lag == 0.1       # the defaults: not in 8 s
        assert settle(on) <= bound, seed
        # the retold lag: within two grid steps (1.25^2) of the grid's lag nearest tau
        grid = np.array(LAG_GRID[1:])
        near = grid[np.argmin(np.abs(np.log(grid / tau)))]
        assert abs(np.log(est.lag / near)) <= 2 * np.log(1.25) + 1e-6, (seed, est.lag)
        assert est.lt_retold and est.restarts >= 1
        assert np.all(est.lags == est.lag) and est.alpha[0] == pytest.approx(
            -np.expm1(-0.01 / est.lag))


def test_after_a_retell_the_step_is_taken_from_theta_hat_not_the_lagged_centre():
    """
    Retold, the output is the Newton step from c plus (c - theta_hat); before, the step.

    theta_hat' then goes to the model's optimum c + Delta (a Smith predictor with the
    retold lag), exactly: the term's sign and factor 1 pinned on every retold sample.
    """
    rec, seen = [], {}

    def hook(plant, est, t, y, theta, dither):
        if 'est' not in seen:
            seen['est'] = est
            newton = est._step

            def step(*args):
                out = newton(*args)
                rec.append((np.array(out) * est._a, np.array(est._pick(est.centre)),
                            bool(est.lt_retold), seen['theta_hat']))
                return out
            est._step = step
        seen['theta_hat'] = np.asarray(theta, dtype=float) - dither.value   # of this update

    r = simulate(DYNAMIC, seed=1, duration=4.0, overrides=['plant.tau=0.3'] + ON,
                 before_update=hook)
    newton = np.array([e[0] for e in rec])
    c = np.array([e[1] for e in rec])
    retold = np.array([e[2] for e in rec])
    th = np.array([e[3] for e in rec])
    out = r.gradient
    assert len(rec) == len(out)
    assert retold.any() and not retold.all()
    np.testing.assert_array_equal(out[~retold], newton[~retold])
    np.testing.assert_allclose(out[retold], (newton + c - th)[retold], rtol=0, atol=1e-15)
    moving = retold & (np.abs(c - th)[:, 0] > 0.5 * 0.02)     # half a dither amplitude
    assert moving.sum() > 20                                  # (the term is not negligible)


def test_the_told_lag_is_kept_where_it_is_the_plant_s():
    """The study's own plant (tau 0.1, told 0.1): no restart, the same run as without."""
    off, _ = run(0.1, 2, 6.0)
    on, est = run(0.1, 2, 6.0, ON)
    assert not est.lt_retold and est.lag == 0.1 and est.restarts == 0
    np.testing.assert_array_equal(on.theta_hat, off.theta_hat)


def test_the_state_round_trips_mid_run_and_the_run_continues_identically():
    """A copy made from state() after the retell, mid-rest, continues bit for bit."""
    sc = load_scenario(DYNAMIC).with_overrides([('plant', 'tau', 0.3),
                                                ('estimator', 'lag_test', True)])

    def before(est, copy):                        # after the first retell (2.4-2.6 s)
        assert est.lt_retold and est.lag != 0.1
        assert copy.lag == 0.1

    def after(est, copy):
        assert copy.lag == est.lag

    est, copy, p = copied_mid_run(sc, 1, 6.0, 'dynamic_plant', 600, 300, before, after)
    assert copy.restarts == est.restarts and copy.restarts > 0
    np.testing.assert_array_equal(copy.x, est.x)
    # a state without the lag test (lag_test off) starts the test afresh, the told lag
    off = build('rls_estimator', dict(p, lag_test=False))
    fresh = build('rls_estimator', p)
    fresh.set_state(off.state())
    assert fresh.lag == 0.1 and fresh.lt_count == 0


def test_a_stacked_batch_with_the_lag_test_equals_its_single_runs():
    """Rows that retell, rows that keep the told lag, N 1 and N 2: strict stacking."""
    dyn = load_scenario(DYNAMIC).with_overrides([('estimator', 'lag_test', True)])
    vec = load_scenario(os.path.join(ROOT, 'config', 'vector_rls.yaml')).with_overrides(
        [('estimator', 'lag_test', True)])
    items = [(dyn.with_overrides([('plant', 'tau', tau)]), seed, 4.0)
             for tau, seed in ((0.02, 1), (0.1, 2), (0.3, 3), (0.02, 4))]
    items += [(vec, 1, 2.0), (vec, 2, 2.0)]
    bank = dyn.with_overrides([('estimator', 'input_lags', [0.0, 0.1, 0.3])])
    items += [(bank.with_overrides([('plant', 'tau', 0.02)]), 5, 3.0), (bank, 6, 3.0)]
    batch = assert_batch_equals_singles(items)
    moved = [np.ptp(b.theta_hat[len(b.t) // 2:, 0]) for b in batch[:4]]
    assert len(set(np.round(moved, 12))) == 4                         # the rows differ


def test_bad_lag_test_values_name_themselves():
    rls = executable('rls_estimator')
    with pytest.raises(ParameterRangeError, match='lag_candidates.*strictly increasing'):
        TrackingRLSEstimator(1, 0.01, lag_test=True, lag_candidates=[0.1, 0.05])
    with pytest.raises(ParameterRangeError, match='lag_candidates.*at least three'):
        TrackingRLSEstimator(1, 0.01, lag_test=True, lag_candidates=[0.0, 0.1])
    with pytest.raises(ParameterRangeError, match='lag_test_memory.*> 0'):
        rls.resolve({'theta0': [0.0], 'lag_test_memory': 0.0})
    with pytest.raises(ParameterRangeError, match='lag_candidates.*>= 0'):
        rls.resolve({'theta0': [0.0], 'lag_candidates': [-0.1, 0.2]})
    # N > 2: inactive (the told lags), so that a scenario with lag_test on runs at any N
    assert TrackingRLSEstimator(3, 0.01, lag_test=True).lag_test is False
    assert 'lt_pos' not in TrackingRLSEstimator(3, 0.01, lag_test=True).state()


def test_the_checks_of_a_lag_test_its_dof_the_grid_s_ends_and_the_travel_held():
    """The dof is n - q; a best lag at either grid end keeps the own lag; the travel held."""
    rng = np.random.default_rng(5)
    for n, q in ((1, 7), (2, 28)):
        est = TrackingRLSEstimator(n, 0.01, lag_test=True)
        pos = rng.normal(size=(300, est.cand_lags.size, n))
        _, _, dof = est._lag_choose(pos, rng.normal(size=300), np.ones(n), 3)
        assert dof == 300 - q
    est = TrackingRLSEstimator(1, 0.01, lag_test=True)
    L = est.lt_grid
    for best in (0, L - 1, 5):
        scores = np.full(est.cand_lags.size, 10.0)
        scores[best] = 1.0
        assert est._lag_span(scores, 300, best, L) == (L if best in (0, L - 1) else best)
    # the travel counts only as far as the buffer's centres: a creep of 3 a over 10 s
    # (0.3 a/s, below the rest speed) rests and is far from its origin, but not a path
    est.reset()
    est._a = np.ones(1)
    K = est.lt_memory
    for k in range(1000):
        est.centre = np.full((est.m, 1), 0.003 * k)
        est.lt_head = (k + 1) % K
        due, _ = est._lag_due(np.zeros(est.m))
        assert not due, k
    est.centre = np.full((est.m, 1), 3.0 + 2.5)          # a jump the buffer holds: due
    est.lt_still = est.lt_rest - 1                         # (this sample: rested enough)
    est.lt_head = (1000 + 1) % K
    assert est._lag_due(np.zeros(est.m))[0]


def test_a_loop_that_swings_is_tested_once_at_its_turn_and_a_run_on_is_not():
    """At rest 0.4 s, a move of 3 a in 0.2 s, then back at 5 a/s: one test due; on: none."""
    for back in (True, False):
        est = TrackingRLSEstimator(1, 0.01, lag_test=True)
        est.reset()
        est._a = np.ones(1)
        K, due_at = est.lt_memory, []
        for k in range(160):
            x = 0.15 * min(max(k - 40, 0), 20) + (-0.05 if back else 0.15) * max(k - 60, 0)
            est.centre = np.full((est.m, 1), x)
            est.lt_head = (k + 1) % K
            if est._lag_due(np.full(est.m, 1e3))[0]:                  # moving: no rest
                due_at.append(k)
        # j samples after the turn (k 60 + j): the last 20 samples' move 3 - 0.2 j points
        # back, the 20 before moved 0.15 j >= 1 a, the return 0.2 j - 3 >= a quarter of it
        # first at j 19 (a return of 0.8 a), where theta_hat is 2.05 a from the origin
        assert due_at == ([79] if back else []), due_at


def test_a_retell_is_refused_where_the_near_best_lags_reach_a_grid_guard():
    """Best next to an end, the end within the margin: own kept; the end clearly worse: told."""
    est = TrackingRLSEstimator(1, 0.01, lag_test=True)
    L, dof = est.lt_grid, 300
    for best, guard in ((L - 2, L - 1), (1, 0)):
        scores = np.full(est.cand_lags.size, 10.0)
        scores[best] = 1.0
        scores[guard] = 1.0 + 0.5 * 16.0 / dof                       # inside the margin
        assert est._lag_span(scores, dof, best, L) == L
        assert est._lag_span(scores, dof, best, L, guard=False) == best  # not asked for
        scores[guard] = 1.0 + 2.0 * 16.0 / dof                       # outside it
        assert est._lag_span(scores, dof, best, L) == best

"""
The batch simulator against the single-run simulator it must equal.

Every shipped scenario (default design and the paper's scheme, every study), several seeds
and per-run parameters in one batch: each run's arrays equal those of ``simulate`` of that
run to 1e-12 (in practice bit for bit).  Which scenarios run a component row by row (none
of the shipped ones now: every core they use stacks) is pinned scenario by scenario, so no
core loses its stacked form unnoticed.  Also: runs of
different kinds in one call, a run that fails among good ones, a core that cannot be
stacked (row by row in the same loop), plants that change (per-row shifts, offsets, roads)
and the stacked cores' own contract (stacking a single core changes nothing).
"""

import glob
import os

import numpy as np
from plant_sim_nodes.maps import StaticMapPlant
import pytest
from rlses_ros.core.batch import row_by_row, simulate_batch
from rlses_ros.core.controller import ESController
from rlses_ros.core.dither import Dither, DitherSample
from rlses_ros.core.newton_demod import NewtonDemodulationEstimator
from rlses_ros.core.rls import RecursiveLeastSquares
from rlses_ros.core.rls_tracking import TrackingRLSEstimator
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate
from rlses_ros.core.stacking import matvec, vecdot

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: every shipped scenario with an offline model (not those of your own system, plant: none)
SCENARIOS = sorted(p for p in glob.glob(os.path.join(ROOT, 'config', '*.yaml'))
                   + glob.glob(os.path.join(ROOT, 'config', 'paper', '*.yaml'))
                   if not load_scenario(p).own_system)
FIELDS = ('t', 'y', 'y_true', 'theta', 'theta_hat', 'gradient', 'stamps')
#: the issue's bound; the cores are written so that a batch row is the single run exactly
TOL = 1e-12
#: the components each shipped scenario runs row by row in a batch (no stacked form): none;
#: every shipped scenario (the tracking RLS, the default model of rls_estimator, and the
#: Newton-based ES too) stacks every core
ROW_BY_ROW = {}


def single_run(scenario, seed, duration):
    """Return ``simulate`` of one run (overflows of runaway runs are not errors)."""
    with np.errstate(all='ignore'):
        return simulate(scenario, seed, duration)


def assert_same_run(batch, single):
    """Assert two RunData are equal (to TOL), field by field, plant fields included."""
    assert not isinstance(batch, Exception), batch
    for name in FIELDS:
        a, b = np.asarray(getattr(batch, name)), np.asarray(getattr(single, name))
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL, err_msg=name)
    assert set(batch.plant) == set(single.plant)
    for name in single.plant:
        np.testing.assert_allclose(batch.plant[name], single.plant[name], rtol=0, atol=TOL,
                                   err_msg=name)
    assert batch.plant_info == single.plant_info
    assert batch.run_info == single.run_info


def variants(path):
    """Return (scenario, seed, duration) of 4 runs that differ in seed and parameters."""
    base = load_scenario(path)
    abs_run = 'abs' in os.path.basename(path)
    duration = 5.0 if abs_run else 2.0      # the default ABS runs end at their stop (~3.8 s)
    gain = base.params('controller').get('gain', 10.0)
    scaled = [[g * 0.5 for g in gain] if isinstance(gain, list) else gain * 0.5]
    noise = base.params('plant').get('noise_sigma', 0.1)
    return [(base, 1, duration), (base, 2, duration),
            (base.with_overrides([('controller', 'gain', scaled[0])]), 3, duration),
            (base.with_overrides([('plant', 'noise_sigma', 2.0 * noise)]), 4, duration)]


@pytest.mark.parametrize('path', SCENARIOS, ids=[os.path.relpath(p, ROOT) for p in SCENARIOS])
def test_a_batch_equals_the_single_runs_of_every_shipped_scenario(path):
    assert row_by_row(path) == ROW_BY_ROW.get(os.path.relpath(path, ROOT), ())
    items = variants(path)
    batch = simulate_batch(items, strict=True)      # every stackable core stacked, no fallback
    for item, run in zip(items, batch):
        assert_same_run(run, single_run(*item))
    # the runs differ (else the comparison could not see rows mixed up)
    assert not np.array_equal(batch[0].y, batch[1].y)


def test_runs_of_different_kinds_in_one_call_keep_their_order_and_values():
    paths = [os.path.join(ROOT, 'config', name) for name in (
        'scalar_rls.yaml', 'abs_classical.yaml', 'vector_classical.yaml', 'scalar_classical.yaml',
        'abs_classical.yaml')]
    items = [(load_scenario(p), seed, 1.5 if 'abs' not in p else 5.0)
             for p, seed in zip(paths, (5, 6, 7, 8, 9))]
    batch = simulate_batch(items)
    for item, run in zip(items, batch):
        assert_same_run(run, single_run(*item))
    assert len(batch[1].t) != len(batch[0].t)      # an ABS run ends at its own stop


def test_a_failing_run_reports_its_error_and_the_others_are_unchanged():
    base = load_scenario(os.path.join(ROOT, 'config', 'scalar_classical.yaml'))
    bad = base.with_overrides([('/**', 'dither_amplitude', [0.0])])   # M = 2/a: fails at step 0
    unknown = base.with_overrides([('estimator', 'no_such_parameter', 1.0)])
    items = [(base, 1, 1.0), (bad, 2, 1.0), (base, 3, 1.0), (unknown, 4, 1.0)]
    batch = simulate_batch(items)
    assert isinstance(batch[1], Exception) and 'dither_amplitude' in str(batch[1])
    assert isinstance(batch[3], Exception) and 'no_such_parameter' in str(batch[3])
    assert_same_run(batch[0], single_run(*items[0]))
    assert_same_run(batch[2], single_run(*items[2]))


def test_cores_that_do_not_stack_run_row_by_row_in_the_same_loop(monkeypatch):
    monkeypatch.setattr(StaticMapPlant, 'batch_key', lambda self: None)
    base = load_scenario(os.path.join(ROOT, 'config', 'vector_classical.yaml'))
    items = [(base, seed, 1.0) for seed in (1, 2, 3)]
    for item, run in zip(items, simulate_batch(items)):
        assert_same_run(run, single_run(*item))
    with pytest.raises(TypeError, match='StaticMapPlant: cannot be stacked'):
        simulate_batch(items, strict=True)


def test_a_batch_split_differently_gives_the_same_runs():
    base = load_scenario(os.path.join(ROOT, 'config', 'paper', 'vector_rls.yaml'))
    items = [(base, seed, 1.0) for seed in range(1, 6)]
    whole = simulate_batch(items)
    split = simulate_batch(items, batch_max=2)
    for a, b in zip(whole, split):
        assert_same_run(a, b)


def test_products_over_the_last_axes_equal_the_single_products_bit_for_bit():
    rng = np.random.default_rng(7)
    A, x, y = rng.standard_normal((9, 6, 6)), rng.standard_normal((9, 6)), rng.standard_normal(
        (9, 6))
    for i in range(9):
        assert matvec(A, x)[i].tolist() == (A[i] @ x[i]).tolist()
        assert vecdot(x, y)[i] == x[i] @ y[i]


def test_stacked_controller_and_rls_rows_follow_their_own_parameters():
    c1 = ESController([0.0, 1.0], 0.01, gain=2.0, dither_amplitude=[0.1, 0.2],
                      dither_frequency=[3.0, 5.0], theta_max=[0.5, 2.0])
    c2 = ESController([1.0, -1.0], 0.01, gain=[1.0, 4.0], rate_limit=0.5)
    both = ESController.stack([c1, c2])
    singles = [ESController([0.0, 1.0], 0.01, gain=2.0, dither_amplitude=[0.1, 0.2],
                            dither_frequency=[3.0, 5.0], theta_max=[0.5, 2.0]),
               ESController([1.0, -1.0], 0.01, gain=[1.0, 4.0], rate_limit=0.5)]
    r1 = RecursiveLeastSquares(2, 0.5, 100.0, 0.01, covariance_max=50.0)
    r2 = RecursiveLeastSquares(2, 2.0, [10.0, 1.0], 0.01, covariance_max=1e9)
    rls = RecursiveLeastSquares.stack([r1, r2])
    rls_singles = [RecursiveLeastSquares(2, 0.5, 100.0, 0.01, covariance_max=50.0),
                   RecursiveLeastSquares(2, 2.0, [10.0, 1.0], 0.01, covariance_max=1e9)]
    rng = np.random.default_rng(3)
    for k in range(200):
        t = 0.01 * k
        theta, sample = both.output(t)
        g = rng.standard_normal((2, 2)) * 30.0
        both.update(g)
        phi, z = rng.standard_normal((2, 2)), rng.standard_normal(2)
        rls.update(z, phi)
        for i, (c, r) in enumerate(zip(singles, rls_singles)):
            th, s = c.output(t)
            assert theta[i].tolist() == th.tolist()
            assert sample.unit[i].tolist() == s.unit.tolist()
            c.update(g[i])
            r.update(z[i], phi[i])
            assert both.theta_hat[i].tolist() == c.theta_hat.tolist()
            assert rls.x[i].tolist() == r.x.tolist() and rls.P[i].tolist() == r.P.tolist()
    # the bounds, the rate limit and the wind-up guard acted, each in its own row only
    assert both.saturation_count.tolist() == [singles[0].saturation_count, 0] and \
        singles[0].saturation_count > 0
    assert both.rate_limited_count.tolist() == [0, singles[1].rate_limited_count] and \
        singles[1].rate_limited_count > 0
    assert rls.forgetting_suspended.tolist() == [rls_singles[0].forgetting_suspended, 0] and \
        rls_singles[0].forgetting_suspended > 0


def test_estimators_of_several_layouts_and_a_diverging_run_share_one_loop():
    base = load_scenario(os.path.join(ROOT, 'config', 'vector_rls.yaml')).with_overrides(
        [('estimator', 'model', 'quadratic'), ('estimator', 'output', 'newton')])
    assert row_by_row(base) == ()
    variants = [[], [('estimator', 'hessian', 'diagonal')],
                [('estimator', 'distance_forgetting', 0.0)],
                [('estimator', 'trust_radius', 1.0), ('controller', 'gain', [3.0, 20.0])],
                [('estimator', 'output', 'gradient'), ('controller', 'gain', 0.05)],
                [('controller', 'gain', 1e9)],                       # runs away
                [('estimator', 'covariance_max', 1e3)]]
    items = [(base.with_overrides(ov), seed, 1.5) for seed, ov in enumerate(variants, 1)]
    batch = simulate_batch(items, strict=True)
    for item, run in zip(items, batch):
        assert_same_run(run, single_run(*item))
    assert np.max(np.abs(batch[5].theta_hat[-1])) > 1e3       # ran away (P overflows)
    assert np.max(np.abs(batch[0].theta_hat[-1] - [0.2, 0.3])) < 0.02


def test_plants_that_change_batch_row_by_row_parameters_bit_for_bit():
    """Optimum shifts, output offsets and drifts, road changes: per-row values, stacked."""
    scalar = load_scenario(os.path.join(ROOT, 'config', 'scalar_classical.yaml'))
    changes = [[],
               [('plant', 'optimum_shift_kind', 'step'), ('plant', 'optimum_shift', [0.1]),
                ('plant', 'optimum_shift_time', 0.5)],
               [('plant', 'optimum_shift_kind', 'step'), ('plant', 'optimum_shift', [-0.2]),
                ('plant', 'optimum_shift_time', 1.0)],
               [('plant', 'optimum_shift_kind', 'sine'), ('plant', 'optimum_shift', [0.05]),
                ('plant', 'optimum_shift_frequency', 3.0)],
               [('plant', 'optimum_shift_kind', 'sine'), ('plant', 'optimum_shift', [0.02]),
                ('plant', 'optimum_shift_frequency', 7.0), ('plant', 'optimum_shift_time', 0.3)],
               [('plant', 'output_offset', 1.0), ('plant', 'output_offset_time', 0.7)],
               [('plant', 'output_drift', 0.2)],
               [('plant', 'output_offset', -3.0), ('plant', 'output_drift', 0.5),
                ('plant', 'output_offset_time', 0.2)]]
    dynamic = load_scenario(os.path.join(ROOT, 'config', 'dynamic_classical.yaml'))
    ramp = [('plant', 'optimum_shift_kind', 'ramp'), ('plant', 'optimum_shift', [0.1]),
            ('plant', 'optimum_shift_time', 0.4)]
    wheel = load_scenario(os.path.join(ROOT, 'config', 'abs_classical.yaml'))
    roads = [[], [('plant', 'road_change_distance', 20.0), ('plant', 'road_after', 'dry')],
             [('plant', 'road_change_distance', 35.0), ('plant', 'road_after', 'snow')],
             [('plant', 'road_change_distance', 10.0), ('plant', 'mu_max_after', 1.0),
              ('plant', 'lambda_star_after', 0.2)]]
    items = [(scalar.with_overrides(ov), seed, 2.0) for seed, ov in enumerate(changes, 1)]
    items += [(dynamic.with_overrides(ov), seed, 2.0) for seed, ov in ((1, ramp), (2, ramp))]
    items += [(wheel.with_overrides(ov), seed, 5.0) for seed, ov in enumerate(roads, 1)]
    batch = simulate_batch(items, strict=True)
    for item, run in zip(items, batch):
        assert_same_run(run, single_run(*item))
    # the rows did change as their own parameters say (theta*(t), y*(t), the road)
    star = [np.asarray(run.plant['theta_star_0']) for run in batch[:8]]
    assert np.ptp(star[0]) == 0.0 and star[1][-1] - star[1][0] == pytest.approx(0.1)
    assert star[2][-1] - star[2][0] == pytest.approx(-0.2)
    assert np.ptp(star[3]) > 0.09 and np.ptp(star[4]) < 0.05
    y_star = [np.asarray(run.plant['y_star']) for run in batch[:8]]
    assert y_star[5][-1] - y_star[5][0] == pytest.approx(1.0)
    assert y_star[6][-1] - y_star[6][0] == pytest.approx(0.2 * batch[6].t[-1])
    lam = [np.asarray(run.plant['lambda_star']) for run in batch[10:]]
    assert np.ptp(lam[0]) == 0.0 and lam[1][-1] > lam[1][0] and lam[2][-1] < lam[2][0]
    assert lam[3][-1] == 0.2


#: tracking estimators of one layout (N = 1, three lag models) that differ in every
#: parameter, and the plant each one sees: (input lag, optimum after 2 s, output step at 4 s)
TRACKING_ROWS = [
    ({}, (0.0, 0.45, 0.0)),
    ({'forgetting': 0.2, 'change_threshold': 0.0}, (0.0, 0.45, 0.0)),
    ({'step_significance': 2.0, 'identify_periods': 1, 'curvature_prior': 1e6},
     (0.1, 0.3, 1.0)),
    ({'distance_forgetting': 0.0, 'level_memory': 1.0, 'short_forgetting': 1.0},
     (0.3, 0.4, -2.0)),
    ({'change_threshold': 3.0, 'trust_radius': 2.0}, (0.1, 0.2, 0.5)),
    ({'jump_restart': True}, (0.0, 0.3, 1.0)),
]


def test_stacked_tracking_rows_detect_jump_restart_and_select_on_their_own():
    """Each row of a stacked tracking RLS is its single estimator, step by step, bit for bit."""
    T, lags = 0.01, [0.0, 0.1, 0.3]

    def make(i):
        return TrackingRLSEstimator(1, T, input_lags=lags, **TRACKING_ROWS[i][0])

    B = len(TRACKING_ROWS)
    singles = [make(i) for i in range(B)]
    stack = TrackingRLSEstimator.stack([make(i) for i in range(B)])
    rng = np.random.default_rng(5)
    theta_hat, seen = np.full(B, 0.25), np.full(B, 0.25)
    a = np.full((B, 1), 0.02)
    for k in range(700):
        t = k * T
        unit = np.sin(2 * np.pi * 7.0 * t + np.arange(B))[:, None]
        theta = theta_hat[:, None] + a * unit
        y = np.empty(B)
        for i, (_, (tau, star, offset)) in enumerate(TRACKING_ROWS):
            u_star = star if t >= 2.0 else 0.3
            y[i] = (1.0 + (offset if t >= 4.0 else 0.0) - 50.0 * (seen[i] - u_star) ** 2
                    + 0.002 * rng.standard_normal())
            seen[i] = theta[i, 0] if tau == 0 else seen[i] - np.expm1(-T / tau) * (
                theta[i, 0] - seen[i])
        out = stack.update(t, y, theta, DitherSample(unit, a))
        for i, est in enumerate(singles):
            single = est.update(t, float(y[i]), theta[i], DitherSample(unit[i], a[i]))
            assert out[i].tolist() == single.tolist(), (k, i)
        theta_hat = theta_hat + T * 10.0 * out[:, 0]
    for i, est in enumerate(singles):
        assert stack.x[i].tolist() == est.x.tolist() and stack.P[i].tolist() == est.P.tolist()
        assert stack.gradient[i].tolist() == est.gradient.tolist()
        assert stack.lag[i] == est.lag
    assert stack.restarts.tolist() == [e.restarts for e in singles]
    assert stack.level_jumps.tolist() == [e.level_jumps for e in singles]
    assert stack.selected.tolist() == [e.selected for e in singles]
    # the masks acted per row: a change test off (row 1) restarts nothing where others do,
    # level jumps where theta_hat comes to rest (rows 3 and 4, behind a 0.3 s lag without
    # distance forgetting and a change threshold 3 behind a lag, keep restarting and moving,
    # so their errors are too large for a jump), the lag models chosen differ by plant
    assert stack.restarts[1] == 0 and stack.restarts.max() > 0
    assert stack.level_jumps[[0, 1, 2, 5]].min() > 0 and stack.restarts[[3, 4]].min() > 10
    assert len(set(stack.selected.tolist())) > 1


def test_tracking_scenarios_with_changing_plants_batch_bit_for_bit():
    """The shipped *_rls scenarios (tracking RLS) with optimum shifts, offsets, a road change."""
    def rls(name):
        return load_scenario(os.path.join(ROOT, 'config', f'{name}_rls.yaml'))

    step = [('plant', 'optimum_shift_kind', 'step'), ('plant', 'optimum_shift_time', 1.0)]
    items = [(rls('scalar').with_overrides(step + [('plant', 'optimum_shift', [0.1])]), 1, 3.0),
             (rls('scalar').with_overrides([('plant', 'output_offset', 1.0),
                                            ('plant', 'output_offset_time', 1.0)]), 2, 3.0),
             (rls('scalar').with_overrides([('plant', 'output_drift', 0.3)]), 3, 3.0),
             (rls('scalar'), 4, 3.0),
             (rls('vector').with_overrides(step + [('plant', 'optimum_shift', [0.05, -0.05])]),
              1, 3.0),
             (rls('vector'), 2, 3.0),
             (rls('dynamic').with_overrides([('plant', 'optimum_shift_kind', 'ramp'),
                                             ('plant', 'optimum_shift', [0.1]),
                                             ('plant', 'optimum_shift_time', 0.5)]), 1, 3.0),
             (rls('dynamic').with_overrides([('estimator', 'input_lags', [0.0, 0.1, 0.3])]),
              2, 3.0),
             (rls('dynamic').with_overrides([('estimator', 'lag_test', True),   # retells at
                                             ('plant', 'tau', 0.02)]), 1, 3.0),  # 0.73 s
             (rls('dynamic').with_overrides([('estimator', 'lag_test', True)]), 2, 3.0),
             (rls('abs').with_overrides([('plant', 'road_change_distance', 20.0),
                                         ('plant', 'road_after', 'snow')]), 1, 5.0),
             (rls('abs'), 2, 5.0)]
    batch = simulate_batch(items, strict=True)
    for item, run in zip(items, batch):
        assert_same_run(run, single_run(*item))
    # the plants did change: theta*(t), y*(t), the road
    assert np.ptp(batch[0].plant['theta_star_0']) == pytest.approx(0.1)
    assert batch[1].plant['y_star'][-1] - batch[1].plant['y_star'][0] == pytest.approx(1.0)
    assert np.ptp(batch[10].plant['lambda_star']) > 0.0 == np.ptp(batch[11].plant['lambda_star'])


def test_stacked_newton_rows_project_and_filter_on_their_own():
    """Each row of a stacked Newton-ES is its single estimator: bounds, filters, projections."""
    T = 0.01
    rows = [{}, {'inverse_hessian_bounds': [0.05, 0.06]}, {'riccati_frequency': 5.0},
            {'initial_inverse_hessian': [-0.5, -0.02], 'highpass_frequency': 0.5}]
    layouts = [{}, {'lowpass_frequency': 3.0, 'hessian_lowpass_frequency': 1.0}]
    for layout in layouts:
        def make(i):
            return NewtonDemodulationEstimator(2, T, **rows[i], **layout)

        singles = [make(i) for i in range(len(rows))]
        stack = NewtonDemodulationEstimator.stack([make(i) for i in range(len(rows))])
        dither = Dither(2, [0.05, 0.05], [7.0, 11.0])
        rng = np.random.default_rng(2)
        for k in range(400):
            t = k * T
            sample = dither.sample(t)
            theta = np.array([0.1, -0.1]) + sample.value
            y = 1.0 - (theta[0] - 0.3) ** 2 - 2.0 * theta[1] ** 2 + 0.01 * rng.standard_normal(
                len(rows))
            unit = np.broadcast_to(sample.unit, (len(rows), 2))
            amp = np.broadcast_to(sample.amplitude, (len(rows), 2))
            out = stack.update(t, y, np.broadcast_to(theta, (len(rows), 2)),
                               DitherSample(unit, amp))
            for i, est in enumerate(singles):
                assert out[i].tolist() == est.update(t, float(y[i]), theta, sample).tolist()
        for i, est in enumerate(singles):
            assert stack.gamma[i].tolist() == est.gamma.tolist()
        assert stack.projections.tolist() == [e.projections for e in singles]
        assert stack.projections[1] > 0 and stack.projections.min() < stack.projections[1]

"""Plants that change, the tracking metrics, the tracking RLS-ES and the Newton-based ES."""

import numpy as np
from plant_sim_nodes.abs_wheel import ABSWheel
from plant_sim_nodes.dynamic import DynamicPlant
from plant_sim_nodes.maps import rotation_matrix, StaticMapPlant
from plant_sim_nodes.plant import PlantParameterError
import pytest
from rlses_ros.analysis.metrics import (compute_metrics, max_excursion, optimum_track,
                                        resettle_time, settle_time, time_in_band,
                                        tracking_rmse)
from rlses_ros.core.braking import G, ideal_distance
from rlses_ros.core.dither import Dither, DitherSample
from rlses_ros.core.errors import ParameterRangeError
from rlses_ros.core.newton_demod import demodulation_matrices, NewtonDemodulationEstimator
from rlses_ros.core.registry import executable
from rlses_ros.core.rls_tracking import TrackingRLSEstimator
from rlses_ros.core.scenario import load_scenario
from rlses_ros.core.simulator import simulate

QUAD = {'u_star': [0.3], 'curvature': [100.0], 'y_star': 1.0}


def truth(plant, t, theta):
    """Return the noise-free truth dict of one measurement."""
    return plant.measure(t, np.atleast_1d(theta))[1]


# -- plants that change ----------------------------------------------------------------------
@pytest.mark.parametrize('kind, expected', [
    ('step', {0.0: 0.3, 4.99: 0.3, 5.0: 0.4, 9.0: 0.4}),
    ('ramp', {0.0: 0.3, 5.0: 0.3, 7.0: 0.5, 9.5: 0.75}),
    ('sine', {4.0: 0.3, 5.0: 0.3, 5.0 + np.pi / 4: 0.4, 5.0 + 3 * np.pi / 4: 0.2}),
])
def test_the_optimum_moves_as_specified(kind, expected):
    """theta*(t) = theta*_0 + s(t), and the map is evaluated at u - s(t): y(theta*(t)) = y*."""
    change = {'kind': kind, 'shift': [0.1], 'shift_time': 5.0, 'frequency': 2.0}
    plant = StaticMapPlant('quadratic', change=change, **QUAD)
    for t, star in expected.items():
        fields = truth(plant, t, star)
        assert fields['theta_star_0'] == pytest.approx(star, abs=1e-12)
        assert fields['y_true'] == pytest.approx(1.0, abs=1e-12)          # at the optimum
        assert truth(plant, t, star + 0.1)['y_true'] == pytest.approx(1.0 - 0.5, abs=1e-9)
        assert fields['y_star'] == 1.0


def test_the_output_offset_and_drift_appear_in_y_true_and_y_star():
    change = {'offset': 1.0, 'drift': 0.2, 'offset_time': 2.0}
    plant = StaticMapPlant('quadratic', change=change, **QUAD)
    before, after = truth(plant, 1.99, 0.3), truth(plant, 4.0, 0.3)
    assert before['y_true'] == before['y_star'] == 1.0
    assert after['y_true'] == pytest.approx(1.0 + 1.0 + 0.2 * 2.0)       # y + o1 + d (t - to)
    assert after['y_star'] == pytest.approx(after['y_true'])
    assert after['theta_star_0'] == 0.3                                  # the optimum stays


def test_no_change_evaluates_the_map_exactly_as_before():
    plant = StaticMapPlant('paper_scalar')
    u = np.array([0.123])
    raw = plant.model.value(u, 0.0, plant.params)
    assert plant.value(u, 3.0) == raw                                    # bit for bit


def test_changes_are_validated():
    with pytest.raises(PlantParameterError, match='optimum_shift'):
        StaticMapPlant('quadratic', change={'kind': 'step', 'shift': []}, **QUAD)
    with pytest.raises(PlantParameterError, match='optimum_shift_kind'):
        StaticMapPlant('quadratic', change={'kind': 'jump', 'shift': [0.1]}, **QUAD)


def test_dynamic_plant_and_user_maps_carry_the_moving_optimum():
    change = {'kind': 'step', 'shift': [0.2, -0.1], 'shift_time': 1.0}
    plant = DynamicPlant('paper_vector', tau=0.1, theta0=[0.2, 0.3], change=change)
    assert plant.state_fields == ('x_0', 'x_1', 'theta_star_0', 'theta_star_1', 'y_star')
    late = truth(plant, 1.5, [0.2, 0.3])
    assert (late['theta_star_0'], late['theta_star_1']) == pytest.approx((0.4, 0.2))
    # y = h(x - s): the state x = [0.2, 0.3] is 0.2 and 0.1 off the moved optimum
    expected = plant.model.value(np.array([0.0, 0.4]), 0, plant.params)
    assert late['y_true'] == pytest.approx(expected)


def test_the_road_changes_after_the_distance_and_the_ideal_is_piecewise():
    wheel = ABSWheel(road='wet', road_after='dry', road_change_distance=20.0, noise_sigma=0.0)
    fields = truth(wheel, 0.0, [0.1])
    assert (fields['mu_max'], fields['lambda_star']) == (0.8, 0.131)
    t = 0.0
    while wheel.x[2] < 20.0:
        wheel.measure(t, [0.131])
        wheel.advance(t, [0.131], 0.01)
        t += 0.01
    fields = truth(wheel, t, [0.17])
    assert (fields['mu_max'], fields['lambda_star']) == (1.17, 0.17)
    v_c2 = 30.0 ** 2 - 2 * G * 0.8 * 20.0                                # speed^2 at 20 m
    expected = 20.0 + (v_c2 - 1.0) / (2 * G * 1.17)
    assert wheel.ideal_distance() == pytest.approx(expected, rel=1e-12)
    assert ideal_distance(30.0, 1.0, 0.8, G, 20.0, 1.17) == pytest.approx(expected, rel=1e-12)
    # a change beyond the ideal stop leaves the ideal of the first road
    assert ideal_distance(30.0, 1.0, 0.8, G, 100.0, 0.19) == ideal_distance(30.0, 1.0, 0.8)
    with pytest.raises(PlantParameterError, match='road_after'):
        ABSWheel(road_change_distance=10.0)


def test_rotated_quadratic_has_the_given_eigenvalues_and_power_map_a_flat_top():
    plant = StaticMapPlant('rotated_quadratic', u_star=[0.1, 0.2, 0.3],
                           curvature=[1.0, 10.0, 1000.0], rotation=0.7, y_star=2.0)
    hess = plant._eval['_hessian']
    np.testing.assert_allclose(np.linalg.eigvalsh(hess), [1.0, 10.0, 1000.0], rtol=1e-12)
    assert abs(hess[0, 1]) > 1.0                                          # a full Hessian
    q = rotation_matrix(3, 0.7)
    np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-12)
    d = np.array([0.01, -0.02, 0.005])
    assert plant.value(plant.optimum()[0] + d) == pytest.approx(2.0 - 0.5 * d @ hess @ d)
    flat = StaticMapPlant('power', u_star=[1.0], curvature=[1.0], exponent=4.0)
    assert flat.value([0.9]) == pytest.approx(-1e-4)


def test_a_changing_plant_runs_offline_with_its_optimum_in_the_record():
    """plant_state carries theta_star_<i> and y_star per step; the metrics use theta*(t)."""
    r = simulate('config/scalar_rls.yaml', seed=1, duration=1.0, overrides=[
        'plant.optimum_shift_kind=step', 'plant.optimum_shift=[0.05]',
        'plant.optimum_shift_time=0.5', 'plant.output_offset=2.0',
        'plant.output_offset_time=0.5'])
    star = optimum_track(r)
    assert star[49, 0] == pytest.approx(0.16688, abs=1e-5)
    assert star[50, 0] == pytest.approx(0.21688, abs=1e-5)
    assert r.plant['y_star'][50] == pytest.approx(r.plant['y_star'][49] + 2.0)


# -- tracking metrics ---------------------------------------------------------------------
T5 = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


def test_tracking_metrics_by_hand():
    star = np.array([[1.0], [1.0], [2.0], [2.0], [2.0], [2.0]])          # a step at t = 2
    est = np.array([[1.0], [1.01], [1.2], [1.99], [2.1], [2.01]])
    assert resettle_time(T5, est, star) == 3.0                           # inside from t = 5
    assert time_in_band(T5, est, star) == pytest.approx(4 / 6)          # rows 0, 1, 3, 5
    assert time_in_band(T5, est, star, start=3.0) == pytest.approx(2 / 3)
    err = np.array([0.0, 0.01, 0.8, 0.01, 0.1, 0.01])
    assert tracking_rmse(T5, est, star) == pytest.approx(np.sqrt(np.mean(err ** 2)))
    assert max_excursion(T5, est, star) == pytest.approx(0.8)           # after t = 0
    assert resettle_time(T5, est, np.ones((6, 1))) is None               # no change
    assert max_excursion(T5, [[5.0]] * 6, star) is None                  # never in the band


def test_settle_time_follows_the_moving_optimum():
    star = np.array([[1.0], [1.0], [2.0], [2.0], [2.0], [2.0]])
    est = np.array([[1.0], [1.0], [1.0], [2.0], [2.0], [2.0]])
    assert settle_time(T5, est, star) == 3.0
    assert settle_time(T5, est, 1.0) is None                             # constant optimum


# -- the tracking RLS-ES (model: tracking, the default) -------------------------------------
def quadratic_run(extra=(), duration=10.0, theta0=0.3, sigma=0.0, seed=1):
    """Run the default static-map design on y = 1 - 50 (u - 0.3)^2 (noise-free by default)."""
    return simulate('config/scalar_rls.yaml', seed=seed, duration=duration, overrides=[
        'plant.map=quadratic', 'plant.u_star=[0.3]', 'plant.curvature=[100.0]',
        'plant.y_star=1.0', f'plant.noise_sigma={sigma}', f'/**.theta0=[{theta0}]',
        *extra])


def test_resettles_after_an_optimum_step_about_as_fast_as_a_fresh_start():
    """Noise-free quadratic, theta* 0.3 -> 0.6 at 5 s: the change is detected, no 20 s wait."""
    step = quadratic_run(['plant.optimum_shift_kind=step', 'plant.optimum_shift=[0.3]',
                          'plant.optimum_shift_time=5.0'])
    fresh = quadratic_run(['plant.u_star=[0.6]'], duration=5.0)
    m = compute_metrics(step)
    st = settle_time(fresh.t, fresh.theta_hat, 0.6)
    assert st is not None and st < 0.7
    assert m['resettle_time'] is not None and m['resettle_time'] <= 1.5 * st
    assert abs(step.theta_hat[-1, 0] - 0.6) < 1e-3


def test_an_output_offset_or_drift_does_not_move_theta_hat():
    """Once at theta*, a +1 step of y (and a drift) is absorbed by the level."""
    for extra in (['plant.output_offset=1.0', 'plant.output_offset_time=4.0'],
                  ['plant.output_drift=0.3', 'plant.output_offset_time=4.0']):
        r = quadratic_run(extra, duration=8.0, theta0=0.0, sigma=0.02, seed=3)
        late = r.t >= 4.0
        assert np.max(np.abs(r.theta_hat[late, 0] - 0.3)) < 0.02 * 0.3, extra


def test_noise_free_misfit_is_no_level_jump_or_change():
    """
    Noise-free, the dynamic study's misfit is neither a level jump nor a change.

    The lagged, non-quadratic fit misses y by a slow periodic error that the
    difference-based noise estimate hardly sees; taken for a level jump and a change, the
    restarts limit-cycled around theta* from 12.6 s.
    """
    r = simulate('config/dynamic_rls.yaml', seed=1, duration=20.0,
                 overrides=['plant.noise_sigma=0.0'])
    late = r.t >= 3.0
    assert np.max(np.abs(r.theta_hat[late, 0] - 0.16688)) < 0.02 * 0.16688


@pytest.mark.parametrize('jump_restart', [False, True])
def test_a_level_jump_restarts_the_fit_only_with_jump_restart(jump_restart):
    """A step y + 1 at 2 s, theta_hat at rest at theta*: a level jump; a restart if asked."""
    T, a = 0.01, 0.02
    est = TrackingRLSEstimator(1, T, jump_restart=jump_restart)
    rng = np.random.default_rng(7)
    jumps_at = restarts_at = None
    for k in range(300):
        t = k * T
        unit = np.sin(2 * np.pi * 7.0 * t)
        theta = 0.3 + a * unit                         # theta_hat held at theta* = 0.3
        y = (1.0 + (1.0 if t >= 2.0 else 0.0) - 50.0 * (theta - 0.3) ** 2
             + 0.002 * rng.standard_normal())
        est.update(t, y, [theta], DitherSample(np.array([unit]), np.array([a])))
        if est.level_jumps and jumps_at is None:
            jumps_at = t
        if est.restarts and restarts_at is None:
            restarts_at = t
    assert jumps_at == pytest.approx(2.0)              # the step is a level jump at once
    if jump_restart:
        assert restarts_at == pytest.approx(2.0)       # ... and a fresh fit from there
        # the level (the mean of y over the dither) is the new one at once: 2 - 50 a^2 / 2
        assert est.x[0, 0, 0] == pytest.approx(2.0 - 25.0 * a * a, abs=0.003)
    else:
        assert restarts_at is None                     # the gradients agree: no change
    assert abs(est.gradient[0]) < 0.5                  # at theta* either way (true 0)


#: identification before the first step (the opt-in settings of docs/paper_reproduction.md)
IDENTIFY = ['estimator.identify_periods=1', 'estimator.step_significance=2.0',
            'estimator.curvature_prior=1000000.0']
#: noise-free starts at theta*: scenario, overrides (map), theta*
AT_OPTIMUM = {
    'quadratic': ('config/scalar_rls.yaml', ['plant.map=quadratic', 'plant.u_star=[0.3]',
                                             'plant.curvature=[100.0]', 'plant.y_star=1.0'],
                  [0.3]),
    'paper_scalar': ('config/scalar_rls.yaml', [], [0.16688]),
    'paper_vector': ('config/vector_rls.yaml', [], [0.2, 0.3]),
    'rotated': ('config/vector_rls.yaml', [
        'plant.map=rotated_quadratic', 'plant.u_star=[0.1, 0.2]', 'plant.curvature=[30.0, 300.0]',
        'plant.rotation=0.4', 'plant.y_star=-2.0'], [0.1, 0.2]),
}


def start_at_optimum(name, extra=(), seed=1, duration=3.0, before_update=None):
    """
    Return (run, max_excursion in dither amplitudes) of a start at theta*.

    Noise-free unless ``extra`` sets ``plant.noise_sigma`` (a later override wins).
    """
    path, map_args, star = AT_OPTIMUM[name]
    r = simulate(path, seed=seed, duration=duration, overrides=map_args + [
        f'/**.theta0={star}', 'plant.noise_sigma=0.0', *extra], before_update=before_update)
    return r, compute_metrics(r)['max_excursion'] / 0.02


@pytest.mark.parametrize('name', sorted(AT_OPTIMUM))
def test_no_start_up_kick_when_the_first_step_waits_for_the_model(name):
    """identify_periods 1, step_significance 2: a noise-free start at theta* stays there."""
    r, excursion = start_at_optimum(name, IDENTIFY)
    assert excursion <= 1.0                                   # the invariant
    assert excursion < 0.2                                    # measured 0.04-0.06
    star = np.asarray(r.plant_info['theta_star'])
    assert np.max(np.abs(r.theta_hat[-1] - star)) < 2e-3     # and it stays at theta*


@pytest.mark.parametrize('name', sorted(AT_OPTIMUM))
def test_no_start_up_kick_on_a_noise_free_map(name):
    """
    Defaults, noise-free, started at theta*: theta_hat stays within a dither amplitude.

    The curvature the prior holds at 0 leaks into g over the first part of a dither period
    and, without noise, that g is significant; the start-up rule asks the fit with a vague
    curvature prior whether the data carry g (docs/paper_reproduction.md, "Tracking").
    Without that check the kick was 1.7-2.8 dither amplitudes on these maps; with it 0.40-0.44
    (the second sample's step, before any data tell g from H).
    """
    r, excursion = start_at_optimum(name)
    assert excursion <= 1.0                                   # the invariant
    assert excursion < 0.6
    star = np.asarray(r.plant_info['theta_star'])
    assert np.max(np.abs(r.theta_hat[-1] - star)) < 3e-3       # measured <= 2.01e-3 at 3 s


def test_start_up_check_is_scale_free():
    """The same start at theta* with 10x the curvature and y* 1e6: the same excursion."""
    _, base = start_at_optimum('quadratic')
    _, big = start_at_optimum('quadratic', ['plant.curvature=[1000.0]', 'plant.y_star=1000000.0'])
    assert big == pytest.approx(base, abs=0.05)


@pytest.mark.parametrize('sigma, seeds', [(0.0, [1]), (0.01, [1, 2, 3])])
def test_no_false_change_at_rest_on_a_rotated_map(sigma, seeds):
    """
    Started at theta* of a rotated [30, 300] map: no change detected in 20 s, no kick.

    The informative fit's curvature, held by its prior, took R-capped steps at rest; theta_hat
    crept, the long twin's re-centred gradient went wrong by H d and the change test fired
    (5-8 s on these seeds, 16 s noise-free), after which the start-up check is off (3.2-4.0
    a).  Within the radius the vague fit, which fits the map, steps now
    (docs/paper_reproduction.md, "Tracking").
    """
    for seed in seeds:
        seen = []
        _, excursion = start_at_optimum(
            'rotated', [f'plant.noise_sigma={sigma}'], seed=seed, duration=20.0,
            before_update=lambda plant, est, *rest: seen.append(est) if not seen else None)
        assert seen[0].restarts == 0
        assert excursion < 1.0                                        # measured 0.32-0.44


def test_rotated_ill_conditioned_approach_steps_with_the_vague_fit():
    """
    Noise-free rotated [2, 500] map from 7 a away: settled within 3 s (measured 2.15 s).

    The start-up check's shrink held the informative fit's step for 3 s (settle 5.04 s): the
    noise estimate it divides by is that fit's curvature misfit, while the vague fit fits the
    map; now the vague fit's Newton step is taken where it predicts the data better.
    """
    r = simulate('config/vector_rls.yaml', seed=1, duration=8.0, overrides=[
        'plant.map=rotated_quadratic', 'plant.u_star=[0.3, 0.5]', 'plant.curvature=[2.0, 500.0]',
        'plant.rotation=-0.8', 'plant.y_star=1.0', 'plant.noise_sigma=0.0',
        '/**.theta0=[0.4, 0.4]'])
    assert settle_time(r.t, r.theta_hat, [0.3, 0.5]) < 3.0


@pytest.mark.parametrize('name', ['quadratic', 'paper_scalar'])
def test_no_start_up_kick_on_noise_at_the_optimum(name):
    """
    Defaults, started at theta* with sigma 0.05: the start-up rule keeps theta_hat there.

    Without it (start_significance 0) the first steps are R sign(g) on a gradient that is
    noise: median kick 2.2 (quadratic) and 2.1 (paper map) dither amplitudes on these seeds,
    every seed >= 1.6; with it 0.73 and 0.41 (docs/paper_reproduction.md, "Tracking").
    """
    path, map_args, star = AT_OPTIMUM[name]
    kicks = []
    for seed in range(1, 7):
        r = simulate(path, seed=seed, duration=3.0,
                     overrides=map_args + [f'/**.theta0={star}'])
        kicks.append(compute_metrics(r)['max_excursion'] / 0.02)
    assert np.median(kicks) <= 1.0                           # the target
    assert max(kicks) < 2.0
    assert abs(r.theta_hat[-1, 0] - star[0]) < 0.02             # within one amplitude at 3 s


def test_no_random_walk_at_the_optimum_with_many_coefficients():
    """
    Started at theta* of a 4-D quadratic at sigma 0.2 (15 coefficients): no random walk away.

    A noise-driven g of N components passes a test sized for one more often (|g|/se grows
    like a chi with N degrees of freedom): the start-up rule's small shrinks let theta_hat
    random-walk, median 1.30 dither amplitudes in 6 s on these seeds (worst 2.24).  kappa
    now grows with N so that the mean shrink on noise is that of N = 1, and counts the noise
    estimate's own samples (measured 0.55, worst 1.35; docs/paper_reproduction.md).
    """
    star = [0.3, -0.1, 0.2, 0.05]
    kicks = []
    for seed in range(1, 7):
        r = simulate('config/vector_rls.yaml', seed=seed, duration=6.0, overrides=[
            'plant.map=quadratic', f'plant.u_star={star}', 'plant.curvature=[50.0]',
            'plant.y_star=5.0', '/**.dither_amplitude=[0.02]',
            '/**.dither_frequency=[30.0, 39.0, 50.7, 65.9]', f'/**.theta0={star}',
            'plant.noise_sigma=0.2'])
        kicks.append(compute_metrics(r)['max_excursion'] / 0.02)
    assert np.median(kicks) <= 1.0                           # the target
    assert np.median(kicks) < 0.8


def test_level_prior_does_not_bias_against_a_large_y_star():
    small = quadratic_run(duration=3.0, theta0=0.0)
    large = quadratic_run(['plant.y_star=1000000000.0'], duration=3.0, theta0=0.0)
    assert settle_time(large.t, large.theta_hat, 0.3) == pytest.approx(
        settle_time(small.t, small.theta_hat, 0.3), abs=0.05)


def test_tracking_state_round_trips():
    est = executable('rls_estimator').build(
        executable('rls_estimator').resolve({'theta0': [0.0, 0.0]}))
    dither = Dither(2, [0.02, 0.02], [30.0, 39.0])
    rng = np.random.default_rng(0)
    for k in range(50):
        t = 0.01 * k
        est.update(t, float(rng.standard_normal()), dither.value(t), dither.sample(t))
    copy = executable('rls_estimator').build(
        executable('rls_estimator').resolve({'theta0': [0.0, 0.0]}))
    copy.set_state(est.state())
    t = 0.5
    a = est.update(t, 0.3, dither.value(t), dither.sample(t))
    b = copy.update(t, 0.3, dither.value(t), dither.sample(t))
    np.testing.assert_array_equal(a, b)


# -- Newton-based ES ------------------------------------------------------------------------------
def test_demodulation_averages_to_the_gradient_and_the_hessian():
    """<M y> = g and <N y> = H for y = g'S + S'HS/2 over whole periods of the dither."""
    g, H = np.array([0.7, -0.3]), np.array([[-4.0, 1.5], [1.5, -2.0]])
    dither = Dither(2, [0.1, 0.05], [7.0, 11.0])
    t = np.linspace(0.0, 2 * np.pi, 4000, endpoint=False)     # a common period of 7 and 11
    acc_g, acc_h = np.zeros(2), np.zeros((2, 2))
    for tk in t:
        sample = dither.sample(tk)
        s = sample.value
        y = g @ s + 0.5 * s @ H @ s
        m, n = demodulation_matrices(sample.unit, sample.amplitude)
        acc_g += m * y
        acc_h += n * y
    np.testing.assert_allclose(acc_g / t.size, g, atol=1e-9)
    np.testing.assert_allclose(acc_h / t.size, H, atol=1e-9)


def test_riccati_is_the_exact_sampled_inverse_of_the_low_passed_hessian():
    est = NewtonDemodulationEstimator(2, 0.01, riccati_frequency=2.0,
                                      initial_inverse_hessian=[-0.5, -0.2],
                                      inverse_hessian_bounds=[1e-9, 1e9])
    H = np.array([[-3.0, 0.5], [0.5, -1.0]])
    z = np.linalg.inv(est.gamma)
    lam = np.exp(-2.0 * 0.01)
    for _ in range(600):
        est.gamma = est._riccati(H)
        z = lam * z + (1 - lam) * H                                     # Z' = -w_r (Z - H)
        np.testing.assert_allclose(est.gamma, np.linalg.inv(z), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(est.gamma, np.linalg.inv(H), rtol=0.01)
    assert est.projections == 0


def test_riccati_projection_keeps_gamma_negative_definite():
    est = NewtonDemodulationEstimator(1, 0.01, initial_inverse_hessian=[-0.1],
                                      inverse_hessian_bounds=[1e-3, 1.0])
    est.gamma = est._riccati(np.array([[5000.0]]))                       # wrong-sign Hessian
    assert -1.0 <= est.gamma[0, 0] <= -1e-3 and est.projections == 1
    with pytest.raises(ParameterRangeError, match='initial_inverse_hessian'):
        NewtonDemodulationEstimator(1, 0.01, initial_inverse_hessian=[0.1])


NEWTON = """
/**:
  ros__parameters:
    theta0: [0.0]
    dither_amplitude: [0.05]
    dither_frequency: [20.0]
rlses_run:
  ros__parameters:
    estimator: newton_demod_estimator
plant:
  ros__parameters:
    map: quadratic
    u_star: [0.3]
    curvature: [{c}]
    y_star: 1.0
    duration: 30.0
estimator:
  ros__parameters:
    highpass_frequency: 2.0
    lowpass_frequency: 5.0
    riccati_frequency: 1.0
    initial_inverse_hessian: [{g0}]
    inverse_hessian_bounds: [0.00001, 10.0]
controller:
  ros__parameters:
    gain: 0.5
"""


def test_newton_es_converges_at_a_rate_independent_of_the_curvature():
    """Averaged law theta_hat' = -k (theta_hat - theta*): curvature 10 and 100 alike."""
    times = []
    for c in (10.0, 100.0):
        sc = load_scenario(NEWTON.format(c=c, g0=-1.0 / c), text=True)
        r = simulate(sc, seed=1)
        st = settle_time(r.t, r.theta_hat, 0.3, tol=0.05)
        assert st is not None and abs(r.theta_hat[-1, 0] - 0.3) < 0.01
        times.append(st)
    assert max(times) / min(times) < 1.6, times

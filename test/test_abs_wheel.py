"""Tests of the ABS wheel plant (section VI-C): friction map, model, slip control, stops."""

import math

import numpy as np
from plant_sim_nodes.abs_wheel import (
    abs_update, ABSWheel, braking_torque, BURCKHARDT, friction, G, ideal_distance,
    ROAD_PRESETS, slip)
import pytest
from rlses_ros.core.errors import PlantParameterError


def brake(plant, theta, dt=0.01, t_max=60.0):
    """Run the lockstep loop with a constant slip reference until the wheel stops."""
    k = 0
    ys, truths = [], []
    while not plant.done and k * dt < t_max:
        y, truth = plant.measure(k * dt, theta)
        ys.append(y)
        truths.append(truth)
        plant.advance(k * dt, theta, dt)
        k += 1
    return k * dt, np.array(ys), truths


# -- friction map (krsticmu) ----------------------------------------------------------------
@pytest.mark.parametrize('road', sorted(ROAD_PRESETS))
def test_friction_peak_is_mu_max_at_lambda_star(road):
    mu_max, lambda_star = ROAD_PRESETS[road]
    assert friction(lambda_star, mu_max, lambda_star) == pytest.approx(mu_max, rel=1e-12)
    # analytic derivative 2 mu_max l* (l*^2 - l^2)/(l*^2 + l^2)^2 vanishes at l*
    h = 1e-6
    slope = (friction(lambda_star + h, mu_max, lambda_star)
             - friction(lambda_star - h, mu_max, lambda_star)) / (2 * h)
    assert abs(slope) < 1e-6
    grid = np.linspace(0.0, 1.0, 100001)
    values = friction(grid, mu_max, lambda_star)
    assert grid[np.argmax(values)] == pytest.approx(lambda_star, abs=1e-5)
    assert values.max() <= mu_max * (1 + 1e-12)
    # initial slope 2 mu_max / lambda*
    assert friction(1e-9, mu_max, lambda_star) / 1e-9 == pytest.approx(
        2 * mu_max / lambda_star, rel=1e-6)


def test_friction_is_odd_and_zero_at_zero():
    lam = np.linspace(-1.0, 1.0, 41)
    assert friction(0.0, 0.8, 0.131) == 0.0
    np.testing.assert_allclose(friction(-lam, 0.8, 0.131), -friction(lam, 0.8, 0.131),
                               rtol=0, atol=1e-15)
    assert friction(1.0, 0.8, 0.131) == pytest.approx(2 * 0.8 * 0.131 / (0.131 ** 2 + 1))


@pytest.mark.parametrize('road', sorted(ROAD_PRESETS))
def test_presets_are_burckhardt_peaks(road):
    c1, c2, c3 = BURCKHARDT[road]
    lam = math.log(c1 * c2 / c3) / c2
    mu = c1 * (1 - math.exp(-c2 * lam)) - c3 * lam
    mu_max, lambda_star = ROAD_PRESETS[road]
    assert lambda_star == pytest.approx(lam, abs=1e-3)
    assert mu_max == pytest.approx(mu, abs=5e-3)


def test_wet_preset_is_the_fixed_one():
    assert ROAD_PRESETS['wet'] == (0.80, 0.131)
    plant = ABSWheel()
    assert (plant.road, plant.mu_max, plant.lambda_star) == ('wet', 0.80, 0.131)


# -- model (model), (wheel) -----------------------------------------------------------------
PARAMS = {'mass': 400.0, 'radius': 0.3, 'inertia': 1.7, 'bearing_friction': 0.01,
          'mu_max': 0.8, 'lambda_star': 0.131}


@pytest.mark.parametrize('v, omega, tau', [(30.0, 90.0, 500.0), (20.0, 50.0, 0.0),
                                           (5.0, 0.0, 1200.0), (12.0, 41.0, 300.0)])
def test_abs_update_is_the_model(v, omega, tau):
    p = PARAMS
    dx = abs_update(0.0, [v, omega, 7.0], [tau], p)
    lam = (v - p['radius'] * omega) / v
    mu = 2 * p['mu_max'] * p['lambda_star'] * lam / (p['lambda_star'] ** 2 + lam ** 2)
    normal = p['mass'] * 9.81
    assert slip(v, omega, p['radius']) == pytest.approx(lam, rel=1e-14)
    assert p['mass'] * dx[0] == pytest.approx(-normal * mu, rel=1e-12, abs=1e-12)
    assert p['inertia'] * dx[1] == pytest.approx(
        -p['bearing_friction'] * omega + normal * p['radius'] * mu - tau, rel=1e-12)
    assert dx[2] == v
    # power balance: d/dt (m v^2/2 + I w^2/2) = -N mu lambda v - B w^2 - tau w
    power = p['mass'] * v * dx[0] + p['inertia'] * omega * dx[1]
    assert power == pytest.approx(
        -normal * mu * lam * v - p['bearing_friction'] * omega ** 2 - tau * omega,
        rel=1e-9, abs=1e-9)


@pytest.mark.parametrize('v, omega, theta', [(30.0, 100.0, 0.131), (25.0, 70.0, 0.05),
                                             (8.0, 20.0, 0.3), (15.0, 45.0, 0.2)])
def test_controller_linearises_slip_dynamics(v, omega, theta):
    # with the true mu, tau gives lambda' = -c (lambda - theta) (finite differences)
    p, c = PARAMS, 50.0
    lam = slip(v, omega, p['radius'])
    mu = friction(lam, p['mu_max'], p['lambda_star'])
    tau = braking_torque(v, omega, mu, theta, p, c)
    assert tau > 0
    dx = abs_update(0.0, [v, omega, 0.0], [tau], p)
    h = 1e-6
    lam_plus = slip(v + h * dx[0], omega + h * dx[1], p['radius'])
    lam_minus = slip(v - h * dx[0], omega - h * dx[1], p['radius'])
    assert (lam_plus - lam_minus) / (2 * h) == pytest.approx(-c * (lam - theta), rel=1e-6)


def test_brake_never_drives_and_reference_is_clipped():
    p = PARAMS
    assert braking_torque(30.0, 99.0, 0.0, 0.0, p, 50.0) == 0.0      # lambda > theta = 0
    assert braking_torque(30.0, 50.0, 0.3, 5.0, p, 50.0) == braking_torque(
        30.0, 50.0, 0.3, 1.0, p, 50.0)
    assert braking_torque(30.0, 80.0, 0.3, -3.0, p, 50.0) == braking_torque(
        30.0, 80.0, 0.3, 0.0, p, 50.0)
    assert braking_torque(30.0, 80.0, 0.3, float('nan'), p, 50.0) == braking_torque(
        30.0, 80.0, 0.3, 0.0, p, 50.0)


# -- stops ----------------------------------------------------------------------------------
@pytest.mark.parametrize('road', sorted(ROAD_PRESETS))
@pytest.mark.parametrize('noise_sigma, tolerance', [(0.0, 0.01), (0.1, 0.02)])
def test_stop_at_lambda_star_is_near_ideal(road, noise_sigma, tolerance):
    plant = ABSWheel(road=road, noise_sigma=noise_sigma, seed=7)
    t_stop, _, truths = brake(plant, [plant.lambda_star])
    ideal = (30.0 ** 2 - 1.0 ** 2) / (2 * 9.81 * plant.mu_max)
    assert plant.ideal_distance() == pytest.approx(ideal, rel=1e-12)
    assert plant.done
    distance = plant.x[2]
    # no braking can beat constant peak friction (up to the last substep past v_stop)
    assert ideal * (1 - 1e-3) <= distance <= ideal * (1 + tolerance)
    assert t_stop == pytest.approx((30.0 - 1.0) / (9.81 * plant.mu_max), rel=tolerance)
    late = [tr['slip'] for tr in truths[len(truths) // 2:]]
    assert np.mean(late) == pytest.approx(plant.lambda_star, rel=0.02)


def test_locked_wheel_stops_much_later():
    plant = ABSWheel(road='wet', noise_sigma=0.0)
    t_stop, _, truths = brake(plant, [1.0])
    distance = plant.x[2]
    assert distance > 1.2 * plant.ideal_distance()
    # at lambda = 1 the friction is mu(1): the locked-wheel distance, within 2 %
    mu_locked = friction(1.0, plant.mu_max, plant.lambda_star)
    assert distance == pytest.approx(ideal_distance(30.0, 1.0, mu_locked), rel=0.02)
    assert truths[-1]['slip'] == pytest.approx(1.0, abs=1e-3)
    assert t_stop > 3 * (30.0 - 1.0) / (9.81 * plant.mu_max)


def test_slip_tracks_a_step_at_rate_slip_gain():
    dt, c = 0.001, 50.0
    plant = ABSWheel(road='wet', noise_sigma=0.0, slip_gain=c)
    k = 0
    for theta, duration in (([0.05], 0.3), ([0.15], 1.0 / c)):
        if duration < 0.1:
            slip0 = plant.measure(k * dt, theta)[1]['slip']
        for _ in range(int(round(duration / dt))):
            plant.measure(k * dt, theta)
            plant.advance(k * dt, theta, dt)
            k += 1
    assert slip0 == pytest.approx(0.05, abs=1e-4)
    slip1 = plant.measure(k * dt, [0.15])[1]['slip']
    fraction = (slip1 - slip0) / (0.15 - slip0)
    assert fraction == pytest.approx(1 - math.exp(-1), rel=0.05)


def test_done_freezes_the_state():
    plant = ABSWheel(road='dry', v0=3.0, noise_sigma=0.0)
    brake(plant, [plant.lambda_star])
    assert plant.done
    frozen = plant.x.copy()
    plant.advance(10.0, [0.1], 0.01)
    np.testing.assert_array_equal(plant.x, frozen)
    y, truth = plant.measure(10.01, [0.1])
    assert truth['done'] == 1.0 and truth['torque'] == 0.0
    assert truth['v'] <= plant.v_stop


def test_substeps_converge():
    def run(substeps):
        plant = ABSWheel(road='wet', noise_sigma=0.1, seed=3, substeps=substeps, v0=10.0)
        brake(plant, [0.12], t_max=0.8)
        assert not plant.done
        return plant.x
    np.testing.assert_allclose(run(20), run(200), rtol=1e-6)


def test_everything_stays_finite_for_extreme_references():
    rng = np.random.default_rng(0)
    plant = ABSWheel(road='snow', v0=5.0, v_stop=0.01, noise_sigma=1.0, substeps=1)
    k = 0
    choices = [np.nan, np.inf, -np.inf, -5.0, 10.0, 0.0, 1.0, 0.5]
    while not plant.done and k < 5000:
        theta = [choices[rng.integers(len(choices))]]
        y, truth = plant.measure(k * 0.01, theta)
        assert np.all(np.isfinite([y] + list(truth.values())))
        plant.advance(k * 0.01, theta, 0.01)
        k += 1
    assert np.all(np.isfinite(plant.x))


# -- measurement, seeds ---------------------------------------------------------------------
def test_measurement_is_mu_from_noisy_acceleration():
    plant = ABSWheel(noise_sigma=0.1, seed=11)
    reference = np.random.default_rng(11)
    for k in range(50):
        y, truth = plant.measure(k * 0.01, [0.1])
        assert list(truth) == ['y_true'] + list(ABSWheel.state_fields)
        dv_measured = -9.81 * truth['mu'] + 0.1 * reference.standard_normal()
        assert y == pytest.approx(-400.0 * dv_measured / (400.0 * 9.81), rel=1e-12, abs=1e-15)
        assert truth['y_true'] == truth['mu']
        assert truth['torque'] == braking_torque(
            truth['v'], truth['omega'], y, 0.1, plant.params, plant.slip_gain)
        plant.advance(k * 0.01, [0.1], 0.01)


def test_same_seed_same_sequence_different_seed_differs():
    def run(seed):
        _, ys, truths = brake(ABSWheel(v0=8.0, seed=seed), [0.12])
        return ys, np.array([list(tr.values()) for tr in truths])
    ys_a, truth_a = run(5)
    ys_b, truth_b = run(5)
    np.testing.assert_array_equal(ys_a, ys_b)
    np.testing.assert_array_equal(truth_a, truth_b)
    ys_c, truth_c = run(6)
    n = min(len(ys_a), len(ys_c))
    assert not np.allclose(ys_a[:n], ys_c[:n])
    assert not np.allclose(truth_a[:n, 5], truth_c[:n, 5])      # distance differs too


def test_reset_restores_the_initial_state():
    plant = ABSWheel(seed=2)
    _, first, _ = brake(plant, [0.1], t_max=0.5)
    plant.reset()
    assert not plant.done
    np.testing.assert_array_equal(plant.x, [30.0, 100.0, 0.0])
    _, again, _ = brake(plant, [0.1], t_max=0.5)
    np.testing.assert_array_equal(first, again)
    plant.reset(seed=3)
    _, other, _ = brake(plant, [0.1], t_max=0.5)
    assert not np.allclose(first, other)


def test_optimum_and_info():
    plant = ABSWheel(road='snow', v0=20.0, v_stop=0.5)
    theta_star, y_star = plant.optimum()
    np.testing.assert_array_equal(theta_star, [0.06])
    assert y_star == 0.19
    info = plant.info()
    assert info['kind'] == 'ABSWheel'
    assert info['theta_star'] == [0.06] and info['y_star'] == 0.19
    assert info['state_fields'] == ['v', 'omega', 'slip', 'mu', 'distance', 'torque', 'done',
                                    'mu_max', 'lambda_star']
    assert (info['mu_max'], info['lambda_star'], info['v0'], info['v_stop'], info['g']) == (
        0.19, 0.06, 20.0, 0.5, G)
    assert info['ideal_distance'] == pytest.approx((400.0 - 0.25) / (2 * 9.81 * 0.19))
    assert info['theta0'] == [0.05]


def test_explicit_mu_max_and_lambda_star_override_the_preset():
    plant = ABSWheel(road='dry', mu_max=0.5, lambda_star=0.2)
    assert (plant.mu_max, plant.lambda_star) == (0.5, 0.2)
    assert ABSWheel(road='dry', lambda_star=0.2).mu_max == 1.17


@pytest.mark.parametrize('name, value', [
    ('mass', -1.0), ('mass', 0.0), ('radius', 0.0), ('inertia', -1.7),
    ('bearing_friction', -0.01), ('mu_max', 0.0), ('lambda_star', 0.0), ('lambda_star', 1.0),
    ('v0', 0.0), ('v_stop', 0.0), ('v_stop', 30.0), ('noise_sigma', -0.1),
    ('slip_gain', 0.0), ('substeps', 0), ('substeps', 2.5), ('theta0', [0.1, 0.2]),
    ('mass', float('nan')), ('v0', float('inf')), ('mass', 'heavy'),
])
def test_parameter_validation_names_the_parameter(name, value):
    with pytest.raises(PlantParameterError, match=f'^{name}: .* out of range: must be'):
        ABSWheel(**{name: value})


def test_unknown_road_lists_the_presets():
    with pytest.raises(PlantParameterError, match=r"road: 'ice'.*\['dry', 'snow', 'wet'\]"):
        ABSWheel(road='ice')


def test_theta_and_dt_are_checked():
    plant = ABSWheel()
    with pytest.raises(ValueError, match='theta'):
        plant.measure(0.0, [0.1, 0.2])
    with pytest.raises(ValueError, match='dt'):
        plant.advance(0.0, [0.1], 0.0)

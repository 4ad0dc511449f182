"""Tests of rlses_ros.metrics against values computed by hand on small arrays."""

from types import SimpleNamespace

import numpy as np
import pytest
from rlses_ros.analysis import metrics
from rlses_ros.analysis.metrics import (
    compute_metrics, distance_ratio, final_error, iae, ideal_distance, settle_time,
    slip_settle_time, stop_distance, stop_time, y_loss)

T = [0.0, 1.0, 2.0, 3.0, 4.0]
NAN = float('nan')


def test_settle_time_scalar():
    # |e| / 1 = 1, 0.03, 0.01, 0.01, 0  -> inside (<= 0.02) from t = 2
    assert settle_time(T, [0.0, 0.97, 1.01, 0.99, 1.0], 1.0) == 2.0


def test_settle_time_is_the_latest_component():
    theta_hat = [[0.0, 5.0], [1.0, 4.0], [1.0, 2.1], [1.01, 2.03], [1.0, 2.0]]
    # component 0 inside from t = 1; component 1 (band 0.04) from t = 3
    assert settle_time(T, theta_hat, [1.0, 2.0]) == 3.0


def test_settle_time_none_when_outside_at_the_end():
    assert settle_time(T, [1.0, 1.0, 1.0, 1.0, 1.1], 1.0) is None


def test_settle_time_from_the_start_and_custom_tol():
    assert settle_time(T, [1.0, 1.04, 0.96, 1.0, 1.0], 1.0, tol=0.05) == 0.0


def test_settle_time_zero_optimum_uses_an_absolute_band():
    assert settle_time(T, [1.0, 0.5, 0.019, -0.01, 0.0], 0.0) == 2.0


def test_settle_time_skips_missing_steps():
    assert settle_time(T, [0.0, 1.0, NAN, 1.0, 1.0], 1.0) == 1.0


def test_final_error_is_the_norm_at_the_last_recorded_step():
    assert final_error([[0.0, 0.0], [3.0, 4.0], [NAN, NAN]], [0.0, 0.0]) == 5.0
    assert final_error(np.empty((0, 2)), [0.0, 0.0]) is None


def test_y_loss_over_the_last_quarter():
    # window t >= 4 - 0.25 * 4 = 3: (2 - 1)/2 and (2 - 1.5)/2
    assert y_loss(T, [0.0, 0.0, 0.0, 1.0, 1.5], 2.0) == pytest.approx(0.375)


def test_y_loss_negative_optimum_and_none():
    # y* = -2: (-2 - (-3))/2 = 0.5 at t = 3 and t = 4
    assert y_loss(T, [0.0, 0.0, 0.0, -3.0, -3.0], -2.0) == pytest.approx(0.5)
    assert y_loss(T, [0.0] * 5, 0.0) is None


def test_iae_holds_the_error_over_each_step():
    # errors 1, 0, 2 held over dt = 1 and 2; the last step adds nothing
    assert iae([0.0, 1.0, 3.0], [2.0, 1.0, 3.0], 1.0) == pytest.approx(1.0)
    # vector: |e| sums 1 + 2 = 3 over dt 0.5, then 0 over 0.5
    assert iae([0.0, 0.5, 1.0], [[2.0, 0.0], [1.0, 2.0], [5.0, 5.0]],
               [1.0, 2.0]) == pytest.approx(1.5)


# -- ABS ------------------------------------------------------------------------------------
V = [10.0, 8.0, 5.0, 2.0, 0.5]
DISTANCE = [0.0, 9.0, 15.5, 19.0, 20.0]
SLIP = [0.0, 0.05, 0.097, 0.1, 0.2]


def test_stop_time_by_speed_or_done():
    assert stop_time(T, V, 1.0) == 4.0
    assert stop_time(T, V, 1.0, done=[0, 0, 0, 1, 1]) == 3.0
    assert stop_time(T, V, 0.1) is None


def test_stop_distance_and_ratio():
    assert stop_distance(T, DISTANCE, 4.0) == 20.0
    assert stop_distance(T, DISTANCE, 3.0) == 19.0
    assert stop_distance(T, DISTANCE, None) is None
    ideal = (10.0 ** 2 - 1.0 ** 2) / (2 * 9.81 * 0.8)
    assert ideal_distance(10.0, 1.0, 0.8) == pytest.approx(ideal)
    assert distance_ratio(20.0, 10.0, 1.0, 0.8) == pytest.approx(20.0 / ideal)
    assert distance_ratio(None, 10.0, 1.0, 0.8) is None


def test_slip_settle_time_until_the_stop():
    # band 0.005 around 0.1: 0.097 and 0.1 inside, 0.2 after the stop does not count
    assert slip_settle_time(T, SLIP, 0.1, stop=3.0) == 2.0
    assert slip_settle_time(T, SLIP, 0.1) is None


def abs_arrays(info):
    """Return a RunArrays-like namespace of a 5-step ABS run."""
    theta_hat = np.array([[0.05], [0.08], [0.099], [0.1], [0.1]])
    return SimpleNamespace(
        t=np.array(T), theta_hat=theta_hat, y_true=np.array([0.2, 0.5, 0.79, 0.8, 0.8]),
        plant={'v': np.array(V), 'slip': np.array(SLIP), 'distance': np.array(DISTANCE),
               'done': np.array([0.0, 0.0, 0.0, 1.0, 1.0])},
        plant_info=info)


def test_compute_metrics_abs_run():
    info = {'kind': 'ABSWheel', 'theta_star': [0.1], 'y_star': 0.8, 'mu_max': 0.8,
            'lambda_star': 0.1, 'v0': 10.0, 'v_stop': 1.0, 'g': 9.81}
    result = compute_metrics(abs_arrays(info))
    assert result['steps'] == 5 and result['duration'] == 4.0
    assert result['settle_time'] == 2.0
    assert result['final_error'] == pytest.approx(0.0)
    assert result['y_loss'] == pytest.approx(0.0)
    assert result['iae'] == pytest.approx(0.05 + 0.02 + 0.001)
    assert result['stop_time'] == 3.0
    assert result['stop_distance'] == 19.0
    assert result['distance_ratio'] == pytest.approx(19.0 / ideal_distance(10.0, 1.0, 0.8))
    assert result['slip_settle_time'] == 2.0


def test_compute_metrics_without_optimum_or_abs_fields():
    arrays = SimpleNamespace(t=np.array(T), theta_hat=np.ones((5, 1)), y_true=np.ones(5),
                             plant={'u_0': np.ones(5)}, plant_info={})
    result = compute_metrics(arrays)
    assert result['settle_time'] is None and result['iae'] is None
    assert result['y_loss'] is None
    assert 'stop_time' not in result
    assert not metrics.is_abs(arrays)


def test_rows_must_match_times():
    with pytest.raises(ValueError, match='must have one per time'):
        settle_time(T, [1.0, 1.0], 1.0)

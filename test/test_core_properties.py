"""Property tests: arbitrary floats, lengths and orders never make theta non-finite."""

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
from rlses_ros.controller import ESController
from rlses_ros.demod import DemodulationEstimator
from rlses_ros.node_base import read_vector
from rlses_ros.rls import RLSGradientEstimator
from sensor_msgs.msg import JointState

N = 2
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-1e300, 1e300), st.floats(-10, 10))
VECTORS = st.lists(FLOATS, min_size=0, max_size=4)
EVENTS = st.lists(st.tuples(st.integers(0, 50), FLOATS, VECTORS), min_size=1, max_size=60)


def _msg(values):
    m = JointState()
    m.position = [float(v) for v in values]
    return m


def _estimators():
    dither = {'dither_amplitude': [0.02, 0.02], 'dither_frequency': [7.0, 10.0]}
    return [RLSGradientEstimator(N, 0.01, **dither),
            RLSGradientEstimator(N, 0.01, model='linear', output='gradient'),
            DemodulationEstimator(N, 0.01, 0.6, 0.8, **dither)]


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(EVENTS)
def test_bad_inputs_never_reach_theta(events):
    """Feed steps in any order, with any y and theta; only validated ones reach the cores."""
    for est in _estimators():
        ctrl = ESController([0.1, 0.2], 0.01, gain=10.0, theta_min=[-1.0, -1.0],
                            theta_max=[1.0, 1.0], rate_limit=5.0)
        for step, y, theta in events:
            yv, y_bad = read_vector(_msg([y]), 1)
            tv, t_bad = read_vector(_msg(theta), N)
            if y_bad or t_bad:
                continue                      # the nodes drop it (counted) and hold
            t = step * 0.01                   # steps may repeat or go backwards
            with np.errstate(all='ignore'):
                grad = est.update(t, yv[0], tv)
            gv, g_bad = read_vector(_msg(grad), N)
            if g_bad:
                continue                      # the controller node drops it and holds
            ctrl.update(gv)
            assert np.all(np.isfinite(ctrl.theta_hat))
            assert np.all(ctrl.theta_hat >= -1.0) and np.all(ctrl.theta_hat <= 1.0)
            assert np.all(np.isfinite(ctrl.theta(t)))


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.lists(FLOATS, min_size=0, max_size=5))
def test_read_vector_accepts_only_finite_vectors_of_the_right_length(values):
    got, reason = read_vector(_msg(values), N)
    if len(values) != N:
        assert got is None and reason == 'wrong_length'
    elif not np.all(np.isfinite(values)):
        assert got is None and reason == 'non_finite'
    else:
        assert reason is None and np.array_equal(got, values)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.tuples(FLOATS, FLOATS), min_size=1, max_size=80))
def test_controller_holds_bounds_for_any_finite_gradient(grads):
    ctrl = ESController([0.0, 0.0], 0.01, gain=[1e6, -1e6], theta_min=[-0.5, -0.5],
                        theta_max=[0.5, 0.5])
    for g in grads:
        gv, bad = read_vector(_msg(g), N)
        if bad:
            continue
        with np.errstate(all='ignore'):
            ctrl.update(gv)
        assert np.all(np.isfinite(ctrl.theta_hat))
        assert np.all(np.abs(ctrl.theta_hat) <= 0.5)

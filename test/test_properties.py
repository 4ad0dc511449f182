"""
Property tests: arbitrary input never makes a node publish a non-finite or unbounded value.

Hypothesis generates sequences of messages (NaN, inf, huge and tiny floats, any length,
stamps in any order, repeated, off the step grid, 'final' anywhere, bytes cut short) and
feeds them, serialised as DDS delivers them, to the callbacks of real node objects
(``rlses_ros.nodes``, created in this process, not spun; their publishers are replaced by
lists), so every message goes through the nodes' own validation
(:func:`rlses_ros.nodes.messages.decode_joint_state`, ``read_vector``, stamp checks) into the
cores.  A second property
drives the cores directly with the helpers the nodes use (:func:`estimate`, :func:`integrate`).
Derandomized, a bounded number of examples: the same cases on every run.
"""

from conftest import lease_domain, release_domain, STEP_NS, T
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rlses_ros.core.dither import Dither
from rlses_ros.core.registry import build, resolve_params
from rlses_ros.nodes.controller import ControllerNode, integrate
from rlses_ros.nodes.estimator import DemodEstimatorNode, estimate, RLSEstimatorNode
from rlses_ros.nodes.messages import encode_joint_state, joint_state, read_vector, Sample

#: the generated input overflows numpy on purpose; the nodes count it, numpy warns
pytestmark = pytest.mark.filterwarnings('ignore::RuntimeWarning')

SETTINGS = settings(derandomize=True, max_examples=40, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])

#: any float, with the special values and extremes drawn often
floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -1e308, 1.7e308, 1e-308, 5e-324, 0.0,
                     -0.0, 1e200, -1e200]),
    st.floats(-2.0, 2.0))
finite = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                   st.sampled_from([1e308, -1e308, 1.7e308, 1e200, -1e200, 5e-324]),
                   st.floats(-1.0, 1.0))
#: vectors: half of them valid one-element ones (finite, possibly huge), half anything
vectors = st.one_of(st.lists(floats, min_size=0, max_size=3),
                    st.lists(finite, min_size=1, max_size=1))
#: stamps: mostly on the step grid (in any order, repeated), sometimes off it
stamps = st.one_of(st.integers(0, 12).map(lambda k: k * STEP_NS),
                   st.integers(0, 13 * STEP_NS))
frames = st.sampled_from(['', '', '', 'final', "__import__('os').system('false')"])
#: where a message is cut short (None: it is whole)
cuts = st.one_of(st.just(None), st.just(None), st.integers(0, 80))
#: a step-ordered stream of (theta_k, y_k) pairs (each theta with its dither sample) with
#: arbitrary messages inserted anywhere
events = st.tuples(
    st.lists(st.tuples(vectors, vectors), max_size=30),
    st.lists(st.tuples(st.integers(0, 90), st.sampled_from(['y', 'theta', 'dither']), stamps,
                       vectors, frames, cuts), max_size=15))
DITHER = Dither(1, [0.05], [30.0])


def interleave(pairs, extras):
    """Return the message list of :data:`events`: (topic, serialised JointState)."""
    seq = []
    for k, (y_values, theta_values) in enumerate(pairs):
        t = k * T
        seq += [('theta', encode_joint_state(k * STEP_NS, ('theta_0',), theta_values)),
                ('dither', encode_joint_state(k * STEP_NS, ('theta_0',), DITHER.sample(t).unit,
                                              velocity=(t,), effort=DITHER.amplitude)),
                ('y', encode_joint_state(k * STEP_NS, ('y',), y_values))]
    for position, topic, ns, values, frame, cut in sorted(extras, key=lambda e: e[0],
                                                          reverse=True):
        data = encode_joint_state(ns, (topic,), values, values, values, frame)
        seq.insert(position, (topic, data[:cut] if cut is not None else data))
    return seq


def capture(box):
    """Return a stand-in for ``JointStatePublisher.publish`` that appends Samples to box."""
    def publish(ns, position, frame_id='', velocity=(), effort=()):
        box.append(Sample(ns, frame_id, tuple(position), tuple(velocity), tuple(effort)))
    return publish


BOUNDS = (-0.5, 0.8)
RATE_LIMIT = 2.0


@pytest.fixture(scope='module')
def context():
    """Yield an rclpy context of its own (nodes are created in it but never spun)."""
    domain, fd = lease_domain()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    yield ctx
    rclpy.try_shutdown(context=ctx)
    release_domain(fd)


def make_node(node_class, context, **params):
    """Create a node with parameter overrides; its publishers append to lists instead."""
    common = {'theta0': [0.1], 'sample_time': T}
    if node_class is ControllerNode:
        common.update(dither_amplitude=[0.05], dither_frequency=[30.0])
    common.update(params)
    node = node_class(context=context, enable_rosout=False, parameter_overrides=[
        Parameter(k, value=v) for k, v in common.items()])
    sent = {}
    for attr in ('pub', 'theta_pub', 'theta_hat_pub', 'dither_pub'):
        if hasattr(node, attr):
            getattr(node, attr).publish = capture(sent.setdefault(attr, []))
    return node, sent


def stamp_of(msg):
    """Integer ns of a published Sample."""
    return msg.stamp


@pytest.mark.parametrize('node_class, params', [
    (RLSEstimatorNode, {'model': 'linear', 'output': 'gradient', 'forgetting': 5.0}),
    (RLSEstimatorNode, {'model': 'quadratic', 'output': 'gradient', 'forgetting': 5.0}),
    (RLSEstimatorNode, {'model': 'quadratic', 'output': 'newton', 'forgetting': 5.0}),
    (DemodEstimatorNode, {'highpass_frequency': 5.0, 'lowpass_frequency': 5.0}),
])
@SETTINGS
@given(seq=events)
def test_estimator_node_publishes_only_finite_gradients_in_step_order(node_class, params,
                                                                      context, seq):
    node, sent = make_node(node_class, context, **params)
    pairs, extras = seq
    # a valid step 0 first (theta_0, y_0), the arbitrary messages after it: the node must
    # publish step 0 at once, whatever follows
    pairs = [([0.1], [0.2])] + pairs
    extras = [(position + 3, *event) for position, *event in extras]
    callbacks = {'y': node.y_callback, 'theta': node.theta_callback,
                 'dither': node.dither_callback}
    try:
        for topic, data in interleave(pairs, extras):
            callbacks[topic](data)
        published = sent['pub']
        assert published and stamp_of(published[0]) == 0
        assert all(len(m.position) == 1 and np.all(np.isfinite(m.position))
                   for m in published)
        assert [stamp_of(m) for m in published] == sorted({stamp_of(m) for m in published})
        assert node.core.finite()
        assert all(np.all(np.isfinite(np.asarray(v, dtype=float)))
                   for k, v in node.diagnostic_values().items()
                   if k.startswith(('covariance', 'excitation')))
    finally:
        node.destroy_node()


@pytest.mark.parametrize('bounded', [True, False])
@SETTINGS
@given(seq=st.lists(st.tuples(st.one_of(st.just(None), stamps), vectors, frames),
                    max_size=60))
def test_controller_node_keeps_theta_hat_finite_bounded_and_rate_limited(bounded, context,
                                                                         seq):
    """Bounded: theta_hat in the bounds and rate limited; unbounded: finite (no overflow)."""
    params = {'gain': 3.0} if bounded else {'gain': 1e6}            # (T k 1e308 = inf)
    if bounded:
        params.update(theta_min=[BOUNDS[0]], theta_max=[BOUNDS[1]], rate_limit=RATE_LIMIT)
    node, sent = make_node(ControllerNode, context, **params)
    try:
        for ns, values, frame in seq:
            if ns is None:                                  # the step the node expects
                ns = node.step * STEP_NS
            node.gradient_callback(encode_joint_state(ns, ('theta_0',), values,
                                                      frame_id=frame))
        th = [m.position[0] for m in sent['theta_hat_pub']]
        theta = [m.position[0] for m in sent['theta_pub']]
        assert np.all(np.isfinite(th)) and np.all(np.isfinite(theta))
        assert np.all(np.isfinite(node.core.theta_hat))
        if bounded:
            assert all(BOUNDS[0] <= v <= BOUNDS[1] for v in th)
            assert np.all(np.abs(np.diff([0.1] + th)) <= RATE_LIMIT * T * (1 + 1e-9))
        stamps_sent = [stamp_of(m) for m in sent['theta_hat_pub']]
        # one theta per step, in order, from the step after the first gradient taken (a
        # controller that gets a valid gradient of a later step first resumes there)
        first = stamps_sent[0] if stamps_sent else 0
        assert stamps_sent == [first + k * STEP_NS for k in range(len(stamps_sent))]
        assert [stamp_of(m) for m in sent['dither_pub']] == stamps_sent
    finally:
        node.destroy_node()


@pytest.mark.parametrize('kind, params', [
    ('rls_estimator', {'model': 'linear', 'output': 'gradient'}),
    ('rls_estimator', {'model': 'quadratic', 'output': 'newton'}),
    ('demod_estimator', {}),
])
@SETTINGS
@given(data=st.lists(st.tuples(vectors, vectors), min_size=1, max_size=60))
def test_cores_through_the_node_helpers_stay_finite_and_bounded(kind, params, data):
    common = {'theta0': [0.1, -0.2], 'sample_time': T, 'dither_amplitude': [0.05, 0.05],
              'dither_frequency': [30.0, 39.0]}
    est = build(kind, resolve_params(kind, dict(common, **params)))
    ctl = build('es_controller', resolve_params('es_controller', dict(
        common, gain=5.0, theta_min=[BOUNDS[0]] * 2, theta_max=[BOUNDS[1]] * 2)))
    for k, (y_values, noise) in enumerate(data):
        t = k * T
        theta, dither = ctl.output(t)
        msg = joint_state(0, ['y'], [0.0])
        msg.position = [float(v) for v in y_values]
        y, bad_y = read_vector(msg, 1)
        pert = joint_state(0, ['a', 'b'], [0.0, 0.0])
        pert.position = [float(v) for v in noise]
        d, bad_d = read_vector(pert, 2)
        if not bad_d:
            theta = theta + d                                  # arbitrary but finite theta
        if not bad_y:
            grad, _ = estimate(est, t, y[0], theta, dither)
            assert np.all(np.isfinite(grad)) and est.finite()
            g, bad_g = read_vector(joint_state(0, ['a', 'b'], grad), 2)
            assert bad_g is None
            integrate(ctl, g)
        assert np.all(np.isfinite(ctl.theta_hat))
        assert np.all((BOUNDS[0] <= ctl.theta_hat) & (ctl.theta_hat <= BOUNDS[1]))
        assert np.all(np.isfinite(ctl.theta(t)))

"""
Your own system without processes.

The adapters' logic, the run plan, the report of a run without a known optimum, and the
example's certified optimum (the launch file: test_launch.py, as every scenario's).

The tests on real processes are in test_own_system_nodes.py.
"""

import importlib.util
import math
from pathlib import Path
import sys

from geometry_msgs.msg import TwistStamped
import numpy as np
import pytest
from rlses_ros.analysis.metrics import compute_metrics, path_metrics
from rlses_ros.core.errors import DimensionError, ParameterRangeError, ScenarioError
from rlses_ros.core.params import validate
from rlses_ros.core.registry import executable, executables
from rlses_ros.core.scenario import load_scenario, parse_set
from rlses_ros.core.simulator import simulate
from rlses_ros.nodes.adapter_tables import (build_mapping, build_reading, INTEGER, Mapping,
                                            parse_field, parse_type_name)
from rlses_ros.nodes.y_from_topic import check_field, message_type
from rlses_ros.tools.own_system import recorder_topics
from rlses_ros.tools.plan import node_commands
import yaml

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / 'config' / 'tune_parameters.yaml'


def example_module(name):
    """Import ``examples/<name>.py`` (the examples are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(name, REPO / 'examples' / f'{name}.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


mass_spring = example_module('mass_spring')


# -- y_from_topic ---------------------------------------------------------------------------
@pytest.mark.parametrize('text', ['std_msgs/Float64', 'std_msgs/srv/Empty', 'os/msg/../x',
                                  'Std_msgs/msg/Float64', 'std_msgs/msg/float64', '',
                                  "__import__('os')/msg/X"])
def test_type_strings_must_be_pkg_msg_type(text):
    with pytest.raises(ParameterRangeError, match="must be 'pkg/msg/Type'"):
        parse_type_name(text)


def test_type_names_resolve_to_installed_message_packages_only():
    assert message_type('geometry_msgs/msg/TwistStamped') is TwistStamped
    for text, why in (('os/msg/Path', 'not an installed message type'),
                      ('json/msg/Decoder', 'not an installed message type'),
                      ('std_msgs/msg/NoSuchType', 'not an installed message type')):
        with pytest.raises(ParameterRangeError, match=why):
            message_type(text)
    assert 'os.msg' not in sys.modules and 'json.msg' not in sys.modules


@pytest.mark.parametrize('field, why', [
    ('twist.linear.w', "has no field 'w': its fields are \\['x', 'y', 'z'\\]"),
    ('twist.linear', 'is a message \\(geometry_msgs/Vector3\\): must be a number field'),
    ('header.frame_id', 'is a string: must be a number field'),
    ('twist.linear.x.y', 'is a double: it has no fields'),
    ('twist[0].linear.x', 'is not an array'),
])
def test_a_missing_or_non_numeric_field_is_named(field, why):
    with pytest.raises(ParameterRangeError, match=why):
        check_field(TwistStamped, parse_field(field), field, 'geometry_msgs/msg/TwistStamped')


def test_array_fields_need_an_index_within_a_fixed_size():
    from sensor_msgs.msg import Imu, JointState
    check_field(JointState, parse_field('position[3]'), 'position[3]', 'JointState')
    check_field(Imu, parse_field('orientation_covariance[8]'), 'x', 'Imu')
    with pytest.raises(ParameterRangeError, match='give an index, e.g. position\\[0\\]'):
        check_field(JointState, parse_field('position'), 'position', 'JointState')
    with pytest.raises(ParameterRangeError, match='has 9 entries: index 9 is out of range'):
        check_field(Imu, parse_field('orientation_covariance[9]'), 'x', 'Imu')
    for bad in ('Twist.x', 'twist..x', 'twist.x[-1]', 'a b', 'x[1', '__class__.x'):
        with pytest.raises(ParameterRangeError, match='must be a dotted path'):
            parse_field(bad)


def test_reading_is_sign_times_scale_times_the_field():
    msg = TwistStamped()
    msg.twist.linear.x = 0.25
    p = executable('y_from_topic').resolve({'topic': '/cmd', 'type':
                                            'geometry_msgs/msg/TwistStamped',
                                            'field': 'twist.linear.x', 'sign': -1,
                                            'scale': 4.0})
    assert build_reading(p).value(msg) == -1.0
    from sensor_msgs.msg import JointState
    reading = build_reading(dict(p, type='sensor_msgs/msg/JointState', field='position[1]'))
    with pytest.raises(IndexError):
        reading.value(JointState(position=[1.0]))
    assert reading.value(JointState(position=[1.0, 2.0])) == -8.0
    sign = {s.name: s for s in executable('y_from_topic').all_specs}['sign']
    with pytest.raises(ParameterRangeError, match='must be one of 1, -1'):
        validate(sign, 0)
    assert validate(sign, -1.0) == -1


# -- theta_to_params ------------------------------------------------------------------------
def test_mapping_clips_into_bounds_and_rounds_integers():
    p = executable('theta_to_params').resolve({
        'target_node': '/pid', 'parameter_names': ['kp', 'n'], 'theta0': [1.0, 2.0],
        'value_min': [0.0, 1.0], 'value_max': [10.0, 5.0]})
    mapping = build_mapping(p)
    values, clipped = mapping.clip([12.0, 2.5])
    assert values.tolist() == [10.0, 2.5] and clipped
    assert not mapping.clip([3.0, 2.0])[1]
    assert Mapping.convert([2.6, 2.6], [3, INTEGER]) == [2.6, 3]
    assert isinstance(Mapping.convert([2.6], [INTEGER])[0], int)
    assert Mapping.convert([2.5, 3.5, -0.6], [INTEGER] * 3) == [2, 4, -1]   # half to even


@pytest.mark.parametrize('change, error, why', [
    ({'parameter_names': ['kp']}, DimensionError, 'must have 2, one per component'),
    ({'parameter_names': ['kp', 'kp']}, ParameterRangeError, 'must be distinct'),
    ({'target_node': ''}, ParameterRangeError, "target_node: '' is not allowed"),
    ({'value_min': [0.0]}, DimensionError, 'value_min: has 1 entries: must have 2'),
    ({'value_min': [5.0, 0.0], 'value_max': [1.0, 1.0]}, ParameterRangeError, 'must be <'),
])
def test_inconsistent_adapter_parameters_are_named(change, error, why):
    p = executable('theta_to_params').resolve(dict(
        {'target_node': '/pid', 'parameter_names': ['kp', 'kd'], 'theta0': [1.0, 2.0]},
        **change))
    with pytest.raises(error, match=why):
        build_mapping(p)


def test_adapters_are_registered_and_documented():
    found = executables()
    assert {'y_from_topic', 'theta_to_params'} <= set(found)
    assert found['theta_to_params'].names >= {
        'target_node', 'parameter_names', 'rate', 'restore_on_exit', 'value_min', 'value_max'}
    assert found['y_from_topic'].names >= {'topic', 'type', 'field', 'sign', 'scale'}
    readme = (REPO / 'README.md').read_text()
    for name in ('`y_from_topic`', '`theta_to_params`', '`target_node`', '`restore_on_exit`'):
        assert name in readme, name


# -- the run plan ---------------------------------------------------------------------------
def overrides(workdir, node):
    """Return the parameters the run writes for ``node`` (its second params file)."""
    text = (Path(workdir) / f'{node}.params.yaml').read_text()
    return yaml.safe_load(text)[node]['ros__parameters']


def test_plant_none_plans_the_adapters_in_real_time(tmp_path):
    scenario = load_scenario(str(SCENARIO))
    assert scenario.own_system
    cmds, kinds, params = node_commands(scenario, 'lockstep', record=str(tmp_path / 'r.mcap'),
                                        workdir=str(tmp_path), watch=('theta_hat', 'y'))
    assert kinds == {'y_from_topic': 'y_from_topic', 'theta_to_params': 'theta_to_params',
                     'estimator': 'rls_estimator', 'controller': 'es_controller',
                     'recorder': 'mcap_recorder'}
    for node, argv in cmds.items():
        assert argv[-2:] == ['-r', f'__node:={node}']
        assert overrides(tmp_path, node)['mode'] == 'realtime'      # whatever was asked
    assert overrides(tmp_path, 'y_from_topic')['start_gate'] == ['y:3']   # est, rec, monitor
    controller = overrides(tmp_path, 'controller')
    assert controller['wait_for_subscribers'] == 4     # estimator, both adapters, recorder
    assert controller['start_gate'] == ['theta_hat:3',  # theta_to_params, recorder, monitor
                                        'dither:2']     # estimator, recorder
    recorder = overrides(tmp_path, 'recorder')
    assert '/tracking_error' in recorder['topics'] and 'theta_applied' in recorder['topics']
    assert 'plant_state' not in recorder['topics'] and '/clock' not in recorder['topics']
    assert recorder['node_names'] == ['y_from_topic', 'theta_to_params', 'estimator',
                                      'controller']
    text = (tmp_path / 'recorder.params.yaml').read_text()
    assert "- 'y'" in text                              # rcl reads a bare y as a bool
    assert recorder_topics(params)[-1] == '/tracking_error'


def test_plant_none_checks_names_and_values_before_any_start(tmp_path):
    base = load_scenario(str(SCENARIO))
    cases = [(['y_from_topic.fiedl=data'], "did you mean 'field'"),
             (['theta_to_params.parameter_names=[kp, kd]'], 'must have 1, one per component'),
             (['y_from_topic.field=data.x'], 'y_from_topic.field'),
             (['y_from_topic.sign=2'], 'must be one of 1, -1')]
    for sets, why in cases:
        with pytest.raises(Exception, match=why):
            node_commands(base.with_overrides(sets), 'realtime', workdir=str(tmp_path))
    assert parse_set('theta_to_params.value_max=[20]') == ('theta_to_params', 'value_max',
                                                           [20])
    with pytest.raises(ScenarioError, match="plant: 'none' runs against your own system"):
        simulate(str(SCENARIO))


def test_duration_of_the_run_is_y_from_topic_duration(tmp_path):
    cmds, _, params = node_commands(load_scenario(str(SCENARIO)), 'realtime', duration=7.5,
                                    workdir=str(tmp_path))
    assert params['y_from_topic']['duration'] == 7.5
    assert overrides(tmp_path, 'y_from_topic')['duration'] == 7.5
    assert 'recorder' not in cmds


# -- report without a known optimum ---------------------------------------------------------
def test_path_metrics_say_where_theta_went_and_what_y_did():
    t = np.arange(101) * 0.1                               # 10 s
    theta = np.where(t < 5.0, 1.0 + t, 6.0)[:, None]
    y = np.where(t < 5.0, -2.0, -1.0)
    out = path_metrics(t, theta, y)
    assert out['theta_hat_initial'] == [1.0] and out['theta_hat_final'] == [6.0]
    assert out['y_initial'] == -2.0 and out['y_final'] == -1.0     # first 10 %, last 25 %
    assert out['y_improvement'] == 1.0 and out['y_improvement_relative'] == 0.5
    assert len(out['path']) == 10 and out['path'][0]['t'] == 0.0
    assert out['path'][0]['theta_hat'] == [pytest.approx(1.45)]     # t = 0 .. 0.9
    assert out['path'][-1]['y'] == -1.0 and out['path'][-1]['t'] == pytest.approx(9.0)
    run = type('Run', (), {'t': t, 'theta_hat': theta, 'y': y, 'y_true': np.full(101, np.nan),
                           'plant': {}, 'plant_info': {}, 'run_info': {}})
    metrics = compute_metrics(run)
    assert metrics['final_error'] is None and metrics['y_improvement'] == 1.0


# -- the example's optimum ------------------------------------------------------------------
def test_the_examples_optimum_is_certified():
    cert = mass_spring.certificate({})
    assert cert['left'] > cert['rms'] and cert['right'] > cert['rms']
    assert abs(cert['grid_kd'] - cert['kd']) <= cert['grid_step']
    assert cert['simulated_rms'] == pytest.approx(cert['rms'], rel=1e-9)   # exact stepping
    assert cert['kd'] == pytest.approx(9.6326, abs=1e-4)
    assert abs(cert['kd'] - cert['analytic_kd']) < 1.0          # zeta 1/2, settled response
    long = mass_spring.certificate({'half_period': 1.0})        # settles: the analytic value
    assert long['kd'] == pytest.approx(long['analytic_kd'], abs=1e-3)


def test_the_examples_loop_rejects_unstable_gains():
    physics = [mass_spring.DEFAULTS[k] for k in ('mass', 'damping', 'stiffness')]
    assert mass_spring.stable(*physics, 300.0, 0.0, 9.0)
    why = mass_spring.why_unstable(*physics, 300.0, 0.0, -1.0)
    assert 'kd: -1.0 must be finite and >= 0' in why
    assert 'unstable' in mass_spring.why_unstable(*physics, 300.0, 1e6, 0.1)
    assert not mass_spring.stable(*physics, math.nan, 0.0, 9.0)

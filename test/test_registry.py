"""
The registry of executables: one parameter table each, plug-in maps, unknown names.

- ``rlses params`` lists every executable, the recorder and the player included;
- a closed numeric range reaches the ROS descriptor (what ``ros2 param describe`` shows);
- a misspelt parameter name stops ``rlses simulate``, ``rlses run`` and a hand-started node
  with one line naming it and the closest valid name;
- a user's map, installed as a package with an entry point, runs offline and through the
  nodes alike, and an unknown map name lists the available ones.
"""

import contextlib
import io
import json
import os
import subprocess
import sys

from conftest import node_argv, TIMEOUT, write_scenario
import pytest
import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from rlses_ros.core.registry import executable, executables
from rlses_ros.tools.cli import params_main
from rlses_ros.tools.procs import find_executable

PLUGIN = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'plugins', 'rlses_test_maps')

#: a 2-D scenario on the plug-in map (its maximum 3.0 at (0.4, -0.1))
BOWL = {
    '/**': {'sample_time': 0.01, 'theta0': [0.25, 0.05]},
    'rlses_run': {'plant': 'static_map_plant', 'estimator': 'rls_estimator'},
    'plant': {'map': 'tilted_bowl', 'u_star': [0.4, -0.1], 'noise_sigma': 0.01, 'seed': 4,
              'duration': 4.0},
}


def rlses(*args, env=None):
    """Run the rlses CLI; return (exit code, stdout, stderr lines)."""
    out = subprocess.run(find_executable('rlses') + list(args), capture_output=True, text=True,
                         timeout=TIMEOUT * 4, env=env)
    return out.returncode, out.stdout, [x for x in out.stderr.splitlines() if x.strip()]


def test_rlses_params_lists_every_executable():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert params_main([]) == 0
    text = out.getvalue()
    names = set(executables())
    assert {'es_controller', 'rls_estimator', 'demod_estimator', 'static_map_plant',
            'dynamic_plant', 'abs_wheel_plant', 'mcap_recorder', 'mcap_player'} <= names
    for name in names:
        assert f'`{name}`:' in text, name
    assert '| `topics` |' in text and '| `pace_topic` |' in text      # recorder, player
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert params_main(['no_such_exe']) == 2


def test_every_executable_declares_each_parameter_once():
    for name, exe in executables().items():
        declared = [s.name for s in exe.all_specs]
        assert len(declared) == len(set(declared)), (name, declared)
        assert exe.name == name


def test_closed_ranges_are_in_the_ros_descriptors():
    """``ros2 param describe`` shows floating_point_range / integer_range of closed ranges."""
    from plant_sim_nodes.node import ABSWheelPlantNode
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = ABSWheelPlantNode(context=context, enable_rosout=False)
        try:
            (mu,) = node.describe_parameters(['mu_max'])
            assert [(r.from_value, r.to_value, r.step) for r in mu.floating_point_range] == [
                (0.0, 2.0, 0.0)]
            (seed,) = node.describe_parameters(['seed'])
            assert [(r.from_value, r.to_value) for r in seed.integer_range] == [(0, 2 ** 31 - 1)]
            (sample_time,) = node.describe_parameters(['sample_time'])  # (0, 1]: not closed
            assert not sample_time.floating_point_range
            assert sample_time.read_only and 'allowed: > 0 and <= 1' in \
                sample_time.additional_constraints
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize('sections, extra, words', [
    ({'controller': {'gian': 3.0}}, [], ['controller.gian', "did you mean 'gain'"]),
    ({}, ['--set', 'controller.gian=3'], ['controller.gian', "did you mean 'gain'"]),
    ({'/**': {'dither_amplitud': [0.02]}}, [],
     ['/**.dither_amplitud', "did you mean 'dither_amplitude'"]),
    ({'plant': {'u_start': [0.2]}}, [], ['plant.u_start', "did you mean 'u_star'"]),
    ({'controler': {'gain': 3.0}}, [], ["'controler'", "did you mean 'controller'"]),
    ({'rlses_run': {'estimater': 'rls_estimator'}}, [],
     ['rlses_run.estimater', "did you mean 'estimator'"]),
])
@pytest.mark.parametrize('command', ['simulate', 'run'])
def test_a_misspelt_parameter_stops_the_run_before_anything_starts(
        command, sections, extra, words, ros_env, tmp_path):
    scenario = {'/**': {'theta0': [0.1]}, 'plant': {'duration': 1.0}}
    for node, params in sections.items():
        scenario.setdefault(node, {}).update(params)
    path = write_scenario(tmp_path / 'typo.yaml', scenario)
    code, out, err = rlses(command, path, *extra, *(['-o', str(tmp_path / 'r.mcap')] if
                                                    command == 'run' else []), env=ros_env)
    assert code == 2, (out, err)
    assert len(err) == 1, err
    for word in words:
        assert word in err[0], (word, err[0])
    assert not (tmp_path / 'r.mcap').exists()             # nothing started, nothing recorded


def test_a_node_started_by_hand_rejects_an_undeclared_parameter(nodes, probe, spawn_piped,
                                                                tmp_path):
    path = write_scenario(tmp_path / 'ok.yaml', {'/**': {'theta0': [0.1], 'tau': 0.2},
                                                 'controller': {'gain': 2.0}})
    process = spawn_piped('controller', node_argv('es_controller', 'controller', path,
                                                  params={'gian': 3.0}))
    _, err = process.communicate(timeout=TIMEOUT)
    lines = [x for x in err.decode().splitlines() if x.strip()]
    assert process.returncode == 2 and len(lines) == 1, lines
    assert 'controller.gian' in lines[0] and "did you mean 'gain'" in lines[0], lines[0]
    # a /** value belongs to every node of a run (tau is the plant's): the node accepts it
    probe.processes = [nodes.start('controller', node_argv('es_controller', 'controller',
                                                           path))]
    up = probe.wait_diag('controller', lambda d: 'step' in d, 'the controller up')
    assert up['step'] == '0'
    bad = write_scenario(tmp_path / 'bad.yaml', {'/**': {'theta0': [0.1]},
                                                 'controller': {'gain': 2.0, 'rate_limt': 1.0}})
    process = spawn_piped('controller', node_argv('es_controller', 'controller', bad))
    _, err = process.communicate(timeout=TIMEOUT)
    assert process.returncode == 2, err
    assert ('controller.rate_limt: is not a parameter of controller: did you mean '
            "'rate_limit'?") in err.decode()


# -- plug-in maps ----------------------------------------------------------------------------
@pytest.fixture(scope='module')
def plugin_installed():
    """Install the test's plug-in package into this venv for the module, then remove it."""
    pip = [sys.executable, '-m', 'pip', '--disable-pip-version-check', '--no-input']
    subprocess.run(pip + ['install', '--no-deps', '--no-build-isolation', '--no-index', '-q',
                          '-e', PLUGIN], check=True, capture_output=True, timeout=300)
    try:
        yield
    finally:
        subprocess.run(pip + ['uninstall', '-y', '-q', 'rlses_test_maps'],
                       capture_output=True, timeout=300)


def test_a_plugin_map_runs_offline_and_through_the_nodes_alike(plugin_installed, ros_env,
                                                               tmp_path):
    path = write_scenario(tmp_path / 'bowl.yaml', BOWL)
    code, out, err = rlses('simulate', path, '--json', env=ros_env)
    assert code == 0, err
    offline = json.loads(out)
    assert offline['final_error'] < 0.01                       # it found (0.4, -0.1)
    assert offline['y_loss'] is not None                       # y* = h(u_star) = 3.0
    code, out, err = rlses('run', path, '--json', '--quiet', '-o', str(tmp_path / 'b.mcap'),
                           env=ros_env)
    assert code == 0, err
    ros = json.loads(out)
    assert ros['theta_hat_final'] == offline['theta_hat_final']      # bit for bit
    assert ros['metrics']['final_error'] == offline['final_error']
    assert ros['metrics']['y_loss'] == offline['y_loss']


def test_an_unknown_map_lists_the_available_ones(tmp_path):
    path = write_scenario(tmp_path / 'nomap.yaml', dict(BOWL, plant={'map': 'no_such_map'}))
    code, _, err = rlses('simulate', path)
    assert code == 2 and len(err) == 1, err
    for word in ("'no_such_map'", 'paper_scalar', 'paper_vector', 'quadratic'):
        assert word in err[0], (word, err[0])


def test_the_builtin_plants_and_maps_are_entry_points_like_a_users():
    import importlib.metadata
    plants = {e.name: e.value for e in importlib.metadata.entry_points(group='rlses_ros.plants')}
    maps = {e.name for e in importlib.metadata.entry_points(group='rlses_ros.maps')}
    assert set(plants) >= {'static_map_plant', 'dynamic_plant', 'abs_wheel_plant'}
    assert maps >= {'paper_scalar', 'paper_vector', 'quadratic'}
    assert executable('abs_wheel_plant').role == 'plant'

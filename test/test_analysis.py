"""Tests of rlses report / export / plot on synthetic runs written with RunWriter."""

import csv
import json
import math
from pathlib import Path
import struct

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from rlses_ros.analysis import metrics
from rlses_ros.analysis.export import export_main
from rlses_ros.analysis.plot import FIGURE_DPI, FIGURE_WIDTH, plot_main
from rlses_ros.analysis.report import report_main
from rlses_ros.records.writer import RunWriter
from sensor_msgs.msg import JointState
from std_msgs.msg import String

STEP_NS = 10_000_000
STEPS = 20
THETA_STAR = [1.0, -0.5]
Y_STAR = 2.0


def joint_state(k, names, values):
    """Return a JointState of step k."""
    msg = JointState(name=list(names), position=[float(v) for v in values])
    sec, nanosec = divmod(k * STEP_NS, 1_000_000_000)
    msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    return msg


def theta_hat_of(k):
    """Return the synthetic estimate of step k (converges onto THETA_STAR)."""
    return [THETA_STAR[0] * (1 - 0.8 ** k), THETA_STAR[1] * (1 - 0.7 ** k)]


def y_true_of(k):
    """Return the synthetic noise-free output of step k."""
    return Y_STAR - 0.5 * sum((a - b) ** 2 for a, b in zip(theta_hat_of(k), THETA_STAR))


def write_es_run(path, missing_gradient=7):
    """Write a 2-D ES run of STEPS steps (one gradient sample missing)."""
    info = {'kind': 'QuadraticMap', 'theta_star': THETA_STAR, 'y_star': Y_STAR,
            'state_fields': ['u_0', 'u_1']}
    with RunWriter(str(path)) as writer:
        writer.write_message('/plant_info', String(data=json.dumps(info)), log_time=0)
        for k in range(STEPS):
            hat = theta_hat_of(k)
            theta = [hat[0] + 0.01, hat[1] - 0.01]
            writer.write_message('/theta_hat', joint_state(k, ['theta_0', 'theta_1'], hat))
            writer.write_message('/theta', joint_state(k, ['theta_0', 'theta_1'], theta))
            writer.write_message('/y', joint_state(k, ['y'], [y_true_of(k) + 0.001 * k]))
            writer.write_message('/plant_state', joint_state(
                k, ['y_true', 'u_0', 'u_1'], [y_true_of(k), *theta]))
            if k != missing_gradient:
                writer.write_message('/gradient', joint_state(
                    k, ['theta_0', 'theta_1'], [k, -k]))
        # the controller's theta of a step the plant never took: not a row
        writer.write_message('/theta', joint_state(STEPS, ['theta_0', 'theta_1'], [9, 9]))
        writer.update_metadata(parameters={'estimator': {'forgetting': 0.95}}, seed=1,
                               mode='lockstep', plant_info=info)


def write_abs_run(path, steps=30):
    """Write an ABS run: slip settles on lambda* = 0.1, the wheel stops at step 25."""
    info = {'kind': 'ABSWheel', 'theta_star': [0.1], 'y_star': 0.8, 'mu_max': 0.8,
            'lambda_star': 0.1, 'v0': 10.0, 'v_stop': 1.0, 'g': 9.81}
    fields = ['y_true', 'v', 'omega', 'slip', 'mu', 'distance', 'torque', 'done']
    with RunWriter(str(path)) as writer:
        writer.write_message('/plant_info', String(data=json.dumps(info)), log_time=0)
        for k in range(steps):
            slip = 0.1 * (1 - 0.7 ** k)
            v = 10.0 - 0.35 * k          # > v_stop until `done` at step 25
            values = [0.8, v, v / 0.3, slip, 0.8, 0.3 * k, 100.0 + k, float(k >= 25)]
            writer.write_message('/plant_state', joint_state(k, fields, values))
            writer.write_message('/y', joint_state(k, ['y'], [0.8]))
            writer.write_message('/theta_hat', joint_state(k, ['theta_0'], [slip]))
            writer.write_message('/theta', joint_state(k, ['theta_0'], [slip]))
            writer.write_message('/gradient', joint_state(k, ['theta_0'], [0.0]))


@pytest.fixture
def es_run(tmp_path):
    """Return the path of a synthetic ES run."""
    path = tmp_path / 'es_rls.mcap'
    write_es_run(path)
    return path


def png_size(path):
    """Return (width, height) from a PNG's IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    return struct.unpack('>II', data[16:24])


# -- export -----------------------------------------------------------------------------------
def test_export_columns_and_one_row_per_plant_step(es_run, tmp_path):
    out = tmp_path / 'out.csv'
    assert export_main([str(es_run), '-o', str(out)]) == 0
    with open(out, newline='') as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == ['t', 'y', 'y_true', 'theta_0', 'theta_1', 'theta_hat_0', 'theta_hat_1',
                       'gradient_0', 'gradient_1', 'plant_u_0', 'plant_u_1']
    assert len(rows) == 1 + STEPS
    table = np.array([[float(v) for v in row] for row in rows[1:]])
    ks = np.arange(STEPS)
    assert table[:, 0].tolist() == [k * STEP_NS / 1e9 for k in ks]
    assert table[:, 2].tolist() == [y_true_of(k) for k in ks]
    assert table[:, 5].tolist() == [theta_hat_of(k)[0] for k in ks]
    assert table[:, 3].tolist() == table[:, 9].tolist()       # theta applied == plant input
    assert math.isnan(table[7, 7]) and table[8, 7] == 8.0    # the missing gradient is NaN


def test_export_of_a_truncated_file_says_so(es_run, tmp_path, capsys):
    cut = tmp_path / 'cut.mcap'
    data = es_run.read_bytes()
    cut.write_bytes(data[:len(data) - 200])   # the footer and summary are gone
    out = tmp_path / 'cut.csv'
    assert export_main([str(cut), '-o', str(out)]) == 0
    assert 'truncated' in capsys.readouterr().err
    with open(out, newline='') as stream:
        assert len(list(csv.reader(stream))) == 1 + STEPS


# -- report -----------------------------------------------------------------------------------
def test_report_json_values(es_run, tmp_path, capsys):
    abs_path = tmp_path / 'abs.mcap'
    write_abs_run(abs_path)
    assert report_main([str(es_run), str(abs_path), '--json']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row['run'] for row in rows] == [str(es_run), str(abs_path)]
    es, brake = rows
    t = np.arange(STEPS) * STEP_NS / 1e9
    theta_hat = np.array([theta_hat_of(k) for k in range(STEPS)])
    y_true = np.array([y_true_of(k) for k in range(STEPS)])
    assert es['label'] == 'es_rls (rls)'
    assert es['truncated'] is False and es['steps'] == STEPS
    assert es['settle_time'] == metrics.settle_time(t, theta_hat, THETA_STAR)
    assert es['settle_time'] is not None
    assert es['final_error'] == pytest.approx(np.linalg.norm(theta_hat[-1] - THETA_STAR))
    assert es['y_loss'] == pytest.approx(np.mean((Y_STAR - y_true[t >= 0.75 * t[-1]]) / 2.0))
    assert es['iae'] == pytest.approx(np.sum(np.abs(theta_hat - THETA_STAR).sum(1)[:-1] * 0.01))
    assert 'stop_time' not in es
    assert brake['stop_time'] == pytest.approx(0.25)
    assert brake['stop_distance'] == pytest.approx(0.3 * 25)
    assert brake['distance_ratio'] == pytest.approx(7.5 / metrics.ideal_distance(10, 1, 0.8))
    t_abs = np.arange(30) * STEP_NS / 1e9
    slip = [0.1 * (1 - 0.7 ** k) for k in range(30)]
    assert brake['slip_settle_time'] == metrics.slip_settle_time(t_abs, slip, 0.1, 0.25)
    assert brake['slip_settle_time'] == t_abs[9]     # 0.7**8 = 0.058 > 0.05 > 0.7**9 = 0.040


def test_report_table_has_a_row_per_run(es_run, capsys):
    assert report_main([str(es_run), str(es_run)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split()[:4] == ['run', 'steps', 'duration', '(s)']
    assert len(lines) == 3 and lines[1].startswith('es_rls (rls)')


def test_report_shows_every_metric_of_the_kind_with_units(es_run, tmp_path, capsys):
    abs_path = tmp_path / 'abs.mcap'
    write_abs_run(abs_path, steps=200)                # past 1.5 s: slip_in_band is defined
    assert report_main([str(es_run), str(abs_path)]) == 0
    head, es, brake = capsys.readouterr().out.strip().splitlines()
    for column in ('settle_time (s)', 'y_loss (%)', 'stop_distance (m)',
                   'slip_estimate_settle_time (s)', 'slip_in_band (%)', 'iae (θ s)'):
        assert column in head, column
    names = [c.strip() for c in head.split('  ') if c.strip()][1:]
    es_cells = dict(zip(names, es.split()[2:]))          # after 'es_rls (rls)'
    brake_cells = dict(zip(names, brake.split()[1:]))
    t = np.arange(STEPS) * STEP_NS / 1e9
    loss = np.mean([(Y_STAR - y_true_of(k)) / Y_STAR for k in range(STEPS)
                    if t[k] >= 0.75 * t[-1]])
    assert es_cells['y_loss (%)'] == f'{100 * loss:.4g}'          # percent, 4 digits
    assert es_cells['stop_time (s)'] == '-'                      # not an ABS run
    assert brake_cells['slip_estimate_settle_time (s)'] == '0.09'
    assert brake_cells['slip_in_band (%)'] == '-'        # the wheel stops before 1.5 s
    assert 'None' not in es + brake


def test_slip_in_band_is_the_share_of_steps_in_the_band_until_the_stop():
    t = np.arange(10) * 0.5                              # 0 .. 4.5 s
    slip = np.array([0.0, 0.0, 0.0, 0.1, 0.104, 0.2, 0.1, 0.096, 0.5, 0.5])
    # window 1.5 .. 3.5 s (stop): 0.1, 0.104, 0.2, 0.1, 0.096 -> 4 of 5 within +-5 %
    assert metrics.slip_in_band(t, slip, 0.1, stop=3.5) == pytest.approx(0.8)
    assert metrics.slip_in_band(t, slip, 0.1, stop=1.0) is None


def test_time_metrics_that_never_came_say_never():
    from rlses_ros.analysis.units import format_metric
    assert format_metric('settle_time', None) == 'never'
    assert format_metric('resettle_time', None) == 'never'      # a new metric, by its name
    assert format_metric('y_loss', 0.00127) == '0.127 %'
    assert format_metric('stop_distance', 59.2463) == '59.25 m'
    assert format_metric('distance_ratio', None) == '-'
    assert format_metric('time_in_band', 0.5) == '50 %'


def test_report_of_a_missing_file_fails(tmp_path, capsys):
    assert report_main([str(tmp_path / 'missing.mcap')]) == 2         # bad input: one line
    assert 'missing.mcap' in capsys.readouterr().err


# -- plot: what is drawn ------------------------------------------------------------------------
REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope='module')
def pyplot():
    """Return matplotlib's pyplot on the Agg backend."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    return plt


def labels(axis):
    """Return the legend labels of an axis."""
    return axis.get_legend_handles_labels()[1]


def offline(name, duration):
    """Return an offline run of a shipped scenario (a RunData, like a record's)."""
    from rlses_ros.core.simulator import simulate
    return simulate(str(REPO / 'config' / f'{name}.yaml'), duration=duration)


def line_data(axis, label):
    """Return the y data of the line labelled ``label``."""
    return [line for line in axis.get_lines() if line.get_label() == label][0].get_ydata()


def test_plot_draws_the_band_theta_star_once_settle_markers_and_a_title(
        es_run, tmp_path, pyplot):
    from rlses_ros.analysis.plot import plot_figure
    from rlses_ros.analysis.runs import load_run
    other = tmp_path / 'es_demod.mcap'
    write_es_run(other, missing_gradient=3)
    runs = [(str(es_run), load_run(str(es_run))[1]), (str(other), load_run(str(other))[1])]
    figure = plot_figure(runs)
    try:
        theta, y, gradient = figure.axes[:3]
        assert labels(theta).count('θ*') == 1 and labels(theta).count('±2 % band') == 1
        assert labels(y).count('y*') == 1
        assert len(theta.patches) == 2               # a band per component, drawn once
        for band, star in zip(theta.patches, THETA_STAR):
            box = band.get_path().get_extents(band.get_patch_transform())
            assert (box.y0, box.y1) == (pytest.approx(star - 0.02 * abs(star)),
                                        pytest.approx(star + 0.02 * abs(star)))
        settle = metrics.settle_time(np.arange(STEPS) * STEP_NS / 1e9,
                                     [theta_hat_of(k) for k in range(STEPS)], THETA_STAR)
        assert [lab for lab in labels(theta) if 'settles at' in lab] == [
            f'es_rls settles at {settle:.3g} s', f'es_demod settles at {settle:.3g} s']
        assert 'es_rls: θ̂0' in labels(theta) and 'es_demod: θ̂1' in labels(theta)
        assert line_data(gradient, 'es_rls: ĥθ0')[5] == 5.0
        assert theta.get_ylabel().startswith('θ') and 'unit' in gradient.get_ylabel()
        assert figure.axes[2].get_xlabel() == 't (s)'
        title = figure._suptitle.get_text()
        assert 'es_rls: RLS (linear, gradient output), seed 1' in title
        assert 'es_demod' in title
        figure.canvas.draw()                           # legends right of the data
        for axis in figure.axes[:3]:
            legend = axis.get_legend()
            assert legend.get_window_extent().x0 >= axis.get_window_extent().x1
    finally:
        pyplot.close(figure)


def test_plot_estimator_panel_true_gradient_newton_step_and_zoom(pyplot):
    from rlses_ros.analysis.plot import plot_figure
    runs = [('scalar_rls', offline('scalar_rls', 2.0)),
            ('scalar_classical', offline('scalar_classical', 1.0))]
    figure = plot_figure(runs)
    try:
        theta, y, gradient, newton = figure.axes[:4]
        assert 'scalar_classical: ĥθ' in labels(gradient)
        truth = line_data(gradient, 'scalar_rls: true ∇h(θ̂)')
        # h'(u) = 10 (1.05 * 23 e^{-23 u} - 0.52) at theta_hat_0 = 0.01, about 0 at the optimum
        assert truth[0] == pytest.approx(10 * (1.05 * 23 * np.exp(-0.23) - 0.52), rel=1e-6)
        assert abs(truth[-1]) < 0.01 * abs(truth[0])
        estimate = line_data(gradient, 'scalar_rls: ĥθ')
        assert estimate[-1] == pytest.approx(truth[-1], abs=2.0)    # the estimate tracks it
        assert labels(newton) == ['scalar_rls: Newton step']        # only RLS outputs one
        assert 'units of θ' in newton.get_ylabel()
        step = newton.get_lines()[0].get_ydata()
        assert 0 < np.nanmax(np.abs(step)) <= 4 * 0.02 + 1e-12      # within the trust radius
        assert theta.get_xlim() == (0.0, pytest.approx(1.99))         # the longer run
        lengths = sorted(len(line.get_xdata()) for line in theta.get_lines()
                         if line.get_label().endswith('θ̂'))
        assert lengths == [100, 200]
        assert theta.child_axes == []          # the classical run never settles: no zoom
    finally:
        pyplot.close(figure)
    run = offline('scalar_rls', 2.0)
    figure = plot_figure([('scalar_rls', run)])
    try:
        (zoom,) = figure.axes[0].child_axes                              # the transient
        settle = metrics.settle_time(run.t, run.theta_hat, run.theta_star)
        assert zoom.get_label() == 'zoom' and zoom.get_xlim() == (0.0, 3 * settle)
    finally:
        pyplot.close(figure)


def test_plot_abs_run_slip_band_and_panels(tmp_path, pyplot):
    from rlses_ros.analysis.plot import plot_figure
    from rlses_ros.analysis.runs import load_run
    path = tmp_path / 'abs.mcap'
    write_abs_run(path)
    figure = plot_figure([(str(path), load_run(str(path))[1])])
    try:
        slip, mu, v, torque = figure.axes[:4]
        assert labels(slip).count('λ*') == 1 and '±5 % band' in labels(slip)
        (band,) = slip.patches
        box = band.get_path().get_extents(band.get_patch_transform())
        assert (box.y0, box.y1) == (pytest.approx(0.095), pytest.approx(0.105))
        assert 'abs: θ̂ (slip reference)' in labels(slip)
        assert labels(mu) == ['abs: μ', 'μ_max']
        assert v.get_ylabel() == 'speed v (m/s)' and torque.get_ylabel() == 'torque τ (N m)'
    finally:
        pyplot.close(figure)


def test_plot_main_writes_the_figure(es_run, tmp_path):
    out = tmp_path / 'fig.png'
    assert plot_main([str(es_run), '-o', str(out)]) == 0
    assert png_size(out)[0] == int(FIGURE_WIDTH * FIGURE_DPI)


T0_SEC = 1_800_000_000


@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
def test_realtime_rows_hold_the_newest_estimate(mode, tmp_path, capsys):
    """
    Real time: a row takes the newest theta_hat stamped at or before it (lockstep: none).

    Every node stamps with its own clock, so theta_hat rarely shares a stamp with a plant
    step; times count from the first step, not from the epoch.
    """
    path = tmp_path / f'{mode}.mcap'
    info = {'kind': 'QuadraticMap', 'theta_star': [1.0], 'y_star': Y_STAR}
    with RunWriter(str(path)) as writer:
        writer.write_message('/plant_info', String(data=json.dumps(info)), log_time=0)
        # clock stamps (t0 = 1.8e9 s, as a real-time run has), plant steps at t0 + 0..90 ms
        for k in range(10):
            for topic, names in (('/y', ['y']), ('/plant_state', ['y_true'])):
                msg = joint_state(k, names, [Y_STAR])
                msg.header.stamp.sec += T0_SEC
                writer.write_message(topic, msg)
        for ms, value in ((5, 0.2), (25, 0.9), (26, 1.0), (71, 1.5), (83, 1.0)):
            msg = joint_state(0, ['theta_0'], [value])
            msg.header.stamp = Time(sec=T0_SEC, nanosec=ms * 1_000_000)
            writer.write_message('/theta_hat', msg)
        writer.update_metadata(seed=1, mode=mode, plant_info=info)
    assert export_main([str(path), '-o', str(tmp_path / 'out.csv')]) == 0
    capsys.readouterr()
    with open(tmp_path / 'out.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    column = [r['theta_hat_0'] for r in rows]
    if mode == 'lockstep':
        assert all(v in ('', 'nan') for v in column), column
        return
    assert [float(v) if v not in ('', 'nan') else None for v in column] == [
        None, 0.2, 0.2, 1.0, 1.0, 1.0, 1.0, 1.0, 1.5, 1.0]   # 30 ms: the 26 ms one, not 25
    assert report_main([str(path), '--json']) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row['settle_time'] == pytest.approx(0.09)     # from the first step, not epoch
    assert row['final_error'] == pytest.approx(0.0)


def test_realtime_rows_are_the_plant_steps_and_a_foreign_y_is_counted(tmp_path, capsys):
    """
    Real time: a y that is no plant step (another publisher, stamp 0) is no row.

    It stays in the record and ``report`` counts it; the time line still starts at the
    plant's first step (a foreign row at stamp 0 would put every time at 1.8e9 s).
    """
    path = tmp_path / 'foreign.mcap'
    info = {'kind': 'QuadraticMap', 'theta_star': [1.0], 'y_star': Y_STAR}
    with RunWriter(str(path)) as writer:
        writer.write_message('/plant_info', String(data=json.dumps(info)), log_time=0)
        writer.write_message('/y', joint_state(0, ['y'], [-5.0]))         # foreign, t = 0
        signals = (('/y', ['y'], Y_STAR), ('/plant_state', ['y_true'], Y_STAR),
                   ('/theta_hat', ['theta_0'], 1.0))
        for k in range(10):
            for topic, names, value in signals:
                msg = joint_state(k, names, [value])
                msg.header.stamp.sec += T0_SEC
                writer.write_message(topic, msg)
        writer.update_metadata(seed=1, mode='realtime', plant_info=info)
    assert export_main([str(path), '-o', str(tmp_path / 'out.csv')]) == 0
    capsys.readouterr()
    with open(tmp_path / 'out.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert [float(r['t']) for r in rows] == pytest.approx([0.01 * k for k in range(10)])
    assert [float(r['y']) for r in rows] == [Y_STAR] * 10
    assert report_main([str(path), '--json']) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row['steps'] == 10 and row['foreign_y'] == 1
    assert report_main([str(path)]) == 0
    assert 'foreign_y' in capsys.readouterr().out.splitlines()[0]


def test_demo_table_compares_the_schemes_side_by_side():
    from rlses_ros.tools.demo import format_table
    text = format_table([
        ('scalar', [('RLS', {'settle_time': 0.5, 'final_error': 0.001, 'y_loss': 0.00127}),
                    ('classical', {'settle_time': 2.0, 'final_error': 0.002, 'y_loss': 0.0013}),
                    ('Newton', {'settle_time': 5.0, 'final_error': 0.002, 'y_loss': 0.0013})]),
        ('abs', [('RLS', {'stop_distance': 59.2, 'distance_ratio': 1.034, 'stop_time': 3.77,
                          'slip_estimate_settle_time': 1.0, 'ideal_distance': 57.28}),
                 ('classical', {'stop_distance': 59.1, 'distance_ratio': 1.032,
                                'stop_time': 3.77, 'slip_estimate_settle_time': None})])])
    lines = text.splitlines()
    assert lines[1].split() == ['scalar', 'RLS', '0.5', 's', '0.001', '0.127', '%']
    assert 'settle_time: classical / RLS = 4.00x, Newton / RLS = 10.00x' in text  # not 0.25x
    assert 'slip_est(5%)' in lines[5]
    assert lines[7].split()[:6] == ['abs', 'classical', '59.1', 'm', '1.032', 'never']
    assert 'slip_estimate_settle_time: classical never' in text
    assert '57.28 m' in text

"""
The Foxglove layout shipped as ``config/foxglove/rlses.json`` (built with ``foxglove.layouts``).

Two tabs.  *ES*: θ (thin), θ̂ and θ* per component; y, y_true and y*; the estimator (the
gradient estimate ĥθ, ``/gradient.velocity``, and the output the controller integrates,
``/gradient.position``: the Newton step with ``output: newton``, on the right axis); the
/diagnostics summary.  *ABS*: slip with θ̂ (the slip reference) and λ*; μ with μ_max; v;
the braking torque.  Every series plots against the header stamp (the step time), and
names plant fields through the bridge's ``/rlses/plant_state`` view, so one layout fits every
plant.  ``rlses foxglove-layout`` rewrites the file; a test checks it is current.
"""

import argparse
import os

from rlses_ros.nodes.tables import DEFAULT_TOPICS

from .foxglove_bridge import PLANT_STATE_VIEW

__all__ = ['layout', 'layout_json', 'served_topics', 'foxglove_layout_main', 'LAYOUT_PATH']

LAYOUT_PATH = os.path.join('config', 'foxglove', 'rlses.json')
#: components drawn per vector signal (more are one series away in Foxglove)
COMPONENTS = 2
VIEW = PLANT_STATE_VIEW


def served_topics():
    """Return the topics the bridge serves (the recorder's, and the plant_state view)."""
    return {'/' + t.lstrip('/') for t in DEFAULT_TOPICS} | {VIEW}


def _series(fl, value, label, style='solid', size=None, right=False):
    return fl.PlotSeries(value=value, label=label, line_style=style, line_size=size,
                         timestamp_method='headerStamp', enabled=True,
                         use_right_y_axis=True if right else None)


def _plot(fl, title, series, ylabel, right_label=None):
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=series, show_legend=True, legend_display='top', y_axis_label=ylabel,
        x_axis_label='t (s)', x_axis_display_method='relative', is_synced=True,
        right_y_axis=fl.PlotRightAxis(label=right_label) if right_label else None))


def layout():
    """Return the rlses_ros Foxglove layout, a ``foxglove.layouts.Layout`` object."""
    import foxglove.layouts as fl
    theta, y, estimator = [], [], []
    for i in range(COMPONENTS):
        theta += [_series(fl, f'/theta.position[{i}]', f'θ{i} = θ̂ + S', size=0.5),
                  _series(fl, f'/theta_hat.position[{i}]', f'θ̂{i}', size=2),
                  _series(fl, f'{VIEW}.theta_star_{i}', f'θ*{i}', 'dashed')]
        estimator += [_series(fl, f'/gradient.velocity[{i}]', f'ĥθ{i} (gradient estimate)'),
                      _series(fl, f'/gradient.position[{i}]', f'output{i} (Newton step)',
                              'dashed', right=True)]
    y = [_series(fl, '/y.position[0]', 'y (measured)', size=0.5),
         _series(fl, f'{VIEW}.y_true', 'y (noise-free)', size=2),
         _series(fl, f'{VIEW}.y_star', 'y*', 'dashed')]
    es = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=_plot(fl, 'θ, θ̂, θ*', theta, 'θ')),
        fl.SplitItem(content=_plot(fl, 'y, y*', y, 'y')),
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(proportion=2, content=_plot(
                fl, 'estimator', estimator, 'ĥθ (y per unit θ)', 'Newton step (θ)')),
            fl.SplitItem(content=fl.DiagnosticsSummaryPanel(
                title='diagnostics', config=fl.DiagnosticsSummaryConfig(
                    topic_to_render='/diagnostics', sort_by_level=True)))]))])
    brake = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=_plot(fl, 'slip λ, θ̂ (slip reference), λ*', [
            _series(fl, f'{VIEW}.slip', 'λ (wheel slip)', size=2),
            _series(fl, '/theta_hat.position[0]', 'θ̂ (slip reference)'),
            _series(fl, f'{VIEW}.theta_star_0', 'λ*', 'dashed')], 'slip (1)')),
        fl.SplitItem(content=_plot(fl, 'friction μ, μ_max', [
            _series(fl, f'{VIEW}.mu', 'μ'),
            _series(fl, '/y.position[0]', 'y: μ from noisy dv/dt', size=0.5),
            _series(fl, f'{VIEW}.y_star', 'μ_max', 'dashed')], 'μ (1)')),
        fl.SplitItem(content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=_plot(fl, 'speed v', [_series(fl, f'{VIEW}.v', 'v')],
                                       'v (m/s)')),
            fl.SplitItem(content=_plot(fl, 'braking torque τ', [
                _series(fl, f'{VIEW}.torque', 'τ')], 'τ (N m)'))]))])
    return fl.Layout(content=fl.TabContainer(tabs=[
        fl.TabItem(title='ES', content=es), fl.TabItem(title='ABS', content=brake)]))


def layout_json():
    """Return the layout as the JSON text of config/foxglove/rlses.json."""
    import json
    return json.dumps(json.loads(layout().to_json()), indent=2, ensure_ascii=False) + '\n'


def foxglove_layout_main(argv=None):
    """``rlses foxglove-layout [-o FILE]``: write the Foxglove layout."""
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    ap = argparse.ArgumentParser(prog='rlses foxglove-layout',
                                 description='Write the Foxglove layout of rlses_ros '
                                             '(Foxglove: Layouts > Import from file).')
    ap.add_argument('-o', '--output', default=os.path.join(here, LAYOUT_PATH),
                    help='file to write (default: the source tree config/foxglove/rlses.json)')
    args = ap.parse_args(argv)
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    with open(args.output, 'w', encoding='utf-8') as f:
        f.write(layout_json())
    print(args.output)
    return 0

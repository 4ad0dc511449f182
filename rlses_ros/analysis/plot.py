"""
``rlses plot``: runs overlaid as a control engineer puts them in a paper.

ES runs, three or four panels on one time axis:

1. θ̂ per run (θ = θ̂ + S thin behind it), θ* once (dashed black) with its ±2 % band (the
   band of ``settle_time``, shaded), a settle marker per run (dotted vertical line, its time
   in the legend), and, when every run settles in the first quarter, a zoom on the
   transient (inset);
2. y (thin) and the noise-free y per run, y* once;
3. the gradient estimate ĥθ per run against the true gradient ∇h(θ̂) of the map (dashed
   black, :mod:`rlses_ros.analysis.truth`);
4. only when a run's estimator outputs the Newton step (``output: newton``): that step, on
   its own axis (in units of θ, not of the gradient).

ABS runs: slip λ and θ̂ (the slip reference) with λ* once and its ±5 % band, settle markers
of the slip estimate; μ with μ_max; v; the braking torque.  Legends sit right of the axes,
outside the data; the title names scenario, scheme and seed of each run; runs of different
lengths share the time axis up to the longest.  :func:`plot_figure` returns the matplotlib
figure (the tests inspect what is drawn); :func:`plot_main` saves it.
"""

import argparse
import math
import os
import sys
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np
from rlses_ros.core.errors import one_line, RecordError
from rlses_ros.core.rundata import RunData

from .metrics import compute_metrics, is_abs, SETTLE_TOL, SLIP_TOL
from .runs import load_run
from .truth import true_gradient

__all__ = ['FIGURE_DPI', 'FIGURE_WIDTH', 'plot_figure', 'plot_main', 'run_title']

#: figure width in inches (height: 2.4 in per panel); with FIGURE_DPI about 1100 px wide
FIGURE_WIDTH = 11.0
#: resolution of ``rlses plot``
FIGURE_DPI = 100
#: a zoom on the transient is drawn when every run settles before this share of its length
ZOOM_WHEN = 0.25


def _scheme(arrays: RunData) -> str:
    """Return the scheme of a run: its estimator and output (e.g. 'RLS, Newton output')."""
    estimator = arrays.params.get('estimator', {})
    if 'forgetting' in estimator:
        model = estimator.get('model', 'linear')
        out = 'Newton output' if estimator.get('output') == 'newton' else 'gradient output'
        return f'RLS ({model}, {out})'
    if 'highpass_frequency' in estimator:
        return 'classical (demodulation)'
    return ''


def run_title(path: str, arrays: RunData) -> str:
    """Return 'scenario: scheme, seed N' of one run."""
    scenario = os.path.splitext(os.path.basename(path))[0]
    seed = arrays.run_info.get('seed', arrays.params.get('plant', {}).get('seed'))
    parts = [p for p in (_scheme(arrays), f'seed {seed}' if seed not in (None, '') else '')
             if p]
    return f'{scenario}: {", ".join(parts)}' if parts else scenario


def _times(arrays: RunData) -> np.ndarray:
    """Return the step times counted from the first step (real-time stamps are clock times)."""
    t = np.asarray(arrays.t, dtype=float)
    return t - t[0] if t.size and arrays.run_info.get('mode') == 'realtime' else t


def _newton(arrays: RunData) -> bool:
    """Return True if the run's estimator output is the Newton step, not the gradient."""
    return arrays.params.get('estimator', {}).get('output') == 'newton'


def _estimate(arrays: RunData) -> np.ndarray:
    """Return the gradient estimate per step (the output itself when it is the gradient)."""
    est = arrays.gradient_estimate
    if est is not None and np.size(est) and np.any(np.isfinite(est)):
        return est
    return None if _newton(arrays) else arrays.gradient


def _band(axis: Any, value: float, tol: float, label: Optional[str]) -> None:
    """Draw value (dashed black) and its relative +-tol band (shaded)."""
    half = tol * abs(value) if value else tol
    axis.axhspan(value - half, value + half, color='0.5', alpha=0.18, linewidth=0,
                 label=f'±{tol * 100:g} % band' if label else None)
    axis.axhline(value, color='black', linestyle='--', linewidth=1.0, label=label)


def _settle_marker(axis: Any, when: Optional[float], color: Any, what: str) -> None:
    if when is not None and math.isfinite(when):
        axis.axvline(when, color=color, linestyle=':', linewidth=1.2,
                     label=f'{what} settles at {when:.3g} s')


def _robust_limits(series: List[np.ndarray]) -> Optional[Tuple[float, float]]:
    """Return y limits holding the 1..99 % range of the values (spikes clipped), or None."""
    values = np.concatenate([np.ravel(s)[np.isfinite(np.ravel(s))] for s in series] or [[]])
    if values.size == 0:
        return None
    low, high = np.percentile(values, [1, 99])
    pad = 0.1 * (high - low) or 0.1 * max(abs(high), 1e-9)
    return low - pad, high + pad


def _es(axes: List[Any], runs: List[Tuple[str, RunData]], colors: List[Any]) -> None:
    """Draw ES runs: theta, y, the gradient estimate (and the Newton step)."""
    stars = []
    y_stars = []
    settles = []
    gradients = []
    for (path, arrays), color in zip(runs, colors):
        t, name = _times(arrays), os.path.splitext(os.path.basename(path))[0]
        metrics = compute_metrics(arrays)
        n = arrays.dimension
        for i in range(n):
            sub = f'{i}' if n > 1 else ''
            axes[0].plot(t, arrays.theta[:, i], color=color, linewidth=0.4, alpha=0.35)
            axes[0].plot(t, arrays.theta_hat[:, i], color=color, linewidth=1.5,
                         linestyle=('-', '--', '-.', ':')[i % 4], label=f'{name}: θ̂{sub}')
        star = arrays.theta_star
        if star is not None and not any(np.array_equal(star, s) for s in stars):
            stars.append(star)
        if arrays.y_star is not None and arrays.y_star not in y_stars:
            y_stars.append(arrays.y_star)
        settles.append((metrics.get('settle_time'), t[-1] if t.size else 0.0))
        _settle_marker(axes[0], metrics.get('settle_time'), color, name)
        axes[1].plot(t, arrays.y, color=color, linewidth=0.4, alpha=0.35)
        axes[1].plot(t, arrays.y_true, color=color, linewidth=1.4,
                     label=f'{name}: y (noise-free; thin: measured)')
        estimate = _estimate(arrays)
        if estimate is not None:
            for i in range(n):
                sub = f'{i}' if n > 1 else ''
                axes[2].plot(t, estimate[:, i], color=color, linewidth=1.2,
                             linestyle=('-', '--')[i % 2], label=f'{name}: ĥθ{sub}')
            gradients.append(estimate)
        truth = true_gradient(arrays)
        if truth is not None:
            for i in range(n):
                sub = f'{i}' if n > 1 else ''
                axes[2].plot(t, truth[:, i], color=color, linewidth=0.9, linestyle='--',
                             alpha=0.9, dashes=(2, 2),
                             label=f'{name}: true ∇h(θ̂){sub}')
            gradients.append(truth)
        if len(axes) > 3 and _newton(arrays):
            for i in range(n):
                sub = f'{i}' if n > 1 else ''
                axes[3].plot(t, arrays.gradient[:, i], color=color, linewidth=1.2,
                             label=f'{name}: Newton step{sub}')
    for k, star in enumerate(stars):
        for i, value in enumerate(star):
            _band(axes[0], float(value), SETTLE_TOL, 'θ*' if k == 0 and i == 0 else None)
    for k, value in enumerate(y_stars):
        axes[1].axhline(value, color='black', linestyle='--', linewidth=1.0,
                        label='y*' if k == 0 else None)
    axes[2].axhline(0.0, color='0.6', linewidth=0.6)
    limits = _robust_limits(gradients)
    if limits is not None:
        axes[2].set_ylim(*limits)
    axes[0].set_ylabel('θ (units of θ)')
    axes[1].set_ylabel('y (units of y)')
    axes[2].set_ylabel('gradient ĥθ\n(y per unit θ)')
    if len(axes) > 3:
        axes[3].set_ylabel('Newton step\n(units of θ)')
    _zoom(axes[0], settles, stars)


def _zoom(axis: Any, settles: List[Tuple[Optional[float], float]], stars: List[Any]) -> None:
    """Inset on the transient when every run settles early (copying the drawn lines)."""
    if not settles or any(s is None or s > ZOOM_WHEN * end for s, end in settles) or not stars:
        return
    end = min(max(3.0 * max(s for s, _ in settles), 0.05), max(e for _, e in settles))
    inset = axis.inset_axes([0.55, 0.1, 0.42, 0.55])
    for line in axis.get_lines():
        x, y = line.get_xdata(), line.get_ydata()
        if len(x) > 2:
            inset.plot(x, y, color=line.get_color(), linewidth=line.get_linewidth(),
                       linestyle=line.get_linestyle(), alpha=line.get_alpha())
    for star in stars:
        for value in star:
            half = SETTLE_TOL * abs(value) if value else SETTLE_TOL
            inset.axhspan(value - half, value + half, color='0.5', alpha=0.18, linewidth=0)
            inset.axhline(value, color='black', linestyle='--', linewidth=1.0)
    inset.set_xlim(0.0, end)
    inset.set_title(f'transient, 0 to {end:.2g} s', fontsize='small')
    inset.tick_params(labelsize='x-small')
    inset.set_label('zoom')


def _abs(axes: List[Any], runs: List[Tuple[str, RunData]], colors: List[Any]) -> None:
    """Draw ABS runs: slip with lambda* and its band, mu, v, torque."""
    lambdas, mus = [], []
    for (path, arrays), color in zip(runs, colors):
        t, name = _times(arrays), os.path.splitext(os.path.basename(path))[0]
        plant, info = arrays.plant, arrays.plant_info
        nan = np.full(len(t), np.nan)
        metrics = compute_metrics(arrays)
        axes[0].plot(t, plant.get('slip', nan), color=color, linewidth=0.8, alpha=0.6,
                     label=f'{name}: wheel slip λ')
        if arrays.dimension:
            axes[0].plot(t, arrays.theta_hat[:, 0], color=color, linewidth=1.6,
                         label=f'{name}: θ̂ (slip reference)')
        _settle_marker(axes[0], metrics.get('slip_estimate_settle_time'), color,
                       f'{name}: θ̂')
        if info.get('lambda_star') is not None and info['lambda_star'] not in lambdas:
            lambdas.append(info['lambda_star'])
        if info.get('mu_max') is not None and info['mu_max'] not in mus:
            mus.append(info['mu_max'])
        axes[1].plot(t, plant.get('mu', nan), color=color, linewidth=1.2, label=f'{name}: μ')
        axes[2].plot(t, plant.get('v', nan), color=color, linewidth=1.2, label=f'{name}: v')
        axes[3].plot(t, plant.get('torque', nan), color=color, linewidth=1.0,
                     label=f'{name}: τ')
    for k, value in enumerate(lambdas):
        _band(axes[0], float(value), SLIP_TOL, 'λ*' if k == 0 else None)
    for k, value in enumerate(mus):
        axes[1].axhline(value, color='black', linestyle='--', linewidth=1.0,
                        label='μ_max' if k == 0 else None)
    for axis, label in zip(axes, ('slip λ (1)', 'friction μ (1)', 'speed v (m/s)',
                                  'torque τ (N m)')):
        axis.set_ylabel(label)


def plot_figure(runs: Sequence[Tuple[str, RunData]]) -> Any:
    """Return the figure of ``runs`` ((path, RunData) pairs); the caller closes it."""
    from matplotlib import pyplot
    runs = list(runs)
    abs_plot = any(is_abs(arrays) for _, arrays in runs)
    panels = 4 if abs_plot or any(_newton(a) for _, a in runs) else 3
    figure, axes = pyplot.subplots(panels, 1, sharex=True, squeeze=False,
                                   figsize=(FIGURE_WIDTH, 2.4 * panels + 0.8),
                                   dpi=FIGURE_DPI, layout='constrained')
    axes = list(axes[:, 0])
    colors = pyplot.rcParams['axes.prop_cycle'].by_key()['color']
    colors = [colors[i % len(colors)] for i in range(len(runs))]
    (_abs if abs_plot else _es)(axes, runs, colors)
    longest = max((_times(a)[-1] for _, a in runs if len(a)), default=1.0)
    for axis in axes:
        axis.grid(True, linewidth=0.3)
        axis.set_xlim(0.0, longest)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='small',
                        frameon=False)
    axes[-1].set_xlabel('t (s)')
    figure.suptitle('\n'.join(run_title(path, arrays) for path, arrays in runs))
    return figure


def plot_main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``rlses plot RUN.mcap [RUN.mcap ...] -o FIG.png``: runs overlaid, paper style.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments after ``plot``.

    Returns
    -------
    int
        0, or 2 (one line on stderr) if a run cannot be read, the format is unknown
        or the figure cannot be written.

    """
    parser = argparse.ArgumentParser(
        prog='rlses plot',
        description='Plot runs overlaid, as for a paper: theta with theta* and its +-2 %% '
                    'band, settle markers, y, the gradient estimate against the true '
                    'gradient, the Newton step on its own axis (ABS: slip with the +-5 %% band, '
                    'mu, v, torque).')
    parser.add_argument('runs', nargs='+', metavar='RUN.mcap', help='MCAP records to overlay')
    parser.add_argument('-o', '--output', required=True, metavar='FIG.png',
                        help='image to write (PNG, SVG, PDF by its extension)')
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    extension = os.path.splitext(args.output)[1].lstrip('.').lower()
    if extension not in formats:
        what = f'format {extension!r} is not supported' if extension else 'has no extension'
        print(f'rlses plot: error: {args.output}: {what}: the name must end in one of '
              f'{", ".join("." + f for f in sorted(formats))}', file=sys.stderr)
        return 2
    try:
        runs = [(path, load_run(path)[1]) for path in args.runs]
    except (OSError, RecordError) as err:
        print(f'rlses plot: error: {one_line(err)}', file=sys.stderr)
        return 2
    figure = plot_figure(runs)
    try:
        figure.savefig(args.output, dpi=FIGURE_DPI)
    except OSError as err:
        print(f'rlses plot: error: {one_line(err)}', file=sys.stderr)
        return 2
    finally:
        pyplot.close(figure)
    print(f'{args.output}: {len(runs)} run(s)')
    return 0

"""``rlses plot``: runs overlaid in the style of the paper."""

import argparse
import math
import sys
from typing import Any, Optional, Sequence

import numpy as np
from rlses_ros.core.errors import RecordError
from rlses_ros.core.rundata import RunData

from .metrics import is_abs
from .runs import load_run, run_label

__all__ = ['FIGURE_DPI', 'FIGURE_SIZE', 'plot_main']

#: figure size of ``rlses plot`` in inches; with FIGURE_DPI the PNG is 1200 x 900 pixels
FIGURE_SIZE = (12.0, 9.0)
#: resolution of ``rlses plot``
FIGURE_DPI = 100


def _hline(axis: Any, value: Optional[float], color: Any, label: Optional[str]) -> None:
    """Mark a reference value as a dashed horizontal line."""
    if value is not None and math.isfinite(value):
        axis.axhline(value, color=color, linestyle='--', linewidth=1.0, label=label)


def _plot_es(axes: Any, arrays: RunData, label: str, color: Any, first: bool) -> None:
    """Plot theta, y and the gradient estimate of one run on three axes."""
    info = arrays.plant_info
    theta_star = info.get('theta_star') or []
    for i in range(arrays.dimension):
        name = f'{label} θ̂{i}' if arrays.dimension > 1 else f'{label} θ̂'
        axes[0].plot(arrays.t, arrays.theta[:, i], color=color, linewidth=0.5, alpha=0.3)
        axes[0].plot(arrays.t, arrays.theta_hat[:, i], color=color, linewidth=1.4,
                     linestyle='-' if i % 2 == 0 else '--', label=name)
        if i < len(theta_star):
            _hline(axes[0], theta_star[i], color, f'{label} θ*' if i == 0 else None)
        axes[2].plot(arrays.t, arrays.gradient[:, i], color=color, linewidth=1.0,
                     alpha=1.0 - 0.35 * (i % 2), label=f'{label} ĥθ{i}')
    axes[1].plot(arrays.t, arrays.y, color=color, linewidth=0.6, alpha=0.4,
                 label=f'{label} y')
    axes[1].plot(arrays.t, arrays.y_true, color=color, linewidth=1.2,
                 label=f'{label} y (noise-free)')
    _hline(axes[1], info.get('y_star'), color, 'y*' if first else None)
    for axis, ylabel in zip(axes, ('θ̂ (thin: θ = θ̂ + S)', 'y',
                                   'estimator output\n(ĥθ, or Newton step)')):
        axis.set_ylabel(ylabel)


def _plot_abs(axes: Any, arrays: RunData, label: str, color: Any, first: bool) -> None:
    """Plot slip (with lambda*), mu, v and torque of one ABS run on four axes."""
    info, plant, t = arrays.plant_info, arrays.plant, arrays.t
    nan = np.full(len(t), np.nan)
    axes[0].plot(t, plant.get('slip', nan), color=color, linewidth=1.0, label=f'{label} λ')
    if arrays.dimension:
        axes[0].plot(t, arrays.theta_hat[:, 0], color=color, linewidth=0.8, linestyle=':',
                     label=f'{label} θ̂ (slip reference)')
    _hline(axes[0], info.get('lambda_star'), color, 'λ*' if first else None)
    axes[1].plot(t, plant.get('mu', nan), color=color, linewidth=1.0, label=f'{label} μ')
    _hline(axes[1], info.get('mu_max'), color, 'μ_max' if first else None)
    axes[2].plot(t, plant.get('v', nan), color=color, linewidth=1.0, label=f'{label} v')
    axes[3].plot(t, plant.get('torque', nan), color=color, linewidth=1.0,
                 label=f'{label} τ')
    for axis, ylabel in zip(axes, ('slip λ', 'friction μ', 'v (m/s)', 'torque τ (N m)')):
        axis.set_ylabel(ylabel)


def plot_main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``rlses plot RUN.mcap [RUN.mcap ...] -o FIG.png``: runs overlaid, paper style.

    ES runs: theta with theta* (dashed), y with y* (dashed), the gradient estimate.  ABS
    runs: slip with lambda*, mu with mu_max, v and the braking torque.  The PNG has the
    fixed size :data:`FIGURE_SIZE` x :data:`FIGURE_DPI` (1200 x 900 pixels).

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments after ``plot``.

    Returns
    -------
    int
        0, or 1 if a run cannot be read or the figure cannot be written.

    """
    parser = argparse.ArgumentParser(prog='rlses plot',
                                     description='Plot runs overlaid, in the style of the paper.')
    parser.add_argument('runs', nargs='+', metavar='RUN.mcap')
    parser.add_argument('-o', '--output', required=True, metavar='FIG.png')
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot

    try:
        runs = [(path, load_run(path)[1]) for path in args.runs]
    except (OSError, RecordError) as err:
        print(f'rlses plot: {err}', file=sys.stderr)
        return 1
    abs_runs = [is_abs(arrays) for _, arrays in runs]
    panels = 4 if any(abs_runs) else 3
    figure, axes = pyplot.subplots(panels, 1, sharex=True, figsize=FIGURE_SIZE,
                                   dpi=FIGURE_DPI)
    colors = pyplot.rcParams['axes.prop_cycle'].by_key()['color']
    for index, (path, arrays) in enumerate(runs):
        draw = _plot_abs if abs_runs[index] else _plot_es
        draw(axes, arrays, run_label(path, arrays), colors[index % len(colors)], index == 0)
    for axis in axes:
        axis.grid(True, linewidth=0.3)
        if axis.has_data():
            axis.legend(loc='best', fontsize='small')
    axes[-1].set_xlabel('t (s)')
    figure.suptitle(', '.join(run_label(path, arrays) for path, arrays in runs))
    try:
        figure.savefig(args.output, dpi=FIGURE_DPI)
    except OSError as err:
        print(f'rlses plot: {err}', file=sys.stderr)
        return 1
    finally:
        pyplot.close(figure)
    print(f'{args.output}: {len(runs)} run(s)')
    return 0

"""
Offline analysis of run records: ``rlses report``, ``rlses export`` and ``rlses plot``.

Each command reads its runs with :func:`rlses_ros.record.read_run`, so a file cut short
or never finished (a recorder killed with SIGKILL) is read as far as it is intact; a line
on stderr says so.  The entry points take the arguments after the sub-command, e.g.
``report_main(['run.mcap', '--json'])``, and return the exit status.
"""

import argparse
import csv
import json
import math
import os
import sys
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .metrics import compute_metrics, is_abs
from .record import read_run, RecordError, run_arrays, RunArrays, RunRecord

__all__ = ['FIGURE_DPI', 'FIGURE_SIZE', 'export_columns', 'export_main', 'load_run',
           'plot_main', 'report_main', 'report_rows', 'run_label']

#: figure size of ``rlses plot`` in inches; with FIGURE_DPI the PNG is 1200 x 900 pixels
FIGURE_SIZE = (12.0, 9.0)
#: resolution of ``rlses plot``
FIGURE_DPI = 100

_TABLE_COLUMNS = ('steps', 'duration', 'settle_time', 'final_error', 'y_loss', 'iae')
_ABS_COLUMNS = ('stop_time', 'stop_distance', 'distance_ratio', 'slip_settle_time')


def load_run(path: str) -> Tuple[RunRecord, RunArrays]:
    """
    Read a run and align its topics; report a truncated file on stderr.

    Parameters
    ----------
    path : str
        MCAP file.

    Returns
    -------
    tuple
        The :class:`RunRecord` and its :class:`RunArrays`.

    """
    record = read_run(path)
    if record.truncated:
        print(record.message, file=sys.stderr)
    return record, run_arrays(record)


def _estimator_kind(run_info: Dict[str, Any]) -> str:
    """Return 'rls' or 'demod' from the estimator's recorded parameters ('' if unknown)."""
    parameters = run_info.get('parameters')
    estimator = parameters.get('estimator', {}) if isinstance(parameters, dict) else {}
    if 'forgetting' in estimator:
        return 'rls'
    if 'highpass_frequency' in estimator:
        return 'demod'
    return ''


def run_label(path: str, arrays: RunArrays) -> str:
    """Return a legend label: the file name, and the estimator kind when recorded."""
    label = os.path.splitext(os.path.basename(path))[0]
    kind = _estimator_kind(arrays.run_info)
    return f'{label} ({kind})' if kind else label


def report_rows(paths: Sequence[str]) -> List[Dict[str, Any]]:
    """
    Return one dict per run: run, label, truncated and the metrics of SPEC section 8.

    Parameters
    ----------
    paths : sequence of str
        MCAP files.

    Returns
    -------
    list of dict
        Rows in the order of ``paths``.

    """
    rows = []
    for path in paths:
        record, arrays = load_run(path)
        row: Dict[str, Any] = {'run': path, 'label': run_label(path, arrays),
                               'truncated': record.truncated}
        row.update(compute_metrics(arrays))
        rows.append(row)
    return rows


def _cell(value: Any) -> str:
    """Format one table cell: '-' for None, 4 significant digits for floats."""
    if value is None:
        return '-'
    if isinstance(value, float):
        return f'{value:.4g}'
    return str(value)


def _table(rows: List[Dict[str, Any]]) -> str:
    """Return the report table (fixed-width text, one row per run)."""
    columns = ['label', 'truncated', *_TABLE_COLUMNS]
    if any('stop_time' in row for row in rows):
        columns += _ABS_COLUMNS
    cells = [columns] + [[_cell(row.get(c)) for c in columns] for row in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns))]
    return '\n'.join('  '.join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip()
                     for line in cells)


def _json_safe(value: Any) -> Any:
    """Return a value with NaN/Inf floats replaced by None (strict JSON)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def report_main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``rlses report RUN.mcap [RUN.mcap ...] [--json]``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments after ``report`` (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 if a file cannot be read.

    """
    parser = argparse.ArgumentParser(prog='rlses report',
                                     description='Metrics of recorded runs, one row per run.')
    parser.add_argument('runs', nargs='+', metavar='RUN.mcap')
    parser.add_argument('--json', action='store_true', help='print a JSON list of rows')
    args = parser.parse_args(argv)
    try:
        rows = report_rows(args.runs)
    except (OSError, RecordError) as err:
        print(f'rlses report: {err}', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps([{k: _json_safe(v) for k, v in row.items()} for row in rows],
                         indent=2))
    else:
        print(_table(rows))
    return 0


# -- export ---------------------------------------------------------------------------------
def export_columns(arrays: RunArrays) -> List[Tuple[str, np.ndarray]]:
    """
    Return the CSV columns of a run as (name, values) pairs.

    ``t``, ``y``, ``y_true``, ``theta_<i>``, ``theta_hat_<i>``, ``gradient_<i>`` and
    ``plant_<field>`` for every plant field except ``y_true``, one value per plant step.

    Parameters
    ----------
    arrays : RunArrays
        Aligned run.

    Returns
    -------
    list of tuple
        Column name and array (K,).

    """
    columns = [('t', arrays.t), ('y', arrays.y), ('y_true', arrays.y_true)]
    for prefix, values in (('theta', arrays.theta), ('theta_hat', arrays.theta_hat),
                           ('gradient', arrays.gradient)):
        columns += [(f'{prefix}_{i}', values[:, i]) for i in range(values.shape[1])]
    columns += [(f'plant_{name}', values) for name, values in arrays.plant.items()]
    return columns


def export_main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``rlses export RUN.mcap -o OUT.csv``: one row per plant step.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments after ``export``.

    Returns
    -------
    int
        0, or 1 if the run cannot be read or the CSV cannot be written.

    """
    parser = argparse.ArgumentParser(prog='rlses export',
                                     description='Export a run as CSV, one row per plant step.')
    parser.add_argument('run', metavar='RUN.mcap')
    parser.add_argument('-o', '--output', required=True, metavar='OUT.csv')
    args = parser.parse_args(argv)
    try:
        _, arrays = load_run(args.run)
        columns = export_columns(arrays)
        with open(args.output, 'w', newline='', encoding='utf-8') as stream:
            writer = csv.writer(stream)
            writer.writerow([name for name, _ in columns])
            for row in range(len(arrays)):
                writer.writerow([repr(float(values[row])) for _, values in columns])
    except (OSError, RecordError) as err:
        print(f'rlses export: {err}', file=sys.stderr)
        return 1
    print(f'{args.output}: {len(arrays)} rows, {len(columns)} columns')
    return 0


# -- plot -----------------------------------------------------------------------------------
def _hline(axis: Any, value: Optional[float], color: Any, label: Optional[str]) -> None:
    """Mark a reference value as a dashed horizontal line."""
    if value is not None and math.isfinite(value):
        axis.axhline(value, color=color, linestyle='--', linewidth=1.0, label=label)


def _plot_es(axes: Any, arrays: RunArrays, label: str, color: Any, first: bool) -> None:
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


def _plot_abs(axes: Any, arrays: RunArrays, label: str, color: Any, first: bool) -> None:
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

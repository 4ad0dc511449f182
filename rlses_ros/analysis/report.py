"""
``rlses report``: the metrics of recorded runs, one row per run.

A run without a known optimum (your own system) has the columns of where theta_hat went and
what y did (``theta_hat_final``, ``y_initial``, ``y_final``, ``y_improvement``), and its
path (theta_hat and y over ten segments of the run) is printed below the table.
"""

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Optional, Sequence

from rlses_ros.core.errors import one_line, RecordError
from rlses_ros.records.arrays import foreign_y

from .metrics import compute_metrics
from .runs import load_run, run_label
from .units import format_metric, header

__all__ = ['report_main', 'report_rows', 'report_table']

#: row keys that are not metrics (or not table cells: the path is printed below the table)
_NOT_METRICS = ('run', 'label', 'truncated', 'path', 'theta_hat_initial')


def report_rows(paths: Sequence[str]) -> List[Dict[str, Any]]:
    """
    Return one dict per run: run, label, truncated and the metrics of its kind.

    Also ``foreign_y``: y messages that are not plant steps (another publisher on ``y``);
    they stay in the record but are no rows of the run.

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
        row['foreign_y'] = foreign_y(record, arrays.stamps)
        rows.append(row)
    return rows


def report_table(rows: List[Dict[str, Any]]) -> str:
    """
    Return the report table: one row per run, one column per metric of the runs' kinds.

    Columns are every metric any row has (in the order computed), with units in the
    header; a time that never came is 'never', a metric a run does not define '-' (a run
    without a known optimum defines no settle time; a column no run defines is left out).
    A truncated record is marked after its label; ``foreign_y`` is a column only when a run
    has y messages that are not plant steps.  Runs without a known optimum have their
    path below the table.
    """
    def defined(row, metric):                # no optimum (a path): None is not 'never'
        return metric in row and not ('path' in row and row[metric] is None)

    metrics: List[str] = []
    for row in rows:
        metrics += [k for k in row if k not in _NOT_METRICS and k not in metrics]
    metrics = [m for m in metrics if any(defined(row, m) for row in rows)]
    if not any(row.get('foreign_y') for row in rows):
        metrics = [m for m in metrics if m != 'foreign_y']     # shown only when there are
    cells = [['run'] + [header(m) for m in metrics]]
    for row in rows:
        label = row['label'] + (' (truncated)' if row.get('truncated') else '')
        cells.append([label] + [format_metric(m, row[m], unit=False) if defined(row, m)
                                else '-' for m in metrics])
    widths = [max(len(line[i]) for line in cells) for i in range(len(cells[0]))]
    lines = ['  '.join(cell.rjust(w) if i else cell.ljust(w)
                       for i, (cell, w) in enumerate(zip(line, widths))).rstrip()
             for line in cells]
    for row in rows:
        if row.get('path'):
            lines.append(f"\npath of {row['label']} (segment start t in s, mean theta_hat, "
                         'mean y):')
            lines.extend(f"  {format_metric('t', p['t'])!s:>8}  "
                         f"{format_metric('theta_hat', p['theta_hat'])!s:<24}  "
                         f"{format_metric('y', p['y'])}" for p in row['path'])
    return '\n'.join(lines)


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
        0, or 2 (one line on stderr) if a file cannot be read or is not a run.

    """
    parser = argparse.ArgumentParser(
        prog='rlses report',
        description="Metrics of recorded runs, one row per run: every metric of the run's "
                    'kind (ABS runs: the stop and slip metrics too), with units; y_loss and '
                    'shares in percent, a time that never came as "never".')
    parser.add_argument('runs', nargs='+', metavar='RUN.mcap', help='MCAP records of runs')
    parser.add_argument('--json', action='store_true',
                        help='print a JSON list of rows (raw values: seconds, fractions)')
    args = parser.parse_args(argv)
    try:
        rows = report_rows(args.runs)
    except (OSError, RecordError) as err:
        print(f'rlses report: error: {one_line(err)}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps([{k: _json_safe(v) for k, v in row.items()} for row in rows],
                         indent=2))
    else:
        print(report_table(rows))
    return 0

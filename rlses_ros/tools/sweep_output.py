"""
The files of a sweep: results.csv (a row per run), summary.csv and the printed table.

results.csv: ``seed``, one column per grid parameter (``NODE.PARAM``), every metric of the
run's kind, ``error`` (empty for a run that finished), and ``record`` with ``--records``.
A metric that is None (a settle time that never happens, a y_loss without y*) is an empty
cell; numbers are written as Python's shortest repr, so they read back exactly.  The file
is rewritten whole (to a temporary file, then renamed), rows in the sweep's order, so it is
always complete and the same whatever order the runs finished in.

summary.csv: a row per grid point, ranked: ``rank``, the grid values, ``runs``,
``failed``, then ``<metric>_median`` and ``<metric>_worst`` of every metric.  Worst is the
largest value, or the smallest for metrics where more is better (:data:`HIGHER_IS_BETTER`);
a time metric that is None (never) counts as infinite.
"""

import csv
import math
import os

import numpy as np

__all__ = ['read_rows', 'write_rows', 'metric_columns', 'summarise', 'format_table',
           'write_summary', 'HIGHER_IS_BETTER', 'HEADLINE', 'number']

#: metrics where a larger value is better (the worst run is the smallest)
HIGHER_IS_BETTER = {'time_in_band', 'slip_in_band'}
#: columns of results.csv that are not metrics
NOT_METRICS = {'error', 'record'}
#: metrics left out of the summary (the same for every run of a point)
NOT_SUMMARISED = {'steps', 'duration'}
#: metrics of the printed table, by run kind (the ranked metric is always shown first)
HEADLINE = {
    'static': ('settle_time', 'final_error', 'y_loss'),
    'abs': ('distance_ratio', 'slip_estimate_settle_time', 'stop_time'),
}


def number(text):
    """Return a cell as float (None for an empty cell)."""
    return None if text in ('', None) else float(text)


def _cell(value):
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value)
    return str(value)


def read_rows(path):
    """Return (columns, rows as dicts of cells) of an existing results.csv, or ([], [])."""
    if not os.path.exists(path):
        return [], []
    with open(path, newline='', encoding='utf-8') as f:
        reader = csv.DictReader(f)
        rows = [dict(row) for row in reader]
        return list(reader.fieldnames or []), rows


def metric_columns(rows, identity):
    """Return the metric columns of rows: first-seen order (rows in sweep order)."""
    seen = []
    for row in rows:
        for key in row:
            if key not in identity and key not in NOT_METRICS and key not in seen:
                seen.append(key)
    return seen


def write_rows(path, identity, rows, records=False):
    """Write results.csv atomically: identity columns, metrics, error (and record)."""
    columns = list(identity) + metric_columns(rows, identity) + ['error'] + (
        ['record'] if records else [])
    tmp = path + '.tmp'
    with open(tmp, 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, columns, extrasaction='ignore')
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(row.get(k)) if not isinstance(row.get(k), str)
                             else row[k] for k in columns})
    os.replace(tmp, path)
    return columns


def _values(rows, metric):
    """Return the numbers of a metric over rows (time metrics: None -> inf; else skipped)."""
    out = []
    for row in rows:
        v = row.get(metric)
        v = number(v) if isinstance(v, str) or v is None else float(v)
        if v is None:
            if metric.endswith('_time'):
                out.append(math.inf)
            continue
        if not math.isnan(v):
            out.append(v)
    return out


def summarise(points, rows_of, metrics, rank=None):
    """
    Return the summary rows: per grid point median and worst of every metric, ranked.

    ``points``: [(point key, {column: cell})]; ``rows_of(key)``: the finished rows of the
    point.  Ranked by the median of ``rank`` (then its worst), best first; points without
    a value for it last.
    """
    out = []
    metrics = [m for m in metrics if m not in NOT_SUMMARISED]
    for key, cells in points:
        rows = rows_of(key)
        ok = [r for r in rows if not r.get('error')]
        row = dict(cells, runs=len(rows), failed=len(rows) - len(ok))
        for m in metrics:
            v = _values(ok, m)
            higher = m in HIGHER_IS_BETTER
            row[f'{m}_median'] = float(np.median(v)) if v else None
            row[f'{m}_worst'] = (float(min(v) if higher else max(v))) if v else None
        out.append(row)
    if rank:
        sign = -1.0 if rank in HIGHER_IS_BETTER else 1.0

        def order(row):
            med, worst = row.get(f'{rank}_median'), row.get(f'{rank}_worst')
            return (med is None, sign * (med if med is not None else 0.0),
                    sign * (worst if worst is not None else 0.0))
        out.sort(key=order)
    for i, row in enumerate(out):
        row['rank'] = i + 1
    return out


def write_summary(path, grid_columns, summary, metrics):
    """Write summary.csv (atomically)."""
    metrics = [m for m in metrics if m not in NOT_SUMMARISED]
    columns = ['rank'] + list(grid_columns) + ['runs', 'failed'] + [
        f'{m}_{s}' for m in metrics for s in ('median', 'worst')]
    tmp = path + '.tmp'
    with open(tmp, 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, columns, extrasaction='ignore')
        writer.writeheader()
        for row in summary:
            writer.writerow({k: _cell(row.get(k)) for k in columns})
    os.replace(tmp, path)


def _short(value, metric):
    if value is None:
        return '-'
    if math.isinf(value):
        return 'never' if metric.endswith('_time') else 'inf'
    if metric == 'y_loss':
        return f'{100.0 * value:.3g} %'
    return f'{value:.4g}'


def format_table(summary, grid_columns, metrics, rank=None, limit=30):
    """Return the printed table: rank, grid values, runs, 'median / worst' of the metrics."""
    abs_run = 'distance_ratio' in metrics
    shown = [m for m in HEADLINE['abs' if abs_run else 'static'] if m in metrics]
    if rank and rank in metrics:
        shown = [rank] + [m for m in shown if m != rank]
    header = ['rank'] + list(grid_columns) + ['runs'] + [
        f'{m} (median / worst)' for m in shown]
    rows = []
    for row in summary[:limit]:
        runs = str(row['runs']) + (f" ({row['failed']} failed)" if row['failed'] else '')
        rows.append([str(row['rank'])] + [str(row.get(c, '')) for c in grid_columns] + [runs]
                    + [f"{_short(row.get(f'{m}_median'), m)} / "
                       f"{_short(row.get(f'{m}_worst'), m)}" for m in shown])
    widths = [max(len(x) for x in col) for col in zip(header, *rows)]
    lines = ['  '.join(h.ljust(w) for h, w in zip(header, widths)).rstrip(),
             '  '.join('-' * w for w in widths)]
    lines += ['  '.join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    if len(summary) > limit:
        lines.append(f'({len(summary) - limit} more grid points in summary.csv)')
    return '\n'.join(lines)

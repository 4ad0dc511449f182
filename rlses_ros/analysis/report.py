"""``rlses report``: the metrics of recorded runs, one row per run."""

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Optional, Sequence

from rlses_ros.core.errors import RecordError
from rlses_ros.records.arrays import foreign_y

from .metrics import compute_metrics
from .runs import load_run, run_label

__all__ = ['report_main', 'report_rows']

_TABLE_COLUMNS = ('steps', 'duration', 'settle_time', 'final_error', 'y_loss', 'iae')
_ABS_COLUMNS = ('stop_time', 'stop_distance', 'distance_ratio', 'slip_settle_time')


def report_rows(paths: Sequence[str]) -> List[Dict[str, Any]]:
    """
    Return one dict per run: run, label, truncated, the metrics of SPEC section 8.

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
    if any(row.get('foreign_y') for row in rows):
        columns.append('foreign_y')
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

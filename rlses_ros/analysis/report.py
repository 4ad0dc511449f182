"""``rlses report``: the metrics of recorded runs, one row per run."""

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Optional, Sequence

from rlses_ros.core.errors import one_line, RecordError

from .metrics import compute_metrics
from .runs import load_run, run_label
from .units import format_metric, header

__all__ = ['report_main', 'report_rows', 'report_table']

#: row keys that are not metrics
_NOT_METRICS = ('run', 'label', 'truncated')


def report_rows(paths: Sequence[str]) -> List[Dict[str, Any]]:
    """
    Return one dict per run: run, label, truncated and the metrics of its kind.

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


def report_table(rows: List[Dict[str, Any]]) -> str:
    """
    Return the report table: one row per run, one column per metric of the runs' kinds.

    Columns are every metric any row has (in the order computed), with units in the
    header; a time that never came is 'never', a metric a run does not define '-'.  A
    truncated record is marked after its label.
    """
    metrics: List[str] = []
    for row in rows:
        metrics += [k for k in row if k not in _NOT_METRICS and k not in metrics]
    cells = [['run'] + [header(m) for m in metrics]]
    for row in rows:
        label = row['label'] + (' (truncated)' if row.get('truncated') else '')
        cells.append([label] + [format_metric(m, row.get(m), unit=False) if m in row
                                else '-' for m in metrics])
    widths = [max(len(line[i]) for line in cells) for i in range(len(cells[0]))]
    return '\n'.join('  '.join(cell.rjust(w) if i else cell.ljust(w)
                               for i, (cell, w) in enumerate(zip(line, widths))).rstrip()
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

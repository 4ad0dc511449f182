"""``rlses export``: a run as CSV, one row per plant step."""

import argparse
import csv
import sys
from typing import List, Optional, Sequence, Tuple

import numpy as np
from rlses_ros.core.errors import one_line, RecordError
from rlses_ros.core.rundata import RunData

from .runs import load_run

__all__ = ['export_columns', 'export_main']


def export_columns(arrays: RunData) -> List[Tuple[str, np.ndarray]]:
    """
    Return the CSV columns of a run as (name, values) pairs.

    ``t``, ``y``, ``y_true``, ``theta_<i>``, ``theta_hat_<i>``, ``gradient_<i>`` and
    ``plant_<field>`` for every plant field except ``y_true``, one value per plant step.

    Parameters
    ----------
    arrays : RunData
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
        0, or 2 (one line on stderr) if the run cannot be read or the CSV cannot be
        written.

    """
    parser = argparse.ArgumentParser(prog='rlses export',
                                     description='Export a run as CSV, one row per plant step.')
    parser.add_argument('run', metavar='RUN.mcap', help='MCAP record of a run')
    parser.add_argument('-o', '--output', required=True, metavar='OUT.csv',
                        help='CSV file to write (t, y, y_true, theta_<i>, ..., plant_<field>)')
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
        print(f'rlses export: error: {one_line(err)}', file=sys.stderr)
        return 2
    print(f'{args.output}: {len(arrays)} rows, {len(columns)} columns')
    return 0

"""Loading recorded runs for the analysis commands: the record and its per-step data."""

import os
import sys
from typing import Any, Dict, Tuple

from rlses_ros.core.rundata import RunData
from rlses_ros.records.arrays import run_data
from rlses_ros.records.reader import read_run, RunRecord

__all__ = ['load_run', 'run_label']


def load_run(path: str) -> Tuple[RunRecord, RunData]:
    """
    Read a run and align its topics; report a truncated file on stderr.

    Parameters
    ----------
    path : str
        MCAP file.

    Returns
    -------
    tuple
        The :class:`RunRecord` and its :class:`RunData`.

    """
    record = read_run(path)
    arrays = run_data(record)               # (raises for a record that is not a run)
    if record.truncated:
        print(record.message, file=sys.stderr)
    return record, arrays


def _estimator_kind(run_info: Dict[str, Any]) -> str:
    """Return 'rls' or 'demod' from the estimator's recorded parameters ('' if unknown)."""
    parameters = run_info.get('parameters')
    estimator = parameters.get('estimator', {}) if isinstance(parameters, dict) else {}
    if 'forgetting' in estimator:
        return 'rls'
    if 'highpass_frequency' in estimator:
        return 'demod'
    return ''


def run_label(path: str, arrays: RunData) -> str:
    """Return a legend label: the file name, and the estimator kind when recorded."""
    label = os.path.splitext(os.path.basename(path))[0]
    kind = _estimator_kind(arrays.run_info)
    return f'{label} ({kind})' if kind else label

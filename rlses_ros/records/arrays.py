"""
The per-step arrays of a recorded run (:class:`~rlses_ros.core.rundata.RunData`).

:func:`run_data` aligns the ES topics of a :class:`~rlses_ros.records.reader.RunRecord` by
header stamp, the rows being the plant's steps, so that a record and an offline run are
compared with the same metrics.
"""

import json
from typing import Any, Dict, List, Tuple

import numpy as np
from rlses_ros.core.errors import RecordError
from rlses_ros.core.rundata import RunData

from .reader import RunRecord

__all__ = ['run_data']


JOINT_STATE = 'sensor_msgs/msg/JointState'


def _joint_states(record: RunRecord, name: str) -> Dict[int, Tuple[List[str], List[float]]]:
    """
    Return stamp (ns) -> (names, positions) of a JointState topic; later samples win.

    Raises RecordError for a topic of another type or a message that cannot be decoded.
    """
    topic = record.find_topic(name)
    if topic is None:
        return {}
    if record.types.get(topic) != JOINT_STATE:
        raise RecordError(f'{record.path}: {topic} is {record.types.get(topic) or "untyped"}, '
                          f'not {JOINT_STATE}: not a record of an rlses_ros run')
    samples = {}
    for index, msg in enumerate(record.messages[topic]):
        if isinstance(msg, (bytes, bytearray, memoryview)):
            raise RecordError(f'{record.path}: message {index} of {topic} cannot be decoded '
                              'with the schema in the file (or the record was read with '
                              'decode=False)')
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        samples[stamp] = (list(msg.name), list(msg.position))
    return samples


def _velocities(record: RunRecord, name: str) -> Dict[int, Tuple[List[str], List[float]]]:
    """Return stamp (ns) -> (names, velocity) of a JointState topic, where velocity is set."""
    topic = record.find_topic(name)
    samples = {}
    for msg in record.messages[topic] if topic is not None else ():
        velocity = list(getattr(msg, 'velocity', ()) or ())
        if velocity:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            samples[stamp] = (list(msg.name), velocity)
    return samples


def _vector_column(samples: Dict[int, Tuple[List[str], List[float]]],
                   stamps: np.ndarray, width: int, hold: bool = False) -> np.ndarray:
    """
    Return a (K, width) array of positions at the given stamps, NaN where missing.

    ``hold`` (real-time runs, where every node stamps with its own clock): a stamp without
    its own sample takes the newest sample stamped at or before it (zero-order hold), as
    the plant saw it; NaN before the first sample.
    """
    out = np.full((len(stamps), width), np.nan)
    own = np.array(sorted(samples), dtype=np.int64) if hold else None
    for row, stamp in enumerate(stamps):
        sample = samples.get(int(stamp))
        if sample is None and hold and own.size:
            index = int(np.searchsorted(own, stamp, side='right')) - 1
            sample = samples[int(own[index])] if index >= 0 else None
        if sample is not None:
            values = sample[1][:width]
            out[row, :len(values)] = values
    return out


def _latest_plant_info(record: RunRecord) -> Dict[str, Any]:
    """Return the last decodable ``plant_info`` JSON, or the metadata's copy, or {}."""
    topic = record.find_topic('plant_info')
    for msg in reversed(record.messages.get(topic, []) if topic else []):
        try:
            info = json.loads(getattr(msg, 'data', ''))
        except (TypeError, ValueError):
            continue
        if isinstance(info, dict):
            return info
    info = record.run_info.get('plant_info')
    return info if isinstance(info, dict) else {}


def run_data(record: RunRecord) -> RunData:
    """
    Align the ES topics of a run by header stamp: one row per plant step.

    Rows are the plant steps: the stamps of ``y`` and ``plant_state`` (their union, sorted).
    A topic without a sample at a step has NaN there (NaN-filled, not trimmed); samples of
    other topics at stamps that are not plant steps (e.g. the controller's next theta after
    the last plant step) are dropped.  When a topic has several samples with one stamp, the
    last one received counts.  Real-time runs (metadata ``mode: realtime``), where each node
    stamps with its own clock: theta, theta_hat and gradient at a plant step are the newest
    sample stamped at or before it (zero-order hold), so settle_time and final_error are
    defined there too.

    Parameters
    ----------
    record : RunRecord
        Read with ``decode=True``.

    Returns
    -------
    RunData
        The run's per-step arrays, plant description and metadata.

    Raises
    ------
    RecordError
        Not a run of rlses_ros (no ES samples, an ES topic of another type) or a message
        that cannot be decoded.

    """
    signals = {name: _joint_states(record, name)
               for name in ('y', 'theta', 'theta_hat', 'gradient', 'plant_state')}
    if not any(signals.values()):
        raise RecordError(f'{record.path}: no y, theta, theta_hat, gradient or plant_state '
                          'samples: not a record of an rlses_ros run (topics: '
                          f'{sorted(record.messages) or "none"})')
    step_stamps = set(signals['y']) | set(signals['plant_state'])
    if not step_stamps:
        step_stamps = set().union(*(set(s) for s in signals.values()))
    stamps = np.array(sorted(step_stamps), dtype=np.int64)
    vectors = [signals[name] for name in ('theta', 'theta_hat', 'gradient')]
    width = max([len(v[1]) for samples in vectors for v in samples.values()] or [0])
    names: List[str] = []
    for samples in vectors:
        for sample_names, values in samples.values():
            if len(values) == width:
                names = sample_names[:width]
                break
        if names:
            break
    plant_names: List[str] = []
    for sample_names, _ in signals['plant_state'].values():
        plant_names.extend(n for n in sample_names if n not in plant_names)
    plant_columns = {}
    for field in plant_names:
        column = np.full(len(stamps), np.nan)
        for row, stamp in enumerate(stamps):
            sample = signals['plant_state'].get(int(stamp))
            if sample is not None and field in sample[0]:
                index = sample[0].index(field)
                if index < len(sample[1]):
                    column[row] = sample[1][index]
        plant_columns[field] = column
    y_true = plant_columns.pop('y_true', np.full(len(stamps), np.nan))
    hold = record.run_info.get('mode') == 'realtime'
    return RunData(
        t=stamps / 1e9,  # as timebase.ns_to_time, bit for bit
        stamps=stamps,
        y=_vector_column(signals['y'], stamps, 1)[:, 0],
        y_true=y_true,
        theta=_vector_column(signals['theta'], stamps, width, hold),
        theta_hat=_vector_column(signals['theta_hat'], stamps, width, hold),
        gradient=_vector_column(signals['gradient'], stamps, width, hold),
        gradient_estimate=_vector_column(_velocities(record, 'gradient'), stamps, width, hold),
        plant=plant_columns,
        plant_info=_latest_plant_info(record),
        run_info=record.run_info,
        names=names or [f'theta_{i}' for i in range(width)],
    )

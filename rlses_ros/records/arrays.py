"""
The per-step arrays of a recorded run (:class:`~rlses_ros.core.rundata.RunData`).

:func:`run_data` aligns the ES topics of a :class:`~rlses_ros.records.reader.RunRecord` by
header stamp, the rows being the plant's steps, so that a record and an offline run are
compared with the same metrics.  :func:`hold` is the zero-order hold that real-time rows
use (the live arrays of ``rlses run`` use it too), :func:`foreign_y` counts the y messages
that are not plant steps.
"""

import json
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np
from rlses_ros.core.errors import RecordError
from rlses_ros.core.rundata import RunData

from .reader import RunRecord

__all__ = ['run_data', 'hold', 'step_stamps', 'foreign_y']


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


def hold(samples: Dict[int, Any], stamps: Sequence[int]) -> List[Any]:
    """
    Return, for every stamp, the sample stamped at or before it (zero-order hold).

    ``samples``: stamp (ns) -> value.  None before the first sample.  In real time every
    node stamps with its own clock, so a plant step takes the newest theta, theta_hat and
    gradient stamped at or before it: the ones the plant had then.
    """
    own = np.array(sorted(samples), dtype=np.int64)
    index = np.searchsorted(own, np.asarray(stamps, dtype=np.int64), side='right') - 1
    return [samples[int(own[i])] if i >= 0 else None for i in index]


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
                   stamps: np.ndarray, width: int, held: bool = False) -> np.ndarray:
    """
    Return a (K, width) array of positions at the given stamps, NaN where missing.

    ``held`` (real-time runs): a stamp takes the newest sample at or before it
    (:func:`hold`); NaN before the first sample.
    """
    out = np.full((len(stamps), width), np.nan)
    rows = hold(samples, stamps) if held and samples else [
        samples.get(int(stamp)) for stamp in stamps]
    for row, sample in enumerate(rows):
        if sample is not None:
            values = sample[1][:width]
            out[row, :len(values)] = values
    return out


def step_stamps(signals: Dict[str, Dict[int, Any]]) -> np.ndarray:
    """
    Return the stamps of the plant's steps: those of ``plant_state`` (sorted).

    Without ``plant_state`` (no simulated plant: your own system behind ``y``) the steps are
    those of ``y``; with neither, every stamp of the ES topics.
    """
    for name in ('plant_state', 'y'):
        if signals.get(name):
            return np.array(sorted(signals[name]), dtype=np.int64)
    return np.array(sorted(set().union(*(set(s) for s in signals.values()))), dtype=np.int64)


def foreign_y(record: RunRecord, stamps: Sequence[int]) -> int:
    """Return how many recorded ``y`` messages are not at a plant step (another publisher)."""
    topic = record.find_topic('y')
    if topic is None:
        return 0
    steps = {int(s) for s in stamps}
    return sum(int(ns) not in steps for ns in record.log_times.get(topic, ()))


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

    Rows are the plant's steps, the stamps of ``plant_state`` (:func:`step_stamps`; ``y``
    when there is no ``plant_state``).  A topic without a sample at a step has NaN there
    (NaN-filled, not trimmed); samples at stamps that are not plant steps (the controller's
    next theta after the last plant step, a y from another publisher) are no rows; they stay
    in the record (:func:`foreign_y` counts the y among them).  When a topic has several
    samples with one stamp, the last one received counts.  Real-time runs (metadata
    ``mode: realtime``), where each node stamps with its own clock: the time ``t`` counts
    from the first plant step (``stamps`` keep the clock's values), and theta, theta_hat and
    gradient at a plant step are the newest sample stamped at or before it (zero-order
    hold), so settle_time and final_error are defined there too.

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
    stamps = step_stamps(signals)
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
    realtime = record.run_info.get('mode') == 'realtime'
    origin = int(stamps[0]) if realtime and stamps.size else 0
    return RunData(
        t=(stamps - origin) / 1e9,  # as timebase.ns_to_time, bit for bit
        stamps=stamps,
        y=_vector_column(signals['y'], stamps, 1)[:, 0],
        y_true=y_true,
        theta=_vector_column(signals['theta'], stamps, width, realtime),
        theta_hat=_vector_column(signals['theta_hat'], stamps, width, realtime),
        gradient=_vector_column(signals['gradient'], stamps, width, realtime),
        gradient_estimate=_vector_column(_velocities(record, 'gradient'), stamps, width,
                                         realtime),
        plant=plant_columns,
        plant_info=_latest_plant_info(record),
        run_info=record.run_info,
        names=names or [f'theta_{i}' for i in range(width)],
    )

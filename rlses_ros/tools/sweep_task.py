"""
The work of a sweep's task, wherever it runs (a local worker process or a Ray worker).

A task ships what its runs need and nothing else: the scenario text, each run's overrides,
seed and duration (:class:`Job`); it returns each run's metrics or its error
(:class:`Outcome`), never the per-step data.  Offline runs of a task are simulated together
(:func:`rlses_ros.core.batch.simulate_batch`: one loop over the steps of every run that can
share it, with results equal to :func:`~rlses_ros.core.simulator.simulate` of each run);
``nodes`` runs go one by one through the node processes (``rlses run``), each in a ROS
domain of its own (:func:`rlses_ros.tools.domains.claim_domain`).  A run that fails is
reported with its error; the others go on.
"""

from dataclasses import dataclass
import os
import shutil
import tempfile
import time
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np
from rlses_ros.analysis.metrics import compute_metrics
from rlses_ros.core.batch import simulate_batch
from rlses_ros.core.scenario import load_scenario

__all__ = ['Job', 'Task', 'Outcome', 'run_task', 'error_text', 'plain']


@dataclass(frozen=True)
class Job:
    """
    One run: scenario text, overrides, seed, duration; ``key`` comes back with its outcome.

    ``overrides`` are ``NODE.PARAM=VALUE`` strings or (node, param, value) tuples, applied in
    order; ``name`` names its record (``--records``).
    """

    key: Any
    text: str
    overrides: Tuple = ()
    seed: Optional[int] = None
    duration: Optional[float] = None
    name: str = 'run'


@dataclass(frozen=True)
class Task:
    """
    Runs that execute together, and how.

    ``metrics``: the function of a run's :class:`~rlses_ros.core.rundata.RunData` that gives
    its metrics (default :func:`~rlses_ros.analysis.metrics.compute_metrics`); ``nodes``: run
    through the node processes; ``record_dir``: keep each node run's MCAP there.
    """

    jobs: Tuple[Job, ...]
    nodes: bool = False
    record_dir: Optional[str] = None
    metrics: Optional[Callable] = None


@dataclass(frozen=True)
class Outcome:
    """What a run gives back: its metrics or its error, its record and its CPU seconds."""

    key: Any
    metrics: Optional[Dict[str, Any]] = None
    error: Optional[str] = None
    record: Optional[str] = None
    cpu: float = 0.0


def error_text(exc):
    """Return one line naming an exception: ``Type: first line of the message``."""
    text = str(exc).strip().splitlines()
    return f'{type(exc).__name__}: {text[0] if text else ""}'.rstrip(': ')


def plain(metrics):
    """Return metrics with plain Python values (float, int, str, None), for CSV and pickles."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, (bool, np.bool_)):
            value = float(value)
        elif isinstance(value, (np.integer, int)):
            value = int(value)
        elif isinstance(value, (np.floating, float)):
            value = float(value)
        elif value is not None and not isinstance(value, str):
            continue                      # lists and dicts are not one cell
        out[str(key)] = value
    return out


def _scenario(job, parsed=None):
    """Return the job's scenario (``parsed``: text -> Scenario, each text parsed once)."""
    parsed = {} if parsed is None else parsed
    if job.text not in parsed:
        parsed[job.text] = load_scenario(job.text, text=True)
    return parsed[job.text].with_overrides(job.overrides)


def _evaluate(metrics, run):
    with np.errstate(all='ignore'):
        return plain((metrics or compute_metrics)(run))


def _offline(task):
    """Simulate the task's runs together; return their outcomes in the task's order."""
    start = time.process_time()
    built, out, parsed = [], {}, {}
    for job in task.jobs:
        try:
            built.append((job, _scenario(job, parsed)))
        except Exception as exc:   # noqa: BLE001 (a bad run is reported in its row)
            out[job.key] = Outcome(job.key, error=error_text(exc))
    runs = simulate_batch([(sc, job.seed, job.duration) for job, sc in built])
    cpu = (time.process_time() - start) / max(1, len(task.jobs))
    for (job, _), run in zip(built, runs):
        if isinstance(run, Exception):
            out[job.key] = Outcome(job.key, error=error_text(run), cpu=cpu)
            continue
        try:
            out[job.key] = Outcome(job.key, _evaluate(task.metrics, run), cpu=cpu)
        except Exception as exc:   # noqa: BLE001
            out[job.key] = Outcome(job.key, error=error_text(exc), cpu=cpu)
    return [out[job.key] for job in task.jobs]


def _node_run(task, job, index):
    """Run one job through the node processes, in a domain of its own; return its Outcome."""
    from rlses_ros.records.arrays import run_data
    from rlses_ros.records.reader import read_run
    from .domains import claim_domain
    from .run import run_scenario
    start = time.process_time()
    work = tempfile.mkdtemp(prefix='rlses_sweep_')
    try:
        scenario = _scenario(job)
        if task.record_dir:
            os.makedirs(task.record_dir, exist_ok=True)
            record = os.path.join(task.record_dir, f'{job.name}.mcap')
        else:
            record = os.path.join(work, 'run.mcap')
        with claim_domain(start=index) as domain:
            result = run_scenario(scenario, record, seed=job.seed, duration=job.duration,
                                  progress=False, domain_id=domain,
                                  log_dir=os.path.join(work, 'log'))
        if result.info.get('interrupted'):
            raise KeyboardInterrupt
        metrics = _evaluate(task.metrics, run_data(read_run(record)))
        return Outcome(job.key, metrics, record=record if task.record_dir else None,
                       cpu=time.process_time() - start)
    except KeyboardInterrupt:
        raise
    except Exception as exc:   # noqa: BLE001 (a bad run is reported in its row)
        return Outcome(job.key, error=error_text(exc), cpu=time.process_time() - start)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def run_task(task):
    """Run every job of ``task``; return their :class:`Outcome` in the task's order."""
    if not task.nodes:
        return _offline(task)
    return [_node_run(task, job, i + (job.key if isinstance(job.key, int) else 0))
            for i, job in enumerate(task.jobs)]

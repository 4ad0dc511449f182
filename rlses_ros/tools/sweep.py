"""
``rlses sweep``: a scenario over seeds and a grid of parameters, locally or on a Ray cluster.

::

    rlses sweep SCENARIO.yaml --seeds 1-20 [--grid NODE.PARAM=[v1,v2,...]]... [--set ...]
        [--duration S] [--engine local|ray] [--address ADDR] [--workers N] [--nodes]
        [--records] [--rank METRIC] -o DIR

The runs are the cartesian product of the grid with the seeds (:mod:`.sweep_plan`), fixed
by the definition alone; they are cut into tasks (:func:`~.sweep_plan.chunks`) that an
engine runs (:mod:`.engines`: a local process pool or Ray), each task returning its runs'
metrics (:mod:`.sweep_task`).  Results go to ``DIR/results.csv`` as they come, then
``DIR/summary.csv`` and a printed table (:mod:`.sweep_output`); ``DIR/sweep.yaml`` says what
was run.  Running the same command again resumes: runs already in results.csv are skipped
(runs that failed are run again).  Ctrl-C stops the sweep and keeps what finished.
"""

import argparse
import importlib.metadata
import os
import platform
import signal
import sys
import time

from rlses_ros.core.errors import RlsesError, UnknownParameterError
from rlses_ros.core.scenario import check_names, load_scenario, parse_set
import yaml

from .engines import ENGINES, make_engine
from .sweep_output import (format_table, metric_columns, read_rows, summarise, write_rows,
                           write_summary)
from .sweep_plan import chunks, parse_grid, parse_seeds, SweepDefinition, SweepError
from .sweep_task import Job, Outcome, run_task, Task

__all__ = ['sweep_main', 'execute', 'make_tasks', 'warm_up', 'worker_count', 'iter_outcomes',
           'collect', 'Progress', 'SweepResult']

#: seconds between rewrites of results.csv while runs finish
WRITE_INTERVAL = 1.0


class Progress:
    """
    ``runs done/total`` with rate and ETA on stderr.

    On a terminal the line overwrites itself (at most 10 times a second); otherwise (a log
    file) a new line is printed at most every ``interval`` seconds, and at the end.
    """

    def __init__(self, total, done=0, stream=None, interval=10.0, label='sweep'):
        self.total, self.start_done, self.done, self.failed = total, done, done, 0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.interval = interval if not self.tty else 0.1
        self.label = label
        self.t0 = time.monotonic()
        self.last = -1e9
        self.shown = None

    def line(self):
        """Return the progress text."""
        elapsed = time.monotonic() - self.t0
        new = self.done - self.start_done
        rate = new / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = f'{left / rate:.0f} s' if rate > 0 else '?'
        failed = f', {self.failed} failed' if self.failed else ''
        return (f'{self.label}: {self.done}/{self.total} runs{failed}  {rate:.2f} runs/s  '
                f'ETA {eta}')

    def update(self, done=None, failed=None, final=False):
        """Count finished runs; print when due (``final``: always, and end the line)."""
        self.done = self.done if done is None else done
        self.failed = self.failed if failed is None else failed
        now = time.monotonic()
        if not final and now - self.last < self.interval:
            return
        if final and not self.tty and self.shown == (self.done, self.failed):
            return                                       # a log has this line already
        self.last, self.shown = now, (self.done, self.failed)
        end = '\n' if final or not self.tty else ''
        self.stream.write(('\r' if self.tty else '') + self.line() + ('   ' if self.tty else '')
                          + end)
        self.stream.flush()


def make_tasks(jobs, nodes=False, record_dir=None, metrics=None, size=None, total=None,
               index=None, workers=None):
    """
    Cut jobs into :class:`~.sweep_task.Task` s (consecutive jobs; node runs one per task).

    ``index(job)``: the job's index in its definition (default: the ``key``), so the task
    boundaries are those of the definition and ``workers`` (:func:`~.sweep_plan.chunks`).
    """
    index = index or (lambda job: job.key)
    if nodes:
        size = 1
    return [Task(tuple(part), nodes, record_dir, metrics)
            for part in chunks(list(jobs), size, total, index, workers)]


def worker_count(engine):
    """Return the number of tasks ``engine`` runs at once (Ray: the cluster's CPUs), or None."""
    count = getattr(engine, 'workers', None)
    if getattr(engine, 'name', '') == 'ray' and getattr(engine, 'started', False):
        count = int(engine.ray.cluster_resources().get('CPU', 0)) or count
    return count


def warm_up(jobs, metrics=None):
    """
    Return (run_task, a task of the first job's first two steps): an engine's warm-up.

    A worker that runs it has imported and called everything the sweep's tasks call (None
    when there is no job, or its scenario does not build: the tasks will report it).
    """
    from rlses_ros.core.simulator import build_run
    if not jobs:
        return None
    job = jobs[0]
    try:
        scenario = load_scenario(job.text, text=True).with_overrides(job.overrides)
        _, params = build_run(scenario, job.seed, job.duration)
    except Exception:   # noqa: BLE001 (the runs will report what is wrong)
        return None
    short = Job(job.key, job.text, job.overrides, job.seed, 2 * params['plant']['sample_time'])
    return run_task, Task((short,), metrics=metrics)


def iter_outcomes(engine, tasks):
    """Yield the :class:`~.sweep_task.Outcome` of every job as tasks finish (None: a beat)."""
    for item in engine.imap(run_task, tasks):
        if item is None:
            yield None
            continue
        index, result, error = item
        if error is not None:
            for job in tasks[index].jobs:
                yield Outcome(job.key, error=error)
        else:
            yield from result


def collect(engine, jobs, metrics=None, size=None, progress=False):
    """
    Run ``jobs`` on ``engine`` in tasks of ``size``; return their Outcomes in job order.

    The sweep machinery for scripts (the benchmarks): no files; ``progress``: a progress
    line on stderr.  The jobs' keys must be their positions 0..len-1.
    """
    if hasattr(engine, 'start'):
        engine.start(warm_up(jobs, metrics))
    tasks = make_tasks(jobs, metrics=metrics, size=size, workers=worker_count(engine))
    meter = Progress(len(jobs), label='runs') if progress else None
    out = [None] * len(jobs)
    for outcome in iter_outcomes(engine, tasks):
        if outcome is not None:
            out[outcome.key] = outcome
        if meter:
            meter.update(sum(o is not None for o in out) if outcome is None else meter.done + 1)
    if meter:
        meter.update(final=True)
    return out


class SweepResult:
    """What :func:`execute` did: rows of results.csv, summary rows, counts, interruption."""

    def __init__(self, rows, summary, metrics, done, failed, interrupted, table):
        self.rows, self.summary, self.metrics = rows, summary, metrics
        self.done, self.failed, self.interrupted, self.table = done, failed, interrupted, table


def _versions(engine):
    import numpy
    from rlses_ros.records.writer import package_version
    out = {'rlses_ros': package_version(), 'python': platform.python_version(),
           'numpy': numpy.__version__}
    if engine.name == 'ray':
        out['ray'] = importlib.metadata.version('ray')
    return out


def _describe(definition, engine, total):
    sc = definition.scenario
    return {'rlses_sweep': 1, 'identity': definition.identity(),
            'scenario': {'path': sc.path, 'name': sc.name, 'text': sc.text},
            'set': list(definition.sets),
            'grid': {f'{n}.{p}': list(v) for n, p, v in definition.grid},
            'seeds': definition.seeds, 'duration': definition.duration,
            'mode': 'nodes' if definition.nodes else 'offline', 'runs': total,
            'engine': engine.describe(), 'versions': _versions(engine),
            'started': time.strftime('%Y-%m-%d %H:%M:%S')}


def _check_folder(out_dir, definition, identity_columns):
    """Return the rows of a resumable folder; raise SweepError for another sweep's folder."""
    meta = os.path.join(out_dir, 'sweep.yaml')
    results = os.path.join(out_dir, 'results.csv')
    if not os.path.exists(meta):
        if os.path.exists(results):
            raise SweepError(f'-o {out_dir}: holds a results.csv without sweep.yaml: not a '
                             'sweep folder (choose another -o)')
        return []
    try:
        with open(meta, encoding='utf-8') as f:
            old = (yaml.safe_load(f) or {}).get('identity', {})
    except (OSError, yaml.YAMLError) as exc:
        raise SweepError(f'-o {out_dir}: sweep.yaml cannot be read: {exc}') from None
    new = definition.identity()
    for key, value in new.items():
        if old.get(key) != value:
            raise SweepError(f'-o {out_dir}: holds another sweep ({key} differs: '
                             f'{old.get(key)!r} there, {value!r} now): choose another -o')
    columns, rows = read_rows(results)
    if rows and columns[:len(identity_columns)] != identity_columns:
        raise SweepError(f'-o {out_dir}: results.csv has columns {columns[:3]}...: this '
                         f'sweep writes {identity_columns}')
    return rows


def _write_yaml(path, data):
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as f:
        yaml.safe_dump(data, f, sort_keys=False, default_flow_style=None, width=99)
    os.replace(tmp, path)


def execute(definition, engine, out_dir, *, records=False, rank=None, progress=True,
            metrics=None, chunk=None, stream=None):
    """
    Run ``definition`` on ``engine`` into ``out_dir``; return a :class:`SweepResult`.

    Runs already in ``out_dir/results.csv`` without an error are skipped.  Ctrl-C (or
    SIGTERM) stops the engine; what finished is written and ``interrupted`` is set.
    """
    os.makedirs(out_dir, exist_ok=True)
    runs = definition.runs()
    identity = definition.columns
    old = _check_folder(out_dir, definition, identity)
    rows = {}                                            # run key -> row (cells or values)
    for row in old:
        key = tuple(row.get(c, '') for c in identity)
        if not row.get('error'):
            rows[key] = row
    index_of = {run.key(): run for run in runs}
    todo = [run for run in runs if run.key() not in rows]
    sc = definition.scenario
    record_dir = os.path.join(out_dir, 'records') if records else None
    sets = tuple(parse_set(s) for s in definition.sets)
    jobs = [Job(run.index, sc.text, sets + run.overrides, run.seed, definition.duration,
                f'run{run.index:05d}_seed{run.seed}') for run in todo]
    if todo and hasattr(engine, 'start'):                # (local: every worker started and
        engine.start(None if definition.nodes else warm_up(jobs, metrics))   # warm; Ray:
    describe = _describe(definition, engine, len(runs))  # connect, count the CPUs)
    _write_yaml(os.path.join(out_dir, 'sweep.yaml'), describe)
    tasks = make_tasks(jobs, definition.nodes, record_dir, metrics, chunk, len(runs),
                       workers=worker_count(engine))
    results_csv = os.path.join(out_dir, 'results.csv')
    by_index = {run.index: run for run in runs}

    def ordered():
        mine = [rows[run.key()] for run in runs if run.key() in rows]
        extra = [r for k, r in rows.items() if k not in index_of]      # older definitions
        return mine + extra

    meter = Progress(len(runs), len(runs) - len(todo), stream) if progress else None
    failed, interrupted, last_write, unsaved = 0, False, time.monotonic(), False
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        for outcome in iter_outcomes(engine, tasks):
            if outcome is None:                          # nothing finished for a while
                if unsaved:
                    write_rows(results_csv, identity, ordered(), records)
                    last_write, unsaved = time.monotonic(), False
                if meter:
                    meter.update()
                continue
            run = by_index[outcome.key]
            row = dict(zip(identity, run.key()))
            row.update(outcome.metrics or {})
            row['error'] = outcome.error or ''
            if records:
                row['record'] = os.path.relpath(outcome.record, out_dir) if outcome.record \
                    else ''
            failed += bool(outcome.error)
            rows[run.key()] = row
            if meter:
                meter.update(meter.done + 1, failed)
            unsaved = True
            if time.monotonic() - last_write > WRITE_INTERVAL:
                write_rows(results_csv, identity, ordered(), records)
                last_write, unsaved = time.monotonic(), False
    except KeyboardInterrupt:
        interrupted = True
        engine.close(cancel=True)
    finally:
        signal.signal(signal.SIGTERM, old_term)
        engine.close()
        write_rows(results_csv, identity, ordered(), records)
    if meter:
        meter.update(final=True)
    final = ordered()
    metric_names = metric_columns(final, identity)
    if rank is None:
        rank = next((m for m in ('slip_estimate_settle_time', 'settle_time')
                     if m in metric_names), metric_names[0] if metric_names else None)
    elif metric_names and rank not in metric_names:
        raise SweepError(f'--rank {rank!r}: is not a metric of these runs: one of '
                         f'{metric_names}')
    points = definition.points()
    grid = definition.grid_names

    def rows_of(p):
        return [rows[run.key()] for run in runs if run.point == p and run.key() in rows]

    summary = summarise([(p, dict(zip(grid, (str(c) for c in _cells(values)))))
                         for p, values in enumerate(points)], rows_of, metric_names, rank)
    write_summary(os.path.join(out_dir, 'summary.csv'), grid, summary, metric_names)
    done = sum(1 for run in runs if run.key() in rows)
    describe.update({'finished': time.strftime('%Y-%m-%d %H:%M:%S'), 'completed': done,
                     'failed': sum(1 for run in runs if rows.get(run.key(), {}).get('error')),
                     'interrupted': interrupted, 'rank': rank})
    _write_yaml(os.path.join(out_dir, 'sweep.yaml'), describe)
    table = format_table(summary, grid, metric_names, rank)
    return SweepResult(final, summary, metric_names, done, describe['failed'], interrupted,
                       table)


def _cells(values):
    from .sweep_plan import cell
    return [cell(v) for v in values]


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _definition(args):
    scenario = load_scenario(args.scenario)
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    grid = [parse_grid(text) for text in args.grid]
    definition = SweepDefinition(scenario, seeds, grid, list(args.set), args.duration,
                                 args.nodes)
    # the scenario with --set must run; the grid's names must exist (their values are
    # checked run by run: a value out of range fails its runs only)
    from rlses_ros.core.registry import executable
    from rlses_ros.core.simulator import build_run
    base = definition.base()
    kinds, _ = build_run(base, seeds[0] if seeds else None, args.duration)
    roles = {'plant': 'plant', 'estimator': 'estimator', 'controller': 'controller'}
    execs = {n: executable(kinds.get(n, 'es_controller'), r) for n, r in roles.items()}
    if args.nodes:
        execs['recorder'] = executable('mcap_recorder')
    probe = base.with_overrides([(n, p, v[0]) for n, p, v in grid])
    try:
        check_names(probe, execs)
    except UnknownParameterError as exc:
        raise SweepError(f'--grid: {exc}') from None
    if args.rank:
        names = _metric_names(base)
        if names and args.rank not in names:
            raise SweepError(f'--rank {args.rank!r}: is not a metric of these runs: one of '
                             f'{names}')
    return definition


def _metric_names(scenario):
    """Return the metric names of runs of ``scenario`` (from a run of two steps), or []."""
    import numpy as np
    from rlses_ros.analysis.metrics import compute_metrics
    from rlses_ros.core.simulator import build_run, simulate
    try:
        _, params = build_run(scenario)
        with np.errstate(all='ignore'):
            run = simulate(scenario, duration=2 * params['plant']['sample_time'])
        return list(compute_metrics(run))
    except Exception:   # noqa: BLE001 (the runs will report what is wrong)
        return []


def sweep_main(argv=None):
    """``rlses sweep SCENARIO.yaml --seeds 1-20 [--grid ...] -o DIR`` (see the module doc)."""
    ap = argparse.ArgumentParser(
        prog='rlses sweep', description='Run a scenario over seeds and a grid of parameters '
        '(offline or through the nodes), on local processes or a Ray cluster.')
    ap.add_argument('scenario', help='scenario YAML file')
    ap.add_argument('--seeds', help="noise seeds: ranges and lists, e.g. '1-20' or "
                    "'1,3,7-9' (default: the scenario's seed)")
    ap.add_argument('--grid', action='append', default=[], metavar='NODE.PARAM=[v1,...]',
                    help='values of one parameter (a YAML list); repeat for a cartesian '
                    'product, e.g. --grid controller.gain=[5,10]')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='override a parameter in every run (VALUE is YAML), as in rlses run')
    ap.add_argument('--duration', type=float, help='simulated seconds of each run')
    ap.add_argument('--engine', default='local', choices=ENGINES,
                    help='local: a process pool (default); ray: a Ray cluster')
    ap.add_argument('--address', help="Ray cluster address (HOST:PORT, or 'auto': the "
                    'cluster started on this host); without it Ray starts a local one')
    ap.add_argument('--workers', type=int, help='local worker processes (default: the CPU '
                    'count; with --nodes a quarter of it, at least 1)')
    ap.add_argument('--nodes', action='store_true', help='run each through the node '
                    'processes (rlses run, lockstep, its own ROS domain) instead of offline')
    ap.add_argument('--records', action='store_true',
                    help='with --nodes: keep the MCAP record of each run in DIR/records/')
    ap.add_argument('--rank', metavar='METRIC', help='rank grid points by the median of this '
                    'metric (default slip_estimate_settle_time for ABS, else settle_time)')
    ap.add_argument('--chunk', type=int, help='runs per task at most (offline runs of a task '
                    'are simulated as one batch; default 64, fewer so that every worker gets as '
                    'many equal tasks as the others)')
    ap.add_argument('-o', '--output', required=True, metavar='DIR',
                    help='folder for results.csv, summary.csv, sweep.yaml (resumed if it '
                    'holds this sweep)')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    args = ap.parse_args(argv)
    try:
        if args.records and not args.nodes:
            raise SweepError('--records: needs --nodes (offline runs are not recorded; '
                             '`rlses run SCENARIO --seed N --set ...` records any row)')
        if args.chunk is not None and args.chunk < 1:
            raise SweepError(f'--chunk {args.chunk}: must be >= 1')
        definition = _definition(args)
        workers = args.workers
        if workers is None and args.engine == 'local':
            cpus = os.cpu_count() or 1
            workers = max(1, cpus // 4) if args.nodes else cpus
        engine = make_engine(args.engine, workers, args.address)
        result = execute(definition, engine, args.output, records=args.records,
                         rank=args.rank, progress=not args.quiet, chunk=args.chunk)
    except RlsesError as exc:
        print(f'rlses sweep: error: {exc}', file=sys.stderr)
        return 2
    print(result.table)
    print(f'{result.done} of {len(definition.runs())} runs in {args.output}/results.csv'
          + (f', {result.failed} failed (see its error column)' if result.failed else '')
          + f'; summary: {args.output}/summary.csv')
    if result.interrupted:
        print('interrupted: run the same command again to resume', file=sys.stderr)
        return 130
    return 1 if result.failed else 0

#!/usr/bin/env python3
"""
Throughput of the sweep engines against a bare loop, measured side by side in one run.

Usage::

    .venv/bin/python benchmarks/sweep_benchmark.py [--runs 512] [--duration 5]
        [--scenario config/scalar_rls.yaml] [--rounds 3] [--chunk N]
        [--address HOST:PORT | --no-ray] [--json out.json]

The same runs (``--runs`` seeds of the scenario, ``--duration`` s each) go through:

- ``bare loop``: this process calls ``simulate`` + ``compute_metrics`` run after run (what a
  script without the sweep machinery does);
- ``tasks here``: this process runs the sweep's tasks itself (``run_task``: the runs of a
  task simulated as one batch), no engine: the compute every engine has to do;
- ``local 1`` / ``local 2``: the local engine with 1 and 2 worker processes;
- ``ray``: the Ray engine on a private 2-CPU cluster on loopback (or ``--address``).

Each engine is started (every local worker started and warmed up, :meth:`LocalEngine.start`)
and runs two warm-up tasks before it is timed, so the numbers are steady-state throughput;
the start-up is printed apart.  The tasks are the sweep's own (``--chunk`` 0, the default:
:func:`~rlses_ros.tools.sweep_plan.chunk_size` of the runs and the engine's workers;
``tasks here`` runs those of 1 worker).  ``cores busy`` is the CPU time
of the runs (measured in the workers) over the wall time: the cores the engine kept busy
(2 workers on a machine that gives them two cores: about 2); ``CPU ms/run`` that CPU time
per run (equal for 1 and 2 workers when the tasks are: then 2 workers are twice as fast
wherever the machine gives the sweep two cores).  On Linux with autogrouping
(``/proc/sys/kernel/sched_autogroup_enabled``) the kernel shares the CPU between sessions,
not processes: every worker of a sweep is in its session, so where other sessions keep the
cores busy a second worker gets no more CPU than the first had (cores busy shows it).  A
control measures what the machine gives right now: six tasks that only spin for 0.3 s of
CPU on 1 and on 2 workers (on a quiet 2-core machine 2.0x; on a shared one less, and the
sweep cannot beat it).
The modes are interleaved ``--rounds`` times and the medians are compared, so that the
load of a shared machine falls on all of them alike.  Printed: runs/s of each, the
speed-up of 2 workers over 1, and the engine overhead per run, (local 1 - tasks here) /
runs, against the compute of one run in the bare loop.
"""

import argparse
import json
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402,I100
from rlses_ros.analysis.metrics import compute_metrics  # noqa: E402
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from rlses_ros.tools.engines import LocalEngine, RayEngine  # noqa: E402
from rlses_ros.tools.sweep import iter_outcomes, make_tasks, warm_up  # noqa: E402
from rlses_ros.tools.sweep_task import Job, run_task  # noqa: E402
from tables import text_table  # noqa: E402,I100


def jobs_of(text, runs, duration):
    """Return the benchmark's jobs: seeds 1..runs of the scenario text."""
    return [Job(i, text, (), i + 1, duration) for i in range(runs)]


def bare(text, runs, duration):
    """Run the jobs one by one in this process with simulate(); return the metrics."""
    scenario = load_scenario(text, text=True)
    out = []
    for i in range(runs):
        with np.errstate(all='ignore'):
            out.append(compute_metrics(simulate(scenario, i + 1, duration)))
    return out


def here(tasks):
    """Run the tasks in this process (no engine); return the outcomes."""
    return [o for task in tasks for o in run_task(task)]


def through(engine, tasks):
    """Run the tasks on an engine; return the outcomes (errors raise)."""
    out = []
    for outcome in iter_outcomes(engine, tasks):
        if outcome is None:
            continue
        if outcome.error:
            raise RuntimeError(outcome.error)
        out.append(outcome)
    return out


def burn(seconds):
    """Spin for ``seconds`` of this process's CPU time (the control of machine capacity)."""
    t0 = time.process_time()
    while time.process_time() - t0 < seconds:
        pass
    return seconds


def capacity(engines, tasks=6, seconds=0.3):
    """Return the wall time of ``tasks`` CPU burns on each local engine (the machine now)."""
    return {name: timed(lambda e: [x for x in e.imap(burn, [seconds] * tasks) if x], engine)[0]
            for name, engine in engines.items() if name.startswith('local')}


def timed(func, *args):
    """Return (wall seconds, result) of func(*args)."""
    t0 = time.perf_counter()
    result = func(*args)
    return time.perf_counter() - t0, result


def main(argv=None):
    """Run the benchmark (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--scenario', default=os.path.join(ROOT, 'config', 'scalar_rls.yaml'))
    ap.add_argument('--runs', type=int, default=512,
                    help='runs per measurement (default 512: about 2 s of batched work a worker)')
    ap.add_argument('--duration', type=float, default=5.0, help='s per run (default 5)')
    ap.add_argument('--rounds', type=int, default=3, help='interleaved rounds (default 3)')
    ap.add_argument('--chunk', type=int, default=0,
                    help="runs per task (default 0: the sweep's choice for the workers)")
    ap.add_argument('--address', default=None, help='Ray cluster (default: a private one)')
    ap.add_argument('--no-ray', action='store_true', help='leave the Ray engine out')
    ap.add_argument('--json', default='', help='write the numbers to this JSON file')
    args = ap.parse_args(argv)
    with open(args.scenario, encoding='utf-8') as f:
        text = f.read()
    jobs = jobs_of(text, args.runs, args.duration)
    tasks = {w: make_tasks(jobs, size=args.chunk or None, workers=w) for w in (1, 2)}
    warm = make_tasks(jobs_of(text, 2, args.duration), size=1)
    engines, startup = {}, {}
    for name, make in (('local 1', lambda: LocalEngine(1)), ('local 2', lambda: LocalEngine(2)),
                       ('ray', lambda: RayEngine(args.address, 2))):
        if name == 'ray' and args.no_ray:
            continue
        engine = make()
        t0 = time.perf_counter()
        engine.start(warm_up(jobs))                             # spawn, import, warm up
        through(engine, warm)
        startup[name] = time.perf_counter() - t0
        engines[name] = engine
    walls = {name: [] for name in ['bare loop', 'tasks here'] + list(engines)}
    busy = {name: [] for name in walls}                 # CPU seconds of the runs / wall
    burns = {'local 1': [], 'local 2': []}
    reference = None
    try:
        for _ in range(args.rounds):
            for name, wall in capacity(engines).items():
                burns[name].append(wall)
            c0 = time.process_time()
            walls['bare loop'].append(timed(bare, text, args.runs, args.duration)[0])
            busy['bare loop'].append((time.process_time() - c0) / walls['bare loop'][-1])
            wall, outcomes = timed(here, tasks[1])
            walls['tasks here'].append(wall)
            busy['tasks here'].append(sum(o.cpu for o in outcomes) / wall)
            reference = {o.key: o.metrics for o in outcomes}
            for name, engine in engines.items():
                wall, outcomes = timed(through, engine, tasks[1 if name == 'local 1' else 2])
                walls[name].append(wall)
                busy[name].append(sum(o.cpu for o in outcomes) / wall)
                assert {o.key: o.metrics for o in outcomes} == reference, name
    finally:
        for engine in engines.values():
            engine.close()
    median = {name: statistics.median(w) for name, w in walls.items()}
    rate = {name: args.runs / w for name, w in median.items()}

    def cpu_of(name):                                   # CPU seconds of each round's runs
        return [b * w for b, w in zip(busy[name], walls[name])]

    header = ['mode', 'runs/s (median)', 'vs bare loop', 'walls s', 'cores busy',
              'CPU ms/run', 'start-up s']
    rows = [[name, f'{rate[name]:.1f}', f'{rate[name] / rate["bare loop"]:.2f}x',
             ' '.join(f'{w:.2f}' for w in walls[name]),
             f'{statistics.median(busy[name]):.2f}',
             f'{1000 * statistics.median(cpu_of(name)) / args.runs:.1f}',
             f'{startup[name]:.1f}' if name in startup else '-'] for name in walls]
    per_run = median['bare loop'] / args.runs
    overhead = (median['local 1'] - median['tasks here']) / args.runs
    batched = median['tasks here'] / args.runs
    print(f'{args.runs} runs of {os.path.relpath(args.scenario, ROOT)}, {args.duration:g} s each, '
          f'tasks of {len(tasks[1][0].jobs)} runs (1 worker) / {len(tasks[2][0].jobs)} (2), '
          f'{args.rounds} interleaved rounds, '
          f'{os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f}')
    print(text_table(header, rows))
    ceiling = statistics.median(burns['local 1']) / statistics.median(burns['local 2'])
    print(f'2 workers / 1 worker: {rate["local 2"] / rate["local 1"]:.2f}x (target >= 1.8x); '
          f'the machine now: 2 / 1 processes that only spin give {ceiling:.2f}x')
    if 'ray' in rate:
        print(f'ray (2 CPUs) / 1 local worker: {rate["ray"] / rate["local 1"]:.2f}x')
    print(f'engine overhead per run (local 1 - tasks here): {1000 * overhead:.2f} ms = '
          f'{100 * overhead / per_run:.1f} % of one run in the bare loop ({1000 * per_run:.1f} '
          f'ms; target <= 10 %), {100 * overhead / batched:.1f} % of a batched run '
          f'({1000 * batched:.2f} ms)')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump({'runs': args.runs, 'duration': args.duration, 'walls': walls,
                       'startup': startup, 'runs_per_s': rate, 'spin_walls': burns,
                       'cores_busy': busy,
                       'overhead_per_run_s': overhead, 'bare_run_s': per_run}, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())

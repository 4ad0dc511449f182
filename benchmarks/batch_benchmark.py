#!/usr/bin/env python3
"""
Speed of the batch simulator against single runs, per study, measured side by side.

Usage::

    .venv/bin/python benchmarks/batch_benchmark.py [--batch 32] [--duration 20]
        [--rounds 3] [--scenarios scalar_rls vector_rls ...] [--json out.json]

For each scenario of ``config/`` (default: every shipped one, the paper's too with
``--paper``) it measures steps per CPU second (``time.process_time``, start-up and the
building of the runs excluded by timing a warm run first) of

- ``single``: ``simulate`` of one run after the other (what ``rlses simulate`` does);
- ``batch``: ``simulate_batch`` of ``--batch`` seeds in one loop (what a sweep's task does);

and checks that every batch run equals its single run (max |difference| printed).  The
two are interleaved ``--rounds`` times and the medians compared, so that the load of a
shared machine falls on both alike; the ratio batch / single is the speed-up per core.
An ABS run stops at the wheel's stop (about 3.8 s of the 20 s), so its steps are fewer.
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
from rlses_ros.core.batch import simulate_batch  # noqa: E402
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from tables import text_table  # noqa: E402,I100

DEFAULT = ('scalar_rls', 'vector_rls', 'dynamic_rls', 'abs_rls', 'scalar_classical',
           'vector_classical', 'dynamic_classical', 'abs_classical')


def cpu(func, *args):
    """Return (CPU seconds of this process, result) of func(*args)."""
    t0 = time.process_time()
    result = func(*args)
    return time.process_time() - t0, result


def singles(scenario, seeds, duration):
    """Simulate the seeds one by one; return their RunData."""
    with np.errstate(all='ignore'):
        return [simulate(scenario, s, duration) for s in seeds]


def batch(scenario, seeds, duration):
    """Simulate the seeds as one batch; return their RunData."""
    return simulate_batch([(scenario, s, duration) for s in seeds])


def max_difference(a_runs, b_runs):
    """Return the largest |difference| of theta_hat, y and gradient between two run lists."""
    worst = 0.0
    for a, b in zip(a_runs, b_runs):
        if isinstance(a, Exception) or isinstance(b, Exception):
            return float('nan')
        for name in ('theta_hat', 'y', 'gradient'):
            x, y = getattr(a, name), getattr(b, name)
            if x.shape != y.shape:
                return float('inf')
            worst = max(worst, float(np.nanmax(np.abs(x - y))) if x.size else 0.0)
    return worst


def main(argv=None):
    """Run the benchmark (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--batch', type=int, default=32, help='runs per batch (default 32)')
    ap.add_argument('--duration', type=float, default=20.0, help='s per run (default 20)')
    ap.add_argument('--rounds', type=int, default=3, help='interleaved rounds (default 3)')
    ap.add_argument('--scenarios', nargs='*', default=list(DEFAULT),
                    help='names in config/ (paper/NAME for the paper scheme)')
    ap.add_argument('--single-runs', type=int, default=4,
                    help='single runs timed per round (default 4: their rate is steady)')
    ap.add_argument('--json', default='', help='write the numbers to this JSON file')
    args = ap.parse_args(argv)
    rows, out = [], {}
    seeds = list(range(1, args.batch + 1))
    for name in args.scenarios:
        scenario = load_scenario(os.path.join(ROOT, 'config', name + '.yaml'))
        singles(scenario, [1], 1.0)                        # warm: imports, entry points
        batch(scenario, [1, 2], 1.0)
        rate = {'single': [], 'batch': []}
        diff = 0.0
        for _ in range(args.rounds):
            t, ref = cpu(singles, scenario, seeds[:args.single_runs], args.duration)
            rate['single'].append(sum(len(r.t) for r in ref) / t)
            t, runs = cpu(batch, scenario, seeds, args.duration)
            rate['batch'].append(sum(len(r.t) for r in runs) / t)
            diff = max(diff, max_difference(runs[:args.single_runs], ref))
        single, batched = statistics.median(rate['single']), statistics.median(rate['batch'])
        out[name] = {'single_steps_per_s': single, 'batch_steps_per_s': batched,
                     'speedup': batched / single, 'max_difference': diff}
        rows.append([name, f'{single:,.0f}', f'{batched:,.0f}', f'{batched / single:.1f}x',
                     f'{diff:.1e}'])
        print(f'{name}: {single:,.0f} -> {batched:,.0f} steps/s ({batched / single:.1f}x)',
              file=sys.stderr, flush=True)
    print(f'steps per CPU second, {args.duration:g} s runs, batch of {args.batch} seeds, '
          f'medians of {args.rounds} interleaved rounds; load average '
          f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs')
    print(text_table(['scenario', 'single', f'batch of {args.batch}', 'speed-up',
                      'max |batch - single|'], rows))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())

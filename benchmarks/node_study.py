#!/usr/bin/env python3
"""
The issue-5 targets measured through the node processes (lockstep over real DDS).

Usage::

    .venv/bin/python benchmarks/node_study.py [--seeds 20] [--studies scalar vector ...]
        [--schemes rls classical] [--out runs/node_study] [--json out.json]

For every study and scheme it runs ``config/<study>_<scheme>.yaml`` once per seed with
``rlses run`` semantics (every node its own process, recorded to MCAP), computes the metrics
from the record with ``rlses_ros.metrics`` and checks that the recorded theta_hat equals the
offline simulator's for the same seed (the determinism guarantee).  Prints median and worst
per study and scheme.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import compute_metrics  # noqa: E402,I100
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from rlses_ros.records.arrays import run_data  # noqa: E402
from rlses_ros.records.reader import read_run  # noqa: E402
from rlses_ros.tools.run import run_scenario  # noqa: E402

KEYS = ('settle_time', 'final_error', 'y_loss', 'distance_ratio', 'slip_settle_time',
        'slip_estimate_settle_time')


def _num(v):
    return np.inf if v is None else float(v)


def main(argv=None):
    """Run the study; print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--first-seed', type=int, default=1)
    ap.add_argument('--studies', nargs='*', default=['scalar', 'vector', 'dynamic', 'abs'])
    ap.add_argument('--schemes', nargs='*', default=['rls', 'classical'])
    ap.add_argument('--out', default=os.path.join('runs', 'node_study'))
    ap.add_argument('--json', default=None)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    table = {}
    t0 = time.monotonic()
    for study in args.studies:
        for scheme in args.schemes:
            path = os.path.join(ROOT, 'config', f'{study}_{scheme}.yaml')
            scenario = load_scenario(path)
            rows, max_diff = [], 0.0
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                out = os.path.join(args.out, f'{study}_{scheme}_{seed}.mcap')
                run_scenario(scenario, out, seed=seed, progress=False)
                arrays = run_data(read_run(out))
                rows.append(compute_metrics(arrays))
                offline = simulate(scenario, seed=seed)
                k = min(len(offline.t), len(arrays.t))
                max_diff = max(max_diff, float(np.max(np.abs(
                    offline.theta_hat[:k] - arrays.theta_hat[:k]))))
            stats = {}
            for key in KEYS:
                vals = [_num(r.get(key)) for r in rows if key in r]
                if vals:
                    stats[key] = {'median': float(np.median(vals)), 'worst': float(np.max(vals))}
            stats['max_abs_diff_to_offline'] = max_diff
            table[f'{study}/{scheme}'] = stats
            print(f'{study:8} {scheme:10} ' + '  '.join(
                f"{k}={v['median']:.4g}/{v['worst']:.4g}" for k, v in stats.items()
                if isinstance(v, dict)) + f'  |ros-offline|max={max_diff:.1e}', flush=True)
    print(f'({args.seeds} seeds per row, median/worst; {time.monotonic() - t0:.0f} s)')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(table, f, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())

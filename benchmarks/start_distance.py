#!/usr/bin/env python3
"""
Other starts on the study maps: how far the studies' settle times carry (issue 11).

Usage::

    .venv/bin/python benchmarks/start_distance.py [--seeds 10] [--studies scalar vector]
        [--scales -1.5 -1 -0.5 0.5 1 1.5 2] [--schemes rls classical newton]
        [--duration 30] [--processes 2] [--rls-set NODE.PARAM=VALUE ...] [--json FILE]

The scalar and vector studies (config/<study>_<scheme>.yaml, each scheme's shipped tuning)
on their own paper maps, started elsewhere: theta0 = theta* + s (theta0_study - theta*), so
s = 1 is the study's start, s = 0.5 half its distance, s = -1 as far on the other side of
theta*.  Every run lasts ``--duration`` s (the same for every scheme).  Prints the settle
time (+-2 % of theta*, the studies' criterion; ``never`` if not within the run) median /
worst over seeds 1..N per start and scheme, and the ratio of the classical median to the
RLS median (``inf`` where classical never settles and RLS does).  The maps and the noise
are the studies'; only the start changes, so these are plants of the studies' kind that
no scheme was tuned for (the classical scenarios were tuned at s = 1).
"""

import argparse
import json
import multiprocessing
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import optimum_track, settle_time  # noqa: E402
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from tables import text_table  # noqa: E402,I100

SCALES = (-1.5, -1.0, -0.5, 0.5, 1.0, 1.5, 2.0)


def scenario(study, scheme):
    """Return the path of a study's scenario for a scheme."""
    return os.path.join(ROOT, 'config', f'{study}_{scheme}.yaml')


def study_start(study):
    """Return (theta0 of the study, theta* of its map) as arrays."""
    path = scenario(study, 'rls')
    theta0 = np.asarray(load_scenario(path).params('/**')['theta0'], dtype=float)
    r = simulate(path, seed=1, duration=0.02)
    return theta0, np.asarray(r.plant_info['theta_star'], dtype=float)


def _run(job):
    study, scheme, theta0, seed, duration, extra = job
    overrides = [f'/**.theta0={[float(v) for v in theta0]}', f'plant.duration={duration}']
    overrides += list(extra) if scheme == 'rls' else []
    with np.errstate(all='ignore'):
        r = simulate(scenario(study, scheme), seed=seed, overrides=overrides)
    st = None
    if np.all(np.isfinite(r.theta_hat)):
        st = settle_time(r.t, r.theta_hat, optimum_track(r))
    return float('inf') if st is None else float(st)


def fmt(v):
    """Return a time, or 'never'."""
    return 'never' if not np.isfinite(v) else f'{v:.2f}'


def main():
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--studies', nargs='+', default=['scalar', 'vector'],
                    choices=['scalar', 'vector'])
    ap.add_argument('--scales', type=float, nargs='+', default=list(SCALES))
    ap.add_argument('--schemes', nargs='+', default=['rls', 'classical', 'newton'],
                    choices=['rls', 'classical', 'newton'])
    ap.add_argument('--duration', type=float, default=30.0)
    ap.add_argument('--processes', type=int, default=2)
    ap.add_argument('--rls-set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='override of the rls scheme only')
    ap.add_argument('--json', help='write the per-seed settle times to this file')
    args = ap.parse_args()
    jobs, keys = [], []
    starts = {}
    for study in args.studies:
        theta0, star = study_start(study)
        for s in args.scales:
            start = np.round(star + s * (theta0 - star), 6)
            starts[(study, s)] = (start, star)
            for scheme in args.schemes:
                for seed in range(1, args.seeds + 1):
                    jobs.append((study, scheme, start, seed, args.duration, args.rls_set))
                    keys.append((study, s, scheme))
    with multiprocessing.Pool(max(1, args.processes)) as pool:
        out = pool.map(_run, jobs, chunksize=1)
    times = {}
    for k, v in zip(keys, out):
        times.setdefault(k, []).append(v)
    rows = []
    for study in args.studies:
        for s in args.scales:
            start, star = starts[(study, s)]
            row = [study, f'{s:g}', str([round(float(v), 4) for v in start])]
            med = {}
            for scheme in args.schemes:
                v = np.array(times[(study, s, scheme)])
                med[scheme] = float(np.median(v))
                row.append(f'{fmt(med[scheme])} / {fmt(np.max(v))}')
            if 'rls' in med and 'classical' in med:
                r, c = med['rls'], med['classical']
                row.append('-' if not np.isfinite(r) else
                           ('inf' if not np.isfinite(c) else f'{c / r:.1f}'))
            rows.append(row)
    head = ['study', 's', 'theta0'] + [f'{s} settle (s)' for s in args.schemes]
    head += ['classical / rls'] if {'rls', 'classical'} <= set(args.schemes) else []
    print(f'settle time (+-2 % of theta*) median / worst, seeds 1..{args.seeds}, '
          f'{args.duration:g} s runs; theta0 = theta* + s (theta0_study - theta*)')
    print(text_table(head, rows))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({f'{k[0]} {k[1]:g} {k[2]}': v for k, v in times.items()}, f, indent=1)


if __name__ == '__main__':
    main()

#!/usr/bin/env python3
"""Monte-Carlo study of RLS-ES against classical ES (issue 5: the key numbers).

Usage::

    .venv/bin/python benchmarks/monte_carlo.py [--seeds 20] [--json out.json]
    .venv/bin/python benchmarks/monte_carlo.py --tune-classical     # the classical grid

For every study (scalar, vector, dynamic, ABS) four schemes run on the same noise seeds:
``paper-rls`` (config/paper/<study>_rls.yaml, the literal paper reading), ``rls``
(config/<study>_rls.yaml, the default design), ``paper-classical`` and ``classical``
(config/<study>_classical.yaml, tuned by ``--tune-classical``).  Metrics (own helpers,
independent of rlses_ros.metrics):

- settle: first time after which every component of theta_hat stays within +-2 % of
  theta* (relative, per component) until the end of the run (inf: never);
- final_error: max_i |theta_hat_i - theta*_i| / |theta*_i| at the end;
- y_loss: mean (y* - y_true) / |y*| over the last 25 % of the run;
- ABS: distance_ratio = stop distance / ((v0^2 - v_stop^2) / (2 g mu_max)) and slip_settle,
  the first time after which the slip stays within +-5 % of lambda* until the stop.

A generalisation check runs the default RLS design (config/scalar_rls.yaml estimator and
controller, unchanged) on quadratic maps of dimension 1..5 and curvature 0.1..100.
"""

import argparse
import itertools
import json
from multiprocessing import Pool
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.scenario import load_scenario  # noqa: E402,I100
from rlses_ros.simulator import simulate  # noqa: E402

STUDIES = ('scalar', 'vector', 'dynamic', 'abs')
SCHEMES = ('paper-rls', 'rls', 'paper-classical', 'classical')

#: classical tuning grid (same seeds as the study; see --tune-classical)
CLASSICAL_GRID = {
    'gain_scale': [0.25, 0.5, 1.0, 2.0, 4.0],
    'dither_amplitude': [0.01, 0.02, 0.04],
    'dither_frequency': [3.0, 7.0],
    'highpass_frequency': [0.6, 2.0],
    'lowpass_frequency': [0.8, 2.0],
}
#: classical gain of the tuning grid at gain_scale 1 (k of the scheme with M = 2/a)
CLASSICAL_BASE_GAIN = {'scalar': 0.002, 'vector': 0.002, 'dynamic': 0.002, 'abs': 0.02}

QUAD_U_STAR = [0.3, -0.2, 0.5, 0.25, -0.4]
QUAD_CURVATURES = [0.1, 1.0, 10.0, 100.0, 1000.0]


def scheme_path(study, scheme):
    """Scenario file of ``scheme`` in ``study``."""
    kind = 'rls' if scheme.endswith('rls') else 'classical'
    sub = 'paper' if scheme.startswith('paper') else ''
    return os.path.join(ROOT, 'config', sub, f'{study}_{kind}.yaml')


# -- metrics -------------------------------------------------------------------------------
def settle_time(t, x, target, tol):
    """First time after which |x - target| <= tol (per column) holds until the end."""
    x = np.atleast_2d(np.asarray(x, dtype=float).T).T
    bad = np.any(~(np.abs(x - target) <= tol), axis=1)
    if bad[-1]:
        return float('inf')
    idx = np.nonzero(bad)[0]
    return 0.0 if idx.size == 0 else float(t[idx[-1] + 1])


def evaluate(r):
    """Metrics of one TimeResponse."""
    ts = r.theta_star
    out = {
        'settle': settle_time(r.t, r.theta_hat, ts, 0.02 * np.abs(ts)),
        'final_error': float(np.max(np.abs(r.theta_hat[-1] - ts) / np.abs(ts))),
    }
    n = len(r.t)
    tail = slice(int(0.75 * n), None)
    ys = r.y_star
    if 'slip' in r.plant:
        info = r.info
        out['distance_ratio'] = float(r.plant['distance'][-1] / info['ideal_distance'])
        out['slip_settle'] = settle_time(r.t, r.plant['slip'][:, None], ts,
                                         0.05 * np.abs(ts))
        out['stopped'] = bool(r.plant['done'][-1] > 0 or r.plant['v'][-1] <= info['v_stop']
                              + 0.5)
        out['y_loss'] = float(np.mean(ys - r.y_true) / abs(ys))      # whole stop
    elif ys:
        out['y_loss'] = float(np.mean(ys - r.y_true[tail]) / abs(ys))
    else:
        out['y_loss'] = float('nan')
    return out


def _run(job):
    path, seed, overrides = job
    with np.errstate(all='ignore'):
        r = simulate(path, seed=seed, overrides=list(overrides))
    m = evaluate(r)
    if not np.all(np.isfinite(r.theta_hat)):
        m['settle'] = float('inf')
    return m


def summarise(results):
    """Median and worst of every metric over seeds."""
    out = {}
    for key in results[0]:
        v = np.array([r[key] for r in results], dtype=float)
        if key in ('settle', 'slip_settle', 'final_error', 'distance_ratio', 'y_loss'):
            worst = np.nanmax(v) if np.any(np.isfinite(v)) or np.all(np.isinf(v)) else np.nan
        else:
            worst = np.nanmin(v)
        out[key] = {'median': float(np.nanmedian(v)), 'worst': float(worst)}
    return out


def run_jobs(pool, jobs):
    """Map :func:`_run` over jobs."""
    return pool.map(_run, jobs, chunksize=1)


# -- studies -------------------------------------------------------------------------------
def study_table(pool, seeds):
    """Run every scheme of every study; return {study: {scheme: summary}}."""
    jobs, keys = [], []
    for study in STUDIES:
        for scheme in SCHEMES:
            for s in seeds:
                jobs.append((scheme_path(study, scheme), s, ()))
                keys.append((study, scheme))
    res = run_jobs(pool, jobs)
    table = {}
    for study in STUDIES:
        table[study] = {}
        for scheme in SCHEMES:
            rs = [m for k, m in zip(keys, res) if k == (study, scheme)]
            table[study][scheme] = summarise(rs)
    return table


def generalisation(pool, seeds):
    """Run the default RLS design on quadratic maps: dims 1..5, curvature 0.1..1000."""
    base = scheme_path('scalar', 'rls')
    jobs, keys = [], []
    for n in range(1, 6):
        for c in QUAD_CURVATURES:
            us = QUAD_U_STAR[:n]
            ov = ('plant.map=quadratic', f'plant.u_star={us}', f'plant.curvature={[c] * n}',
                  'plant.y_star=1.0', f'/**.theta0={[0.0] * n}',
                  f'/**.dither_amplitude={[0.02] * n}', '/**.dither_frequency=[]',
                  'plant.duration=30.0')
            for s in seeds:
                jobs.append((base, s, ov))
                keys.append((n, c))
    res = run_jobs(pool, jobs)
    out = {}
    for key in sorted(set(keys)):
        rs = [m for k, m in zip(keys, res) if k == key]
        out[f'n={key[0]} c={key[1]:g}'] = summarise(rs)
    return out


def tune_classical(pool, seeds):
    """Grid search of classical ES (M = 2/a) per study; print and return the best."""
    best = {}
    for study in STUDIES:
        base = scheme_path(study, 'paper-classical')
        sc = load_scenario(base)
        n = len(sc.params('controller').get('theta0', [0.0]))
        combos = list(itertools.product(*CLASSICAL_GRID.values()))
        jobs, keys = [], []
        for combo in combos:
            g, a, w, wh, wl = combo
            freqs = [w * (1.0 + 0.37 * i) for i in range(n)]
            ov = (f'controller.gain={[CLASSICAL_BASE_GAIN[study] * g] * n}',
                  f'/**.dither_amplitude={[a] * n}', f'/**.dither_frequency={freqs}',
                  'estimator.demod_amplitude=[]', 'estimator.demod_frequency=[]',
                  f'estimator.highpass_frequency={wh}', f'estimator.lowpass_frequency={wl}')
            for s in seeds:
                jobs.append((base, s, ov))
                keys.append(combo)
        res = run_jobs(pool, jobs)
        scored = []
        for combo in combos:
            rs = [m for k, m in zip(keys, res) if k == combo]
            crit = 'slip_settle' if study == 'abs' else 'settle'
            med = float(np.median([m[crit] for m in rs]))
            fe = float(np.median([m['final_error'] for m in rs]))
            scored.append((med, fe, combo))
        scored.sort(key=lambda x: (x[0], x[1]))
        best[study] = scored[0]
        print(f'{study:8s} best classical: settle median {scored[0][0]:.2f} s, final_error '
              f'{scored[0][1]:.3f}, (gain_scale, a, w, wh, wl) = {scored[0][2]}')
    return best


def fmt(s, key):
    """'median/worst' text of a metric summary."""
    if key not in s:
        return '-'
    return f"{s[key]['median']:.3g}/{s[key]['worst']:.3g}"


def main(argv=None):
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--json', default='')
    ap.add_argument('--tune-classical', action='store_true')
    ap.add_argument('--no-generalisation', action='store_true')
    args = ap.parse_args(argv)
    seeds = list(range(1, args.seeds + 1))
    t0 = time.time()
    with Pool(2) as pool:
        if args.tune_classical:
            tune_classical(pool, seeds)
            return 0
        table = study_table(pool, seeds)
        gen = {} if args.no_generalisation else generalisation(pool, seeds[:10])
    print(f'Monte Carlo over {len(seeds)} seeds (median/worst), {time.time() - t0:.1f} s')
    head = f"{'study':8s} {'scheme':16s} {'settle s':>14s} {'final_error':>16s} " \
           f"{'y_loss':>16s} {'distance_ratio':>15s} {'slip_settle s':>14s}"
    print(head)
    for study, rows in table.items():
        for scheme, s in rows.items():
            print(f'{study:8s} {scheme:16s} {fmt(s, "settle"):>14s} '
                  f'{fmt(s, "final_error"):>16s} {fmt(s, "y_loss"):>16s} '
                  f'{fmt(s, "distance_ratio"):>15s} {fmt(s, "slip_settle"):>14s}')
    if gen:
        print('\nGeneralisation: default RLS design on y = 1 - sum c (u - u*)^2 / 2, '
              f'u* = {QUAD_U_STAR}[:n], theta0 = 0, sigma 0.05, 30 s, 10 seeds')
        for key, s in gen.items():
            print(f'  {key:14s} settle {fmt(s, "settle"):>14s}  final_error '
                  f'{fmt(s, "final_error"):>14s}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump({'seeds': seeds, 'studies': table, 'generalisation': gen}, f, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

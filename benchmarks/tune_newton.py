#!/usr/bin/env python3
"""
Grid search of the Newton-based ES baseline (config/<study>_newton.yaml).

As fair as the classical tuning of benchmarks/monte_carlo.py.

Usage::

    .venv/bin/python benchmarks/tune_newton.py [--seeds 6] [--studies scalar ...]

Per study the dither frequencies and the high-pass are those of the tuned classical
scenario (config/<study>_classical.yaml: the same perturbation, the same washout); the grid
searches the dither amplitude and what the Newton scheme adds: the gain k (the averaged rate of
theta_hat' = -k (theta_hat - theta*)), the low-pass of the gradient estimate (0: none, the
static-map scheme of Ghaffari, Krstic & Nesic 2012), the Riccati frequency omega_r and the
initial inverse Hessian Gamma(0) (a designer's guess of the curvature: -1/|h''| at the
paper's optimum, and ten times larger and smaller).  Criterion: the median settle time
(ABS: the slip estimate's), ties broken by the median final error; seeds 1..--seeds.
"""

import argparse
import itertools
from multiprocessing import Pool
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from monte_carlo import run_jobs  # noqa: E402,I100
from rlses_ros.core.scenario import load_scenario  # noqa: E402

STUDIES = ('scalar', 'vector', 'dynamic', 'abs')
#: -1/|h''| at the optimum of the study's map (the designer's curvature guess)
GAMMA_GUESS = {'scalar': -1.0 / 120.0, 'vector': -1.0 / 110.0, 'dynamic': -1.0 / 120.0,
               'abs': -1.0 / 46.6}
#: the first grid (81 points): gain {1, 3, 10}, lowpass {0, 2, 6}, riccati {0.5, 2, 8},
#: gamma_scale {0.1, 1, 10}; its winners (gain 1 or 10, lowpass 2 or 6, riccati 2) are
#: refined here, with the dither amplitude (the classical's a, and 2 a: the Hessian estimate
#: N y_hp scales as 1/a^2, so the Newton scheme may want a larger dither than the classical)
GRID = {
    'gain': [0.5, 1.0, 2.0, 4.0, 10.0],
    'lowpass_frequency': [2.0, 6.0],
    'riccati_frequency': [1.0, 2.0, 4.0],
    'gamma_scale': [1.0, 10.0],
    'amplitude_scale': [1.0, 2.0],
}


def tune(pool, study, seeds):
    """Return the scored grid of one study, best first: (median, final error, combo)."""
    base = os.path.join(ROOT, 'config', f'{study}_newton.yaml')
    shared = load_scenario(base).params('/**')
    n = len(shared.get('theta0', [0.0]))
    a0 = float(shared['dither_amplitude'][0])
    combos = list(itertools.product(*GRID.values()))
    jobs, keys = [], []
    for combo in combos:
        k, wl, wr, gs, am = combo
        gamma0 = GAMMA_GUESS[study] * gs
        ov = (f'controller.gain={[k] * n}', f'estimator.lowpass_frequency={wl}',
              f'/**.dither_amplitude={[a0 * am] * n}',
              f'estimator.riccati_frequency={wr}',
              f'estimator.initial_inverse_hessian={[gamma0]}',
              f'estimator.inverse_hessian_bounds={[abs(gamma0) * 1e-3, abs(gamma0) * 1e2]}')
        for s in seeds:
            jobs.append((base, s, ov))
            keys.append(combo)
    res = run_jobs(pool, jobs)
    crit = 'slip_estimate_settle_time' if study == 'abs' else 'settle_time'
    scored = []
    for combo in combos:
        rs = [m for key, m in zip(keys, res) if key == combo]
        scored.append((float(np.median([m[crit] for m in rs])),
                       float(np.median([m['final_error'] for m in rs])), combo))
    scored.sort(key=lambda x: (x[0], x[1]))
    return scored


def main(argv=None):
    """Run the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seeds', type=int, default=6)
    ap.add_argument('--studies', nargs='*', default=list(STUDIES), choices=STUDIES)
    ap.add_argument('--processes', type=int, default=2)
    args = ap.parse_args(argv)
    seeds = list(range(1, args.seeds + 1))
    t0 = time.time()
    with Pool(args.processes) as pool:
        for study in args.studies:
            scored = tune(pool, study, seeds)
            for med, fe, combo in scored[:3]:
                k, wl, wr, gs, am = combo
                print(f'{study:8s} median {med:.2f} s, final_error {fe:.4f}: gain {k:g}, '
                      f'lowpass {wl:g}, riccati {wr:g}, Gamma0 {GAMMA_GUESS[study] * gs:.4g}, '
                      f'dither amplitude x{am:g}', flush=True)
    print(f'({time.time() - t0:.0f} s wall)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

#!/usr/bin/env python3
"""
Started at theta*: the start-up kick of the default RLS-ES over maps and noise levels.

Usage::

    .venv/bin/python benchmarks/start_at_optimum.py [--seeds 10] [--sigmas 0 0.01 0.05 0.2]
        [--cases quad1 quad2 ...] [--duration 10] [--rls-set estimator.NAME=VALUE ...]

Issue 11's target "started at the optimum: max excursion <= 1 dither amplitude" for the
class (scalar and vector maps, any curvature, any noise level including zero).  These are
tuning cases of the start-up rule (rlses_ros/core/rls_tracking_step.py), kept apart from
benchmarks/tracking.py's held-out ``H_vector_at_optimum`` (the paper vector map at
sigma 0.05 is deliberately not among them).  A noise-free case has one seed (the seed
changes only the noise).  Prints the median / worst max excursion and final error, both in
dither amplitudes (0.02).
"""

import argparse
import math
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import compute_metrics  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402

S, V = 'config/scalar_rls.yaml', 'config/vector_rls.yaml'
A = 0.02


def _quad(n, c, y_star=1.0):
    return ['plant.map=quadratic', f'plant.u_star={[0.3, -0.1, 0.2, 0.05][:n]}',
            f'plant.curvature={[c]}', f'plant.y_star={y_star}']


#: name -> (scenario, plant overrides, theta*)
CASES = {
    'paper_s': (S, [], [0.16688]),
    'scal_k': (S, ['plant.k1=1.3'], [math.log(1.3 * 23.0 / 0.52) / 23.0]),
    'quad1': (S, _quad(1, 100.0), [0.3]),
    'quad1_c1000': (S, _quad(1, 1000.0), [0.3]),
    'quad2': (V, _quad(2, 100.0), [0.3, -0.1]),
    'quad4': (V, _quad(4, 50.0, 5.0) + ['/**.dither_amplitude=[0.02]',
                                        '/**.dither_frequency=[30.0, 39.0, 50.7, 65.9]'],
              [0.3, -0.1, 0.2, 0.05]),
    'rot2': (V, ['plant.map=rotated_quadratic', 'plant.u_star=[0.1, 0.2]',
                 'plant.curvature=[30.0, 300.0]', 'plant.rotation=0.4', 'plant.y_star=-2.0'],
             [0.1, 0.2]),
    'vec_m': (V, ['plant.m_star=[3.0, 12.0]', 'plant.u_star=[0.25, 0.15]'], [0.25, 0.15]),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--sigmas', type=float, nargs='*', default=[0.0, 0.01, 0.05, 0.2])
    ap.add_argument('--cases', nargs='*', default=list(CASES), choices=list(CASES))
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--rls-set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    args = ap.parse_args()
    print(f'started at theta*, {args.duration:g} s, seeds 1..{args.seeds} (noise-free: 1); '
          'max excursion and final error in dither amplitudes, median / worst')
    for name in args.cases:
        path, plant, star = CASES[name]
        for sigma in args.sigmas:
            exc, fin = [], []
            for seed in range(1, (args.seeds if sigma > 0 else 1) + 1):
                r = simulate(path, seed=seed, duration=args.duration, overrides=plant + [
                    f'/**.theta0={star}', f'plant.noise_sigma={sigma}', *args.rls_set])
                exc.append(compute_metrics(r)['max_excursion'] / A)
                fin.append(np.max(np.abs(r.theta_hat[-1] - np.asarray(star))) / A)
            print(f'{name:12s} sigma {sigma:<5g} excursion {np.median(exc):.2f} / '
                  f'{max(exc):.2f}   final {np.median(fin):.3f} / {max(fin):.3f}', flush=True)


if __name__ == '__main__':
    main()

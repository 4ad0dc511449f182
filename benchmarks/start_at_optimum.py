#!/usr/bin/env python3
"""
Started at theta*: the start-up kick of the default RLS-ES over maps and noise levels.

Usage::

    .venv/bin/python benchmarks/start_at_optimum.py [--seeds 10] [--sigmas 0 0.01 0.05 0.2]
        [--cases quad1 quad2 ...] [--duration 10] [--rls-set estimator.NAME=VALUE ...]
    .venv/bin/python benchmarks/start_at_optimum.py --family tune|check [--seeds 20]

Issue 11's target "started at the optimum: max excursion <= 1 dither amplitude" for the
class (scalar and vector maps, any curvature, any noise level including zero).  These are
tuning cases of the start-up rule (rlses_ros/core/rls_tracking_step.py), kept apart from
benchmarks/tracking.py's held-out ``H_vector_at_optimum`` (the paper vector map at
sigma 0.05 is deliberately not among them).  A noise-free case has one seed (the seed
changes only the noise).  Prints the median / worst max excursion and final error, both in
dither amplitudes (0.02).

``--family``: 24 random plants of the class drawn with a fixed seed (:func:`family`):
N 1-6, quadratic / rotated quadratic / the paper's scalar and vector maps, curvatures over
two decades (10-1000 per axis), y* from 0 to 1e6, sample times 5-20 ms and noise sigma 0 or
log-uniform from 1/30 of to 20 times the dither's curvature signal per sample (c a^2 / 4,
c the geometric mean curvature).  The
even-numbered plants are the tuning half, the odd ones the check half.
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


def _plant(rng, i):
    """Return (name, scenario, overrides, theta*, sigma) of the family's plant i."""
    kind = ['quad', 'rot', 'paper'][i % 3] if i % 6 else 'quad'
    n = int(rng.integers(1, 7)) if kind != 'rot' else int(rng.integers(2, 7))
    star = np.round(rng.uniform(-0.5, 0.5, n), 3)
    curv = np.round(10.0 ** rng.uniform(1.0, 3.0, n), 1)
    y_star = float(rng.choice([0.0, 1.0, -3.0, 1e3, 1e6]))
    dt = float(rng.choice([0.005, 0.01, 0.01, 0.02]))
    if kind == 'paper' and n == 1:
        k1 = round(float(rng.uniform(1.05, 2.0)), 3)
        k2 = round(float(rng.uniform(10.0, 40.0)), 2)
        star = np.array([math.log(k1 * k2 / 0.52) / k2])
        curv = np.array([10.0 * 0.52 * k2])                        # gain k3 k2
        plant = ['plant.map=paper_scalar', f'plant.k1={k1}', f'plant.k2={k2}']
    elif kind == 'paper':
        star = np.round(rng.uniform(0.1, 0.5, n), 3)
        m = np.round(curv * star ** 2, 3)                          # curvature m / u*^2
        plant = ['plant.map=paper_vector', f'plant.u_star={star.tolist()}',
                 f'plant.m_star={m.tolist()}']
    else:
        plant = [f'plant.map={"quadratic" if kind == "quad" else "rotated_quadratic"}',
                 f'plant.u_star={star.tolist()}', f'plant.curvature={curv.tolist()}',
                 f'plant.y_star={y_star}']
        if kind == 'rot':
            plant.append(f'plant.rotation={round(float(rng.uniform(-1.2, 1.2)), 2)}')
    top = 20.0 * float(np.exp(np.mean(np.log(curv)))) * A ** 2 / 4.0   # 20 x signal/sample
    sigma = 0.0 if rng.uniform() < 0.25 else float(f'{top * 30.0 ** rng.uniform(-1, 0):.3g}')
    plant += [f'/**.sample_time={dt}', f'/**.dither_amplitude={[A] * n}',
              f'/**.dither_frequency={[round(30.0 * 1.3 ** j, 1) for j in range(n)]}']
    path = S if n == 1 else V
    name = f'F{i:02d}_{kind}{n}'
    return name, path, plant, star.tolist(), sigma


def family(half):
    """Return the family's plants of one half ('tune': even i, 'check': odd i)."""
    rng = np.random.default_rng(20261216)
    plants = [_plant(rng, i) for i in range(24)]
    return [p for i, p in enumerate(plants) if (i % 2 == 0) == (half == 'tune')]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--sigmas', type=float, nargs='*', default=[0.0, 0.01, 0.05, 0.2])
    ap.add_argument('--cases', nargs='*', default=list(CASES), choices=list(CASES))
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--rls-set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    ap.add_argument('--family', choices=['tune', 'check'])
    ap.add_argument('--only', nargs='*', help='family plants by name prefix (F03 ...)')
    args = ap.parse_args()
    if args.family:
        return run_family(args)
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


def run_family(args):
    """Print median / worst excursion of every plant of one half of the family."""
    print(f'family {args.family}, started at theta*, {args.duration:g} s, seeds '
          f'1..{args.seeds} (noise-free: 1); excursion in dither amplitudes, median / worst')
    miss = 0
    for name, path, plant, star, sigma in family(args.family):
        if args.only and not any(name.startswith(o) for o in args.only):
            continue
        exc = []
        for seed in range(1, (args.seeds if sigma > 0 else 1) + 1):
            r = simulate(path, seed=seed, duration=args.duration, overrides=plant + [
                f'/**.theta0={star}', f'plant.noise_sigma={sigma}', *args.rls_set])
            exc.append(compute_metrics(r)['max_excursion'] / A)
        miss += np.median(exc) > 1.0
        print(f'{name:10s} sigma {sigma:<8.3g} excursion {np.median(exc):.2f} / {max(exc):.2f}'
              f'   {" ".join(o for o in plant if not o.startswith("/**.dither"))}', flush=True)
    print(f'{miss} plants miss a median <= 1 a')


if __name__ == '__main__':
    main()

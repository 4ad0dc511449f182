#!/usr/bin/env python3
"""
Output drifts at low noise on plants of several kinds: the level's rate (issue 11, target b).

Usage::

    .venv/bin/python benchmarks/drift_class.py [--seeds 10] [--processes 1]
        [--rls-set NODE.PARAM=VALUE ...]

Tuning cases of the level model (not held out; benchmarks/tracking_family.py holds the random
family): each plant starts 5 dither amplitudes (0.1 theta units for the 0.02 dither) off
theta*, its output drifts from 3 s on, 20 s; noise sigma 0 to 0.003 (the low noise at which
a level without rate lagged the drift and the change test fired at rest), sample times
5-20 ms, y* up to 1e6, curvatures 30-1000.  Each runs also without its drift ('no drift'),
so that a miss of the drift is told from a band the plant never holds.  Metric: theta_hat
within +-2 % of theta* for >= 95 % of the steps after 1 s (median / worst over the seeds),
run through benchmarks/tracking.py's ``run`` and ``evaluate`` (the study's defaults).
"""

import argparse
import multiprocessing
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import tracking  # noqa: E402,I100
from tracking_cases import case  # noqa: E402
from tracking_family import control  # noqa: E402


def _drift(name, study, plant, theta0, drift, sigma):
    return case(name, study, 'drift', plant + [
        f'plant.noise_sigma={sigma}', f'plant.output_drift={drift}',
        'plant.output_offset_time=3.0'], theta0=theta0, duration=20.0)


QUAD = ['plant.map=quadratic']
#: the cases (name, study, map overrides, theta0, drift per s, sigma)
CASES = [
    _drift('D1_quadratic_c284_s0.003', 'scalar', QUAD + [
        'plant.u_star=[0.27]', 'plant.curvature=[284.0]', 'plant.y_star=1.0'], [0.37], -0.3,
        0.003),
    _drift('D2_quadratic_c284_noise_free', 'scalar', QUAD + [
        'plant.u_star=[0.27]', 'plant.curvature=[284.0]', 'plant.y_star=1.0'], [0.17], 0.3,
        0.0),
    _drift('D3_paper_scalar_T5ms_s0.001', 'scalar', ['/**.sample_time=0.005'], [0.27], 0.2,
           0.001),
    _drift('D4_quadratic_n2_ystar1e6_s0.001', 'vector', QUAD + [
        'plant.u_star=[0.3, -0.2]', 'plant.curvature=[300.0, 50.0]', 'plant.y_star=1000000.0'],
        [0.37, -0.27], -0.2, 0.001),
    _drift('D5_rotated_n3_T20ms_s0.002', 'vector', [
        'plant.map=rotated_quadratic', 'plant.u_star=[0.2, -0.3, 0.25]',
        'plant.curvature=[30.0, 200.0, 1000.0]', 'plant.rotation=0.6', 'plant.y_star=5.0',
        '/**.sample_time=0.02'], [0.26, -0.36, 0.31], 0.5, 0.002),
    _drift('D6_paper_vector_s0.001', 'vector', [], [0.27, 0.37], -0.1, 0.001),
]


def main(argv=None):
    """Run the cases and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--processes', type=int, default=1)
    ap.add_argument('--rls-set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    args = ap.parse_args(argv)
    controls = [control(c) for c in CASES]
    tracking.CASE_BY_NAME.update({c['name']: c for c in CASES + controls})
    multiprocessing.set_start_method('fork', force=True)
    t0 = time.time()
    table, cpu = tracking.run(CASES + controls, ['rls'], list(range(1, args.seeds + 1)),
                              args.processes, args.rls_set)
    print(f'seeds 1..{args.seeds}, {time.time() - t0:.0f} s wall, {cpu:.0f} s CPU, rls '
          + ' '.join(args.rls_set))
    print(f"{'case':36s} {'in band (med / worst)':22s} {'no drift':18s} target")
    for c in CASES:
        s = table[c['name']]['rls']['time_in_band']
        n = table[control(c)['name']]['rls']['time_in_band']
        verdict = tracking.target(c, table[c['name']]['rls'])
        print(f"{c['name']:36s} {tracking.fmt('time_in_band', s):22s} "
              f"{tracking.fmt('time_in_band', n):18s} {verdict}")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

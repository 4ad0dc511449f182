#!/usr/bin/env python3
"""
ABS oracle runs: the stop of the wheel under slip references that know the road.

Usage::

    .venv/bin/python benchmarks/abs_oracle.py [--seeds 20] [--roads dry wet snow]
        [--v0 30] [--noise 0.1]

Where the distance of the ES goes.  The ABS wheel of config/abs_rls.yaml (its plant, the
slip controller and the measurement noise untouched) is driven by references that are
*told* the road instead of an ES, seeds 1..--seeds of the noise; median distance_ratio:

- ``lambda*``: the reference held at lambda* from the start (no dither): what the slip
  controller and the noise alone cost, the floor of every ES;
- ``lambda* + dither``: the same with the ABS scenario's dither (0.005 at 7 rad/s): the
  dither's own loss;
- ``ramp r``: from the scenario's theta0 = 0.05 at r per second to lambda*, then held
  (no dither): the cost of an approach of that speed; the ES's approach is at most
  gain * trust_radius * dither amplitude per second (20 * 2 * 0.005 = 0.2/s by default);
- road changes (the benchmark's tuning cases): told the new lambda* at once, and ``d`` seconds
  after the change (the new lambda* found d s late, the old one held meanwhile).
"""

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from plant_sim_nodes.abs_wheel import ABSWheel, ROAD_PRESETS  # noqa: E402,I100

T = 0.01
THETA0 = 0.05
DITHER = (0.005, 7.0)


def stop(reference, seed, road='wet', v0=30.0, noise=0.1, **change):
    """Return (distance_ratio, slip error mean after 0.5 s) of one stop under ``reference``."""
    plant = ABSWheel(road=road, v0=v0, noise_sigma=noise, seed=seed, **change)
    errors = []
    for k in range(100000):
        t = k * T
        lam_star = plant.road_at(plant.x[2])[1]
        ref = reference(t, lam_star, plant)
        _, truth = plant.measure(t, [ref])
        if t >= 0.5:
            errors.append(truth['slip'] - ref)
        plant.advance(t, [ref], T)
        if plant.done:
            break
    return plant.x[2] / plant.ideal_distance(), float(np.mean(errors))


def held(t, lam_star, plant):
    """Return lambda* of the road under the wheel."""
    return lam_star


def dithered(t, lam_star, plant):
    """Return lambda* plus the ABS scenario's dither."""
    return lam_star + DITHER[0] * np.sin(DITHER[1] * t)


def ramp(rate):
    """Return a reference from THETA0 towards lambda* at ``rate`` per second, then held."""
    def reference(t, lam_star, plant):
        return min(THETA0 + rate * t, lam_star) if lam_star >= THETA0 else \
            max(THETA0 - rate * t, lam_star)
    return reference


def late(delay):
    """Return a reference at lambda*, switched to the new road's ``delay`` s after a change."""
    memory = {}

    def reference(t, lam_star, plant):
        first = plant.lambda_star
        if lam_star == first:
            return first
        memory.setdefault('t', t)
        return lam_star if t - memory['t'] >= delay else first
    return reference


def median(fn, seeds, **kw):
    """Return the median distance ratio and slip error of ``fn()`` references over seeds."""
    out = np.array([stop(fn(), s, **kw) for s in seeds])
    return float(np.median(out[:, 0])), float(np.median(out[:, 1]))


CHANGES = {
    'snow_to_wet': {'road': 'snow', 'road_after': 'wet', 'road_change_distance': 60.0},
    'wet_to_dry': {'road': 'wet', 'road_after': 'dry', 'road_change_distance': 20.0},
}


def main(argv=None):
    """Print the oracle table."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--roads', nargs='*', default=sorted(ROAD_PRESETS))
    ap.add_argument('--v0', type=float, default=30.0)
    ap.add_argument('--noise', type=float, default=0.1)
    args = ap.parse_args(argv)
    seeds = range(1, args.seeds + 1)
    kw = {'v0': args.v0, 'noise': args.noise}
    print(f'ABS oracle, v0 {args.v0}, noise {args.noise}, seeds 1..{args.seeds}: median '
          'distance_ratio (median slip - reference after 0.5 s)')
    rows = [('lambda*', lambda: held), ('lambda* + dither', lambda: dithered)]
    rows += [(f'ramp {r}/s', (lambda r=r: ramp(r))) for r in (0.2, 0.5, 1.0, 2.0, 5.0, 1e3)]
    for road in args.roads:
        for name, fn in rows:
            ratio, err = median(fn, seeds, road=road, **kw)
            print(f'{road:5s} {name:18s} {ratio:.4f} ({err:+.4f})')
    for case, change in CHANGES.items():
        for name, fn in [('told at once', lambda: late(0.0))] + [
                (f'told {d} s late', (lambda d=d: late(d))) for d in (0.25, 0.5, 1.0)]:
            ratio, err = median(fn, seeds, **kw, **change)
            print(f'{case:11s} {name:16s} {ratio:.4f} ({err:+.4f})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

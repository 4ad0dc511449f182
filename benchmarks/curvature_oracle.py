#!/usr/bin/env python3
"""
What a local curvature would give the untold-lag cases (issue 11, dynamic plant): an oracle.

Usage::

    .venv/bin/python benchmarks/curvature_oracle.py [--seeds 5] [--taus 0.02 0.1 0.3 1]
        [--oracles none local optimum] [--set NODE.PARAM=VALUE ...]

The dynamic study (config/dynamic_rls.yaml, told input_lags [0.1]) on the paper map behind
a lag tau it is not told, run offline as the simulator runs it, with the tracking RLS's
curvature coefficients (long model, every lag model) replaced before each update by:

- ``none``: nothing replaced (the shipped design: the curvature the fit learns);
- ``local``: the map's true Hessian at the model's centre (the lagged theta_hat the model
  believes in), in dither units, held exactly (its rows and columns of P zeroed, so the
  data cannot move it): the fit keeps learning the level and the gradient;
- ``optimum``: the map's true Hessian at theta*, held the same way (right magnitude at the
  optimum, not local along the path);
- ``twin`` (an estimate, not an oracle): the curvature of a second tracking RLS fed the same
  samples with ``distance_forgetting`` --twin-gamma (a fit local along the path), held the
  same way where it is negative by more than one standard error, else the long model's own.

``--hold both`` holds the curvature in the short twin of the change test as well (default:
the long model only, so the change test sees the two disagree after the approach and
restarts the fit, which drops the path's data on the gradient).

So ``local`` measures what a curvature estimate that is exactly local could give this
step law, with the gradient still fitted by the RLS from the path and the dither; the
difference to ``optimum`` says whether locality or magnitude matters.  Seeds 1..--seeds;
median / worst of the settle time (+-2 %, for good) and the peak-to-peak of theta_hat over
the last quarter in dither amplitudes (a limit cycle).
"""

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import settle_time  # noqa: E402,I100
from rlses_ros.core.scenario import load_scenario  # noqa: E402
from rlses_ros.core.simulator import build_cores, build_run, simulate  # noqa: E402
from tables import text_table  # noqa: E402,I100

ORACLES = ('none', 'local', 'optimum', 'twin')


def hessian(plant, u, h=1e-4):
    """Return the map's Hessian at u (N,) by central differences (theta units)."""
    n = u.size
    f = (lambda v: float(np.asarray(plant.value(v, 0.0)).reshape(-1)[0]))
    H = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = np.eye(n)[i] * h, np.eye(n)[j] * h
            H[i, j] = (f(u + ei + ej) - f(u + ei - ej) - f(u - ei + ej) + f(u - ei - ej)) \
                / (4 * h * h)
    return H


def hold_curvature(est, H_of, twins=(0,)):
    """Set the curvature coefficients to H_of(centre) (theta units), held, in ``twins``."""
    a = est._a
    cols = est._cols
    for m in range(est.m):
        c = est.centre[m]
        if not np.all(np.isfinite(c)):
            return
        Ha = H_of(c) * np.outer(a, a)
        for b in twins:
            est.x[b, m, cols] = Ha[est.pi, est.pj]
            est.P[b, m, cols, :] = 0.0
            est.P[b, m, :, cols] = 0.0
            est.P[b, m, cols, cols] = 1e-12


def twin_curvature(est, twin):
    """Return the twin's curvature where negative by > 1 se, else the long model's (theta)."""
    own, local = est.curvature, twin.curvature
    se = np.sqrt(np.maximum(twin.noise()[twin.selected] * twin.w
                            * np.diag(twin.covariance)[twin._cols], 0.0))
    a = est._a
    terms = local[est.pi, est.pj]
    keep = terms * a[est.pi] * a[est.pj] + se < 0
    H = np.where(keep, terms, own[est.pi, est.pj])
    out = np.zeros_like(own)
    out[est.pi, est.pj] = H
    out[est.pj, est.pi] = H
    return out


def run(tau, seed, oracle, extra=(), hold='long', twin_gamma=1.0):
    """Return (theta_hat (K, N), t (K,), theta*, dither amplitude) of one run."""
    path = os.path.join(ROOT, 'config', 'dynamic_rls.yaml')
    overrides = [f'plant.tau={tau}', 'estimator.lag_test=false'] + list(extra)   # (measured so)
    twins = (0, 1) if hold == 'both' else (0,)
    if oracle == 'twin':                  # (the twin: the study's estimator, more local)
        kinds, params = build_run(load_scenario(path).with_overrides(overrides), seed)
        local = dict(params['estimator'], distance_forgetting=twin_gamma)
        twin = build_cores(kinds, dict(params, estimator=local))[1]
    held = {}

    def before_update(plant, est, t, y, theta, dither):
        if oracle == 'twin':
            twin.update(t, y, theta, dither)
            H = twin_curvature(est, twin)
            H_of = (lambda c: H)
        elif oracle == 'local':
            H_of = (lambda c: hessian(plant, c))
        elif oracle == 'optimum':
            if 'star' not in held:
                held['star'] = hessian(plant, np.asarray(plant.info()['theta_star'], float))
            H_of = (lambda c: held['star'])
        else:
            return
        if t > 0:                                     # (the first sample: nothing learnt)
            hold_curvature(est, H_of, twins)

    r = simulate(path, seed=seed, overrides=overrides, before_update=before_update)
    a = np.broadcast_to(np.asarray(r.params['controller']['dither_amplitude'], dtype=float),
                        (r.dimension,))
    return r.theta_hat, r.t, np.asarray(r.theta_star, dtype=float), a


def main():
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, default=5)
    ap.add_argument('--taus', type=float, nargs='+', default=[0.02, 0.1, 0.3, 1.0])
    ap.add_argument('--oracles', nargs='+', choices=ORACLES, default=list(ORACLES))
    ap.add_argument('--hold', choices=('long', 'both'), default='long')
    ap.add_argument('--twin-gamma', type=float, default=1.0)
    ap.add_argument('--set', dest='extra', action='append', default=[],
                    metavar='NODE.PARAM=VALUE', help='scenario override (repeatable)')
    args = ap.parse_args()
    rows = []
    for tau in args.taus:
        extra = list(args.extra) + (['plant.duration=30.0'] if tau >= 0.5 else [])
        for oracle in args.oracles:
            settle, cycle = [], []
            for seed in range(1, args.seeds + 1):
                with np.errstate(all='ignore'):
                    th, t, star, a = run(tau, seed, oracle, extra, args.hold,
                                         args.twin_gamma)
                st = settle_time(t, th, star)
                settle.append(np.inf if st is None else st)
                last = t >= t[-1] - 0.25 * (t[-1] - t[0])
                cycle.append(float(np.max(np.ptp(th[last], axis=0) / a)))

            def fmt(v):
                return 'never' if np.isinf(v) else f'{v:.2f}'
            rows.append([f'{tau:g}', oracle,
                         f'{fmt(np.median(settle))} / {fmt(np.max(settle))}',
                         f'{np.median(cycle):.3g} / {np.max(cycle):.3g}'])
    print(f'Dynamic study, tau not told (input_lags as the scenario), seeds 1..{args.seeds}, '
          'median / worst')
    print(text_table(['tau', 'curvature', 'settle_time (s)', 'limit_cycle (a)'], rows))


if __name__ == '__main__':
    main()

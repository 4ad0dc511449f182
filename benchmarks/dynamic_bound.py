#!/usr/bin/env python3
"""
How fast can the dynamic study settle at all?  The step law's bound, with perfect information.

Usage::

    .venv/bin/python benchmarks/dynamic_bound.py [--seeds 6] [--gains 5 10 20 40]
        [--set NODE.PARAM=VALUE ...]

Issue 11 asks the RLS-ES to be >= 5x faster than the tuned classical ES on the dynamic
study (config/dynamic_rls.yaml: the paper map behind tau = 0.1 s, told tau), i.e. to settle
within classical / 5.  This runs the study offline, as the simulator runs it, with the
estimator's published step replaced by

- ``rls``: nothing replaced (the shipped estimator and its integrating step law: theta_hat'
  = k Delta, Delta the Newton step from the model's centre c = lag[theta_hat], capped at
  R dither amplitudes);
- ``oracle``: the same law with perfect information: Delta = -h'(c) / h''(c) of the true map
  at the lagged centre (told tau, so c is the plant's state up to the dither), capped the same;
- ``rls-predictor`` / ``oracle-predictor``: a predictor (Smith) step published from
  theta_hat instead, clip(c + Delta - theta_hat), which takes the lag out of the loop when
  Delta is exact;

for every gain k of ``--gains``.  The oracle rows bound what any estimate can give each law
(noise and dither make no difference to them: the information is perfect).  Median / worst
settle time (+-2 %, for good) over seeds 1..--seeds.
"""

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from rlses_ros.analysis.metrics import settle_time  # noqa: E402,I100
from rlses_ros.core.simulator import simulate  # noqa: E402
from curvature_oracle import hessian  # noqa: E402,I100
from tables import text_table  # noqa: E402,I100

LAWS = ('rls', 'oracle', 'rls-predictor', 'oracle-predictor')


def slope(plant, u, h=1e-5):
    """Return h'(u) of the plant's static map at u (N,) by central differences (theta units)."""
    f = (lambda v: float(np.asarray(plant.value(v, 0.0)).reshape(-1)[0]))
    return np.array([(f(u + e) - f(u - e)) / (2 * h) for e in np.eye(u.size) * h])


def run(law, gain, seed, extra=()):
    """Return the settle time (inf: never) of one run of the dynamic study."""
    path = os.path.join(ROOT, 'config', 'dynamic_rls.yaml')
    wrapped = {}

    def before_update(plant, est, t, y, theta, dither):
        if law == 'rls' or 'update' in wrapped:
            return
        update = est.update

        def replaced(t, y, theta, dither):
            out = update(t, y, theta, dither)
            c = est._pick(est.centre)
            cap = est.trust_radius * est._a
            if law.startswith('oracle'):
                u = c.reshape(-1)
                g, H = slope(plant, u)[0], hessian(plant, u)[0, 0]      # (the scalar map)
                delta = np.clip(np.full_like(out, -g / min(H, -1e-12)), -cap, cap)
            else:
                delta = out
            if law.endswith('predictor'):
                th_hat = np.asarray(theta, float).reshape(out.shape) - dither.value
                delta = np.clip(c + delta - th_hat, -cap, cap)
            est.step = delta
            return delta.copy()
        est.update = wrapped['update'] = replaced

    r = simulate(path, seed=seed, overrides=[f'controller.gain={gain}', 'estimator.lag_test=false']
                 + list(extra),
                 before_update=before_update)
    st = settle_time(r.t, r.theta_hat, np.asarray(r.theta_star, dtype=float))
    return np.inf if st is None else st


def main():
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, default=6)
    ap.add_argument('--gains', type=float, nargs='+', default=[5.0, 10.0, 20.0, 40.0])
    ap.add_argument('--laws', nargs='+', choices=LAWS, default=list(LAWS))
    ap.add_argument('--set', dest='extra', action='append', default=[],
                    metavar='NODE.PARAM=VALUE', help='scenario override (repeatable)')
    args = ap.parse_args()

    def fmt(v):
        return 'never' if np.isinf(v) else f'{v:.2f}'
    rows = []
    for law in args.laws:
        for gain in args.gains:
            seeds = 1 if law.startswith('oracle') else args.seeds     # (no randomness left)
            st = [run(law, gain, s, args.extra) for s in range(1, seeds + 1)]
            rows.append([law, f'{gain:g}', f'{fmt(np.median(st))} / {fmt(np.max(st))}'])
    print(f'Dynamic study (told tau), settle time median / worst, seeds 1..{args.seeds} '
          '(oracle rows: one run, no randomness matters)')
    print(text_table(['law', 'gain k (1/s)', 'settle_time (s)'], rows))


if __name__ == '__main__':
    main()

#!/usr/bin/env python3
"""
Far starts on the study maps: a refit local in position after an approach (issue 11, stop 24).

Usage::

    .venv/bin/python benchmarks/far_start.py [--seeds 5] [--studies scalar vector]
        [--scales -1 0.5 1 1.5 2] [--off] [--width 1.5] [--share 0] [--trace SEED] [...]

A prototype through ``simulate(..., before_update=hook)``: the hook of
``benchmarks/local_curvature.py`` (a buffer of the samples the long model saw, a fit due once
theta_hat rests after >= ``--travel`` dither amplitudes, the fit a kernel-weighted quadratic
with cubic terms around the current centre, ``--seed-fit``: every model restarts from it) on
the scalar and vector studies started at theta0 = theta* + s (theta0_study - theta*), as
``benchmarks/start_distance.py``.  What it adds, and what the one earlier trial of this restart
lacked (docs/paper_reproduction.md, "Other starts on the study maps", the table of variants):
after the restart the start-up rule's bookkeeping is that of the new covariance:

- ``--share S``: the share of the prior's information left in the restarted P (the fit's
  covariance holds none of P0: 0; the earlier trial left 1, so the rule's vague fit
  subtracted a prior the fit never had);
- ``--origin here|far``: the start-up rule's origin at the restart's centre (the rule's
  support check on within START_RADIUS) or out of reach (the rule off: the fit is known).

Prints the settle time (+-2 % of theta*) median / worst per start, and with ``--trace`` the
fits of one seed.  Tuning starts only (no held-out case).
"""

import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from local_curvature import LocalCurvature, parser  # noqa: E402,I100
from rlses_ros.analysis.metrics import optimum_track, settle_time  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from start_distance import scenario, study_start  # noqa: E402
from tables import text_table  # noqa: E402


class FarStart(LocalCurvature):
    """The hook, with the start-up rule's bookkeeping set after each restart."""

    def __call__(self, plant, est, t, y, theta, dither):
        """Run the hook; after a restart set the prior's share and the rule's origin."""
        acts = sum(1 for e in self.log if e[-1])
        super().__call__(plant, est, t, y, theta, dither)
        if sum(1 for e in self.log if e[-1]) > acts:
            est.prior_share[...] = self.args.share
            if self.args.origin == 'far':
                est.origin[...] = est.centre + 1e6 * est._a
            if self.args.trace:
                e = self.log[-1]
                print(f'    t {e[0]:.2f} restart centre {e[1]} H {e[2]} g {e[3]} '
                      f'model g {e[4]}')


def run(study, s, seed, args):
    """Return the settle time (inf: never) of one run."""
    theta0, star = study_start(study)
    start = np.round(star + s * (theta0 - star), 6)
    overrides = [f'/**.theta0={[float(v) for v in start]}',
                 f'plant.duration={args.duration}'] + list(args.extra)
    hook = FarStart(args, 0.01)

    def before_update(plant, est, t, y, theta, dither):
        if not args.off:
            hook(plant, est, t, y, theta, dither)

    with np.errstate(all='ignore'):
        r = simulate(scenario(study, 'rls'), seed=seed, overrides=overrides,
                     before_update=before_update)
    st = settle_time(r.t, r.theta_hat, optimum_track(r))
    if args.trace == seed:
        a = np.asarray(r.params['controller']['dither_amplitude'], dtype=float)
        for k in range(0, len(r.t), 25):
            if r.t[k] > args.trace_until:
                break
            print(f'  t {r.t[k]:.2f} theta_hat-theta* {(r.theta_hat[k] - star) / a} a '
                  f'est {r.gradient_estimate[k] if r.gradient_estimate is not None else None}')
    return np.inf if st is None else float(st)


def main():
    """Print the table."""
    ap = parser(__doc__)
    ap.set_defaults(cubic=True, seed_fit=True, width=1.5, memory=4.0)
    ap.add_argument('--studies', nargs='+', default=['scalar', 'vector'])
    ap.add_argument('--scales', type=float, nargs='+', default=[-1.0, 0.5, 1.0, 1.5, 2.0])
    ap.add_argument('--duration', type=float, default=30.0)
    ap.add_argument('--share', type=float, default=0.0)
    ap.add_argument('--origin', choices=['here', 'far'], default='here')
    ap.add_argument('--trace-until', type=float, default=3.0)
    args = ap.parse_args()
    rows = []
    for study in args.studies:
        for s in args.scales:
            v = np.array([run(study, s, seed, args)
                          for seed in range(args.first, args.first + args.seeds)])
            fmt = (lambda x: 'never' if np.isinf(x) else f'{x:.2f}')
            rows.append([study, f'{s:g}', f'{fmt(np.median(v))} / {fmt(np.max(v))}',
                         ' '.join(fmt(x) for x in v)])
            print(rows[-1], flush=True)
    print(' '.join(sys.argv[1:]) or '(defaults)')
    print(text_table(['study', 's', 'settle (s)', 'per seed'], rows))


if __name__ == '__main__':
    main()

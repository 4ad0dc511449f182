#!/usr/bin/env python3
"""
Where the time goes for an untold lag: one line per seed of the lag test's events.

Usage::

    .venv/bin/python benchmarks/lag_trace.py [--seeds 20] [--first 1] [--case NAME]
        [--taus 0.2 0.25 ...] [--set NODE.PARAM=VALUE ...]

Runs the dynamic scenario (config/dynamic_rls.yaml) with its lag test, the plant's tau
not told, and records through ``simulate(..., before_update=hook)`` (the hook only reads):

- ``rest``: the first time theta_hat rests (the change test's rest speed for the lag test's
  LAG_TEST_REST), with theta_hat's error there in dither amplitudes (the approach's
  overshoot, + beyond theta*);
- ``test``: the first lag test that ran (time; the best grid lag; its z^2 against the model's
  own lag), and the number of tests until the first retell;
- ``retell``: each restart-and-retell (time, lag);
- ``band``: the first entry into the +-2 % band, and ``settle`` (the metric).

``--no-predictor``: the step from the lagged centre after a retell too (the estimator's
``_lag_predict`` replaced by the identity: the lag test as it was before the predictor).

``--reversal MOVE`` / ``--guard K``: the core's LAG_TEST_REVERSAL (a test also due where
theta_hat reverses after a move of MOVE dither amplitudes; 0 off) and LAG_TEST_GUARD (a
retell refused where the near-best run reaches the K candidates at either grid end; 0: only
an argmin at an end refused, as before), set for the run.

Cases: ``--case`` a tracking case's overrides (benchmarks/tracking_cases.py) or the paper
map behind ``--taus``; ``--set`` adds overrides (another map, noise, theta0).
"""

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from rlses_ros.analysis.metrics import optimum_track, settle_time  # noqa: E402,I100
import rlses_ros.core.rls_tracking_lag as lagmod  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from tracking import CASE_BY_NAME, overrides as case_overrides  # noqa: E402,I100

SCENARIO = os.path.join(ROOT, 'config', 'dynamic_rls.yaml')


def _quad(u_star, c, y_star, theta0, tau):
    return [f'plant.tau={tau}', 'plant.map=quadratic', f'plant.u_star=[{u_star}]',
            f'plant.curvature=[{c}]', f'plant.y_star={y_star}', f'/**.theta0=[{theta0}]']


#: ``--own``: tuning cases of the reversal test and the guard (not held out; chosen before
#: measuring: both sides of approach, curvature 40-150, the paper map, tau 0.2-1 s untold)
OWN_CASES = {
    'paper tau 0.2': ['plant.tau=0.2'],
    'paper tau 0.45': ['plant.tau=0.45'],
    'paper tau 0.6': ['plant.tau=0.6'],
    'paper tau 0.8': ['plant.tau=0.8', 'plant.duration=30.0'],
    'quad c40 above tau 0.2': _quad(0.3, 40.0, 2.0, 0.5, 0.2),
    'quad c40 above tau 0.5': _quad(0.3, 40.0, 2.0, 0.5, 0.5),
    'quad c40 above tau 0.8': _quad(0.3, 40.0, 2.0, 0.5, 0.8) + ['plant.duration=30.0'],
    'quad c40 below tau 0.5': _quad(0.3, 40.0, 2.0, 0.1, 0.5),
    'quad c150 tau 0.25': _quad(0.55, 150.0, -1.0, 0.15, 0.25),
    'quad c150 tau 0.45': _quad(0.55, 150.0, -1.0, 0.15, 0.45),
    'quad c80 below tau 0.3': _quad(0.7, 80.0, 0.5, 0.4, 0.3),
    'quad c80 below tau 0.6': _quad(0.7, 80.0, 0.5, 0.4, 0.6),
    'quad c20 above tau 1': _quad(0.4, 20.0, 1.0, 0.8, 1.0) + ['plant.duration=30.0'],
}


class Tracer:
    """A before_update hook that wraps the estimator's lag-test methods to log events."""

    def __init__(self, predictor=True):
        self.predictor = predictor
        self.t = 0.0
        self.est = None
        self.events = []           # (t, kind, info)
        self.rest = None

    def __call__(self, plant, est, t, y, theta, dither):
        self.t = t
        if self.est is None:
            self.est = est
            self._wrap(est)
        if self.rest is None and est.lag_test and est.lt_still >= est.lt_rest:
            self.rest = (t, np.array(est._pick(est.centre)).copy())

    def _wrap(self, est):
        choose, retell = est._lag_choose, est._lag_retell
        tracer = self

        def _choose(pos, y, a, own):
            best, scores, dof = choose(pos, y, a, own)
            g = int(np.argmin(scores[:est.lt_grid]))
            floor = max(scores.min(), 1e-300)
            z2 = (scores[own] - scores[g]) * dof / floor
            info = (float(est.cand_lags[g]), float(z2), float(est.cand_lags[own]))
            tracer.events.append((tracer.t, 'test', info))
            return best, scores, dof

        def _retell(y_bm, act, fits):
            retell(y_bm, act, fits)
            tracer.events.append((tracer.t, 'retell', float(np.atleast_1d(est.lags)[0])))

        est._lag_choose, est._lag_retell = _choose, _retell
        if not self.predictor:                     # the step from the lagged centre only
            est._lag_predict = lambda step, theta_hat: step


def trace(overrides, seed, predictor=True):
    """Return a dict of one run's events."""
    tr = Tracer(predictor)
    with np.errstate(all='ignore'):
        r = simulate(SCENARIO, seed=seed, overrides=overrides, before_update=tr)
    star = optimum_track(r)
    a = float(np.atleast_1d(r.params['controller']['dither_amplitude'] or [0.02])[0])
    st = settle_time(r.t, r.theta_hat, star[-1])
    inside = np.all(np.abs(r.theta_hat - star) <= 0.02 * np.abs(star), axis=1)
    band = float(r.t[np.argmax(inside)]) if inside.any() else None
    tests = [e for e in tr.events if e[1] == 'test']
    retells = [e for e in tr.events if e[1] == 'retell']
    n_before = len([e for e in tests if not retells or e[0] <= retells[0][0]])
    rest = None
    if tr.rest is not None:
        k = int(np.searchsorted(r.t, tr.rest[0]))
        rest = (tr.rest[0], float((r.theta_hat[k, 0] - star[k, 0]) / a))
    peak = float(np.max(np.abs(r.theta_hat[:, 0] - star[:, 0])) / a)
    last = r.t >= r.t[-1] - 0.25 * (r.t[-1] - r.t[0])
    cycle = float(np.max(np.ptp(r.theta_hat[last], axis=0)) / a)
    return {'seed': seed, 'settle': st, 'band': band, 'rest': rest, 'tests': tests,
            'n_before': n_before, 'retells': retells, 'peak': peak, 'cycle': cycle,
            'sign': float(np.sign(star[0, 0] - r.theta_hat[0, 0]))}


def fmt(x, spec='.2f'):
    return 'never' if x is None else format(x, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--first', type=int, default=1)
    ap.add_argument('--case', default=None)
    ap.add_argument('--taus', type=float, nargs='*', default=[])
    ap.add_argument('--set', action='append', default=[])
    ap.add_argument('--quiet', action='store_true', help='medians only')
    ap.add_argument('--own', nargs='*', default=None,
                    help='the OWN_CASES tuning cases (all, or those named)')
    ap.add_argument('--reversal', type=float, default=lagmod.LAG_TEST_REVERSAL,
                    help='LAG_TEST_REVERSAL (0: no test due at a reversal)')
    ap.add_argument('--guard', type=int, default=lagmod.LAG_TEST_GUARD,
                    help='LAG_TEST_GUARD (0: only an argmin at the grid end refused)')
    ap.add_argument('--no-predictor', action='store_true',
                    help='the step from the lagged centre after a retell too (as before)')
    ap.add_argument('--guard-rest', action='store_true',
                    help='LAG_TEST_GUARD_REST True: the guard for the tests at a rest too')
    args = ap.parse_args()
    lagmod.LAG_TEST_REVERSAL, lagmod.LAG_TEST_GUARD = args.reversal, args.guard
    lagmod.LAG_TEST_GUARD_REST = args.guard_rest
    runs = []
    if args.case:
        c = CASE_BY_NAME[args.case]
        runs.append((args.case, case_overrides(c, 'rls') + args.set))
    for tau in args.taus:
        runs.append((f'tau {tau}', [f'plant.tau={tau}'] + args.set))
    if args.own is not None:
        runs += [(k, v + args.set) for k, v in OWN_CASES.items() if not args.own or k in args.own]
    for name, ov in runs:
        print(f'== {name}: {ov}')
        settles, cycles = [], []
        for seed in range(args.first, args.first + args.seeds):
            d = trace(ov, seed, not args.no_predictor)
            settles.append(np.inf if d['settle'] is None else d['settle'])
            cycles.append(d['cycle'])
            t0 = d['tests'][0] if d['tests'] else None
            rest = d['rest']
            line = (f"seed {seed:2d} settle {fmt(d['settle']):>6} band {fmt(d['band']):>6}"
                    f" rest {fmt(rest and rest[0]):>5} err {fmt(rest and rest[1], '+.1f'):>5} a"
                    f" | test1 {fmt(t0 and t0[0]):>5} best {t0[2][0] if t0 else '-'}"
                    f" z2 {fmt(t0 and t0[2][1], '.0f')} #{d['n_before']}"
                    f" cyc {d['cycle']:.2f} | retell "
                    + ', '.join(f'{t:.2f}:{lag:.4g}' for t, _, lag in d['retells'][:6]))
            if not args.quiet:
                print(line, flush=True)
        print(f'   {name}: settle median {np.median(settles):.2f}, worst {np.max(settles):.2f};'
              f' cycle median {np.median(cycles):.3f}, worst {np.max(cycles):.3f} a', flush=True)


if __name__ == '__main__':
    main()

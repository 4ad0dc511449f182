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

``--reversal`` (a prototype, measured and not shipped): a test is also due on the first
sample where theta_hat reverses after a move (the centre's move over the last 0.2 s against
its move over the 0.2 s before, that move >= 1 dither amplitude and the return >= a quarter
of it) at the test's travel, so that a loop that never rests is tested.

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
from rlses_ros.core.rls_tracking_lag import LAG_TEST_TRAVEL  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from tracking import CASE_BY_NAME, overrides as case_overrides  # noqa: E402,I100

SCENARIO = os.path.join(ROOT, 'config', 'dynamic_rls.yaml')
#: --reversal: dither amplitudes of the move a reversal ends (an overshoot's return)
REVERSAL_MOVE = 1.0


class Tracer:
    """A before_update hook that wraps the estimator's lag-test methods to log events."""

    def __init__(self, predictor=True, reversal=False):
        self.predictor, self.reversal = predictor, reversal
        self.rev = False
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
        if self.reversal:
            due = est._lag_due

            def _due(moved):
                on, over = due(moved)
                return on | (tracer._reversed(est) and np.all(np.isfinite(est.lt_origin))
                             and tracer._travelled(est)), over
            est._lag_due = _due

    def _reversed(self, est):
        """
        Return True on the first sample where theta_hat reverses after a move (--reversal).

        The centre's move over the last LAG_TEST_REST s points against its move over the
        LAG_TEST_REST s before, that move >= REVERSAL_MOVE dither amplitudes, the return
        >= a quarter of it.
        """
        m, K, a = est.lt_rest, est.lt_memory, est._a
        head = est.lt_head - 1
        c, c1, c2 = (est.lt_cen[(head - j) % K] for j in (0, m, 2 * m))
        d1, d0 = (c - c1) / a, (c1 - c2) / a
        n0, n1 = np.sqrt(np.sum(d0 * d0)), np.sqrt(np.sum(d1 * d1))
        now = bool(np.sum(d0 * d1) < 0 and n0 >= REVERSAL_MOVE and n1 >= 0.25 * n0)
        fire, self.rev = now and not self.rev, now
        return fire

    @staticmethod
    def _travelled(est):
        """Return the lag test's travel condition (LAG_TEST_TRAVEL from the origin, held)."""
        c, a = est._pick(est.centre), est._a
        held = np.nanmax(np.sum(((est.lt_cen - c) / a) ** 2, axis=-1))
        d = (c - est.lt_origin) / a
        return bool(np.sqrt(min(np.sum(d * d), held)) >= LAG_TEST_TRAVEL)


def trace(overrides, seed, predictor=True, reversal=False):
    """Return a dict of one run's events."""
    tr = Tracer(predictor, reversal)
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
    ap.add_argument('--reversal', action='store_true',
                    help='prototype: a lag test due also where theta_hat reverses after a move')
    ap.add_argument('--no-predictor', action='store_true',
                    help='the step from the lagged centre after a retell too (as before)')
    args = ap.parse_args()
    runs = []
    if args.case:
        c = CASE_BY_NAME[args.case]
        runs.append((args.case, case_overrides(c, 'rls') + args.set))
    for tau in args.taus:
        runs.append((f'tau {tau}', [f'plant.tau={tau}'] + args.set))
    for name, ov in runs:
        print(f'== {name}: {ov}')
        settles, cycles = [], []
        for seed in range(args.first, args.first + args.seeds):
            d = trace(ov, seed, not args.no_predictor, args.reversal)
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

#!/usr/bin/env python3
"""
A curvature local along the path, learnt from the approach (issue 11, untold lag): a prototype.

Usage::

    .venv/bin/python benchmarks/local_curvature.py [--seeds 5] [--taus 0.02 0.1 0.3]
        [--width 1] [--lags L ...] [--poly 6] [--lag-z 3] [--retell] [--seed-fit]
        [--cubic] [...] [--told] [--off] [--trace SEED] [--set NODE.PARAM=VALUE]
    # the design measured last (docs/paper_reproduction.md, "a curvature from the approach"):
    .venv/bin/python benchmarks/local_curvature.py --seeds 20 --taus 0.02 0.1 0.3 1 --design

The dynamic study (config/dynamic_rls.yaml, told input_lags [0.1]) on the paper map behind a
lag tau it is not told, run offline through ``simulate(..., before_update=hook)``.  The hook
(:class:`LocalCurvature`) keeps a bounded buffer (``--memory`` s) of the long model's samples:
the lagged theta the model believes in (its centre plus its lagged dither) and y.  Once
theta_hat rests (``--rest`` s below the change test's REST_SPEED) at >= ``--travel`` dither
amplitudes from where the last fit was made (the start at first), it fits a quadratic to the
buffer by weighted least squares, the weights exp(-|delta|^2 / (2 width^2)) following each
sample's distance delta (dither units) from the model's current centre, not the path length.
Then the fit restarts (both twins, every lag model: level y_k, gradient 0, P0), so the path's
gradient data are dropped (the curvature oracle's restart, made deliberate), and the local
fit's curvature is held in the restarted models (their rows and columns of P zeroed).
Variants (each measured in the docs):

- ``--velocity``: regressors v and delta v (v the position's speed, dither units per s): a
  lag error dtau misplaces a sample by dtau v, which adds dtau (g + H delta)'v to y;
- ``--speed-lag S``: weights divided by 1 + (|v| S / width)^2 (a lag error up to S);
- ``--refit S``: refit the held curvature every S s at rest (no restart);
- ``--gate Z``: restart only if the local fit's gradient differs from the model's by a Wald
  z-score > Z (checked every 10 samples for 2 s of rest);
- ``--cubic``: cubic terms in the local fit (H at the centre, not at the data's centroid);
- ``--lags L ...``: the positions through each candidate lag (filters run from the start);
  the candidate with the least weighted misfit of the local fit is used, or with ``--poly D``
  the least misfit of one polynomial of total degree D in position over the whole buffer (a
  lag estimate from the approach: a wrong lag moves each sample by dtau v, so y stops being a
  function of position); ``--lag-z Z``: another lag than the model's own only if its misfit
  is smaller by Z^2 residual variances; ``--fit-told``: the plant's tau alone (an oracle);
- ``--retell``: at the restart every lag model gets the chosen lag (its filters at the
  candidate's state); ``--seed-fit``: the restarted models start from the local fit itself
  (level, gradient, curvature; P its covariance in the RLS's units) instead of holding H;
  ``--soft F``: its curvature as the restart's prior (covariance x F), not held;
- ``--recheck S`` (with the restart from the local fit): every S s at rest, a fresh local
  fit against the model's gradient (Wald, both covariances), a new restart above z = 3;
  ``--inflate F``: the restart's covariance from the local fit x F;
- ``--told``: the estimator told tau (input_lags [tau]); ``--off``: no hook;
- ``--design``: the design measured last, ``--lags`` :data:`GRID` ``--poly 6 --lag-z 3
  --retell --seed-fit --cubic --width 1.5``.

Seeds --first..; median / worst of the settle time (+-2 %, for good), the peak-to-peak of
theta_hat over the last quarter in dither amplitudes (a limit cycle), and the median ratio of
the first fit's curvature to the map's at the model's centre (H/H_true: the fit's bias).
Scalar plants (the bias column and the dynamic study); the fits themselves take any N.
"""

import argparse
import collections
import itertools
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from curvature_oracle import hessian  # noqa: E402,I100
from rlses_ros.analysis.metrics import settle_time  # noqa: E402,I100
from rlses_ros.core.rls_tracking import REST_SPEED  # noqa: E402
from rlses_ros.core.simulator import simulate  # noqa: E402
from tables import text_table  # noqa: E402,I100

#: candidate lags of ``--design``: 0 and a geometric grid (ratio 1.25) from 0.01 to 1.7 s
GRID = [0.0] + [float(f'{0.01 * 1.25 ** k:.4g}') for k in range(24)]


def rate_prior(est):
    """Give the level's rate (not in phi, so not in a local fit) its prior, uncorrelated."""
    r = est._rate
    est.x[..., r] = 0.0
    est.P[..., r, :] = 0.0
    est.P[..., :, r] = 0.0
    est.P[..., r, r] = est.P0[r, r]


class LocalCurvature:
    """The hook: buffer, rest after travel, kernel fit, restart with the curvature held."""

    def __init__(self, args, T, lags=None, own=None):
        self.args, self.T = args, T
        self.own = None                          # index of the model's own lag among lags
        if lags is not None and own is not None and args.lag_z > 0:
            lags = list(lags) + [own]
            self.own = len(lags) - 1
        self.rest_n = int(round(args.rest / T))
        self.buf = collections.deque(maxlen=int(round(args.memory / T)))   # (pos, y)
        self.lags = None if lags is None else np.asarray(lags, dtype=float)
        self.raw = collections.deque(maxlen=self.buf.maxlen)   # (positions (L, N), y)
        self.lx = self.ls = None                 # candidate lags' states: theta, dither
        self.pending = self.prev = self.origin = None
        self.still = 0
        self.fitted = False
        self.H = None                            # the held curvature (dither units), or None
        self.chosen = None
        self.log = []                            # (t, centre, H, g_loc, g_model, wald, act)
        # rest (s) after which a fit that did not act makes the centre the new origin
        self.agree = 2.0

    def period(self):
        """Return the samples between two fits while a fit is due (1: every sample)."""
        return 10 if self.args.gate > 0 else 1

    def decide(self, wald):
        """Return whether the fit just made restarts the models (``--gate``)."""
        return self.args.gate <= 0 or wald > self.args.gate ** 2

    def travelled(self, c, a):
        """Return the distance (dither amplitudes) of the centre c from the last fit's origin."""
        return float(np.sqrt(np.sum(((c - self.origin) / a) ** 2)))

    def dof(self, n):
        """Return the residual degrees of freedom of the lag test's fit of n samples."""
        return max(n - self.args.poly - 1, 1)

    def kernel_fit(self, est, pos, y, c):
        """Return (x, cov) of the weighted quadratic fit around c (dither units)."""
        args, a = self.args, est._a
        d = (pos - c) / a                                   # (K, N)
        w = np.exp(-0.5 * np.sum(d * d, axis=1) / args.width ** 2)
        phi = est.regressor(d)                              # (K, p)
        v = np.diff(pos, axis=0, prepend=pos[:1]) / (a * self.T)
        if args.cubic:                                      # local cubic: H at c, not at the
            i, j, k = np.array([(i, j, k) for i in range(est.n) for j in range(i, est.n)
                                for k in range(j, est.n)]).T       # data's centroid
            phi = np.concatenate([phi, d[:, i] * d[:, j] * d[:, k]], axis=1)
        if args.speed_lag > 0:                              # misplaced by up to |v| speed_lag
            w = w / (1.0 + np.sum(v * v, axis=1) * (args.speed_lag / args.width) ** 2)
        if args.velocity:                                   # dtau (g + H delta)'v
            dv = (d[:, :, None] * v[:, None, :]).reshape(len(d), -1)
            phi = np.concatenate([phi, v, dv], axis=1)
            w[0] = 0.0
        A = phi.T @ (w[:, None] * phi) + 1e-9 * np.eye(phi.shape[1])
        x = np.linalg.solve(A, phi.T @ (w * y))
        self.A = A
        r = y - phi @ x
        s2 = np.sum(w * r * r) / max(np.sum(w) - phi.shape[1], 1.0)
        return x, s2 * np.linalg.inv(A), np.sum(w * r * r) / np.sum(w)

    def fit(self, est, c):
        """Return (x, cov) of the local fit: the model's positions, or the best candidate lag."""
        if self.lags is None:
            pos = np.array([p for p, _ in self.buf])
            y = np.array([v for _, v in self.buf])
            return self.kernel_fit(est, pos, y, c)[:2]
        raw = list(self.raw)[:-1]                           # (this sample: not yet fitted)
        best = None
        y = np.array([v for _, v in raw])
        self.scores = np.zeros(self.lags.size)              # each lag's misfit (the profile)
        for j in range(self.lags.size):
            pos = np.array([p[j] for p, _ in raw])
            x, cov, score = self.kernel_fit(est, pos, y, self.lx[j] - self.ls[j])
            if self.args.poly:                              # the lag by a global polynomial
                V = monomials((pos - pos.mean(axis=0)) / (4.0 * est._a), self.args.poly)
                coef = np.linalg.lstsq(V, y, rcond=None)[0]
                score = float(np.mean((y - V @ coef) ** 2))
            self.scores[j] = score
            if j == self.own:
                mine = (x, cov, score, self.lags[j], self.A)
            if best is None or score < best[2]:
                best = (x, cov, score, self.lags[j], self.A)
        self.mine, self.n_fit = (mine if self.own is not None else None), len(y)
        if self.args.lag_z > 0 and self.own is not None:   # another lag only if its misfit
            dof = self.dof(len(y))                           # is significantly smaller
            if (mine[2] - best[2]) * len(y) / (best[2] * len(y) / dof) <= self.args.lag_z ** 2:
                best = mine
        self.chosen, self.A = best[3], best[4]
        return best[:2]

    def reseed(self, est, x, y, c):
        """Restart every model from the local fit x (level, g, H), retold the chosen lag."""
        self.origin, self.fitted = c.copy(), True
        est._restart(np.full((2, est.m), float(y)), np.ones(est.m, dtype=bool))
        if self.chosen is not None:
            self.retell(est)
            self.own = int(np.argmin(np.abs(self.lags - self.chosen)))
        p = est.p
        est.x[:, :, :] = x[:p]
        Pf = np.linalg.inv(self.A)[:p, :p] / est.w
        est.P[:, :, :, :] = 0.5 * (Pf + Pf.T)
        rate_prior(est)

    def retell(self, est):
        """Give every lag model the chosen lag, its filters at the candidate's state."""
        j = int(np.argmin(np.abs(self.lags - self.chosen)))
        lag = float(self.lags[j])
        est.lags = np.full(est.m, lag)
        est.lagged = est.lags > 0
        est.alpha = np.where(est.lagged, -np.expm1(-self.T / max(lag, 1e-12)), 0.0)
        est._derive()
        if lag > 0:
            est.lag_state[0, :, :] = self.before[0][j]
            est.lag_state[1, :, :] = self.before[1][j]

    def _candidates(self, theta, value):
        """Advance the candidate lags' filters by theta_k (states before theta_k acts)."""
        if self.lags is None:
            return None
        if self.lx is None:
            self.lx = np.broadcast_to(theta - value, (self.lags.size, theta.size)).copy()
            self.ls = np.zeros((self.lags.size, theta.size))
        lagged = (self.lags > 0)[:, None]
        now = np.where(lagged, self.lx, theta)
        alpha = np.where(self.lags > 0, -np.expm1(-self.T / np.maximum(self.lags, 1e-12)),
                         1.0)[:, None]
        self.before = (self.lx.copy(), self.ls.copy())     # (the estimator's timing)
        self.lx += alpha * (theta - self.lx)
        self.ls += alpha * (value - self.ls)
        return now

    def __call__(self, plant, est, t, y, theta, dither):
        """Record the last sample, detect rest after travel, refit, restart, hold."""
        args, n = self.args, est.n
        now = self._candidates(np.asarray(theta, float), np.asarray(dither.value, float))
        if now is not None:
            self.raw.append((now, float(y)))
        if self.pending is not None and np.all(np.isfinite(est.centre)):
            c = est.centre[est.selected].copy()             # sample k-1 as the model saw it
            self.buf.append((c + est._a * est.phi[est.selected, 1:1 + n], self.pending))
            if self.prev is not None:
                moved = float(np.sqrt(np.sum(((c - self.prev) / est._a) ** 2)))
                self.still = self.still + 1 if moved <= REST_SPEED * self.T else 0
            self.prev = c
            if self.origin is None:
                self.origin = c.copy()
            travel = self.travelled(c, est._a)
            due = self.still >= self.rest_n and (
                (self.still - self.rest_n) % self.period() == 0)
            if travel >= args.travel and due:
                x, cov = self.fit(est, c)
                g_model = est.x[0, est.selected, 1:1 + n].copy()
                dg = x[1:1 + n] - g_model
                wald = float(dg @ np.linalg.solve(cov[1:1 + n, 1:1 + n], dg))
                act = self.decide(wald)
                self.log.append((t, c, x[est._cols], x[1:1 + n], g_model, wald, act))
                if self.lags is not None and self.args.trace:
                    print('    lag chosen', self.chosen, 't', t)
                if act and args.recheck > 0:
                    self.reseed(est, x, y, c)
                elif act:
                    self.H = x[est._cols]
                    self.origin = c.copy()
                    est._restart(np.full((2, est.m), float(y)), np.ones(est.m, dtype=bool))
                    if args.retell and self.chosen is not None:
                        self.retell(est)
                    if args.seed_fit:                       # the local fit is the model:
                        p = est.p                           # level, g and H, its covariance
                        est.x[:, :, :] = x[:p]              # in the RLS's units (x cov =
                        Pf = np.linalg.inv(self.A)[:p, :p] / est.w * args.inflate
                        est.P[:, :, :, :] = 0.5 * (Pf + Pf.T)
                        rate_prior(est)
                        self.H = None
                    elif args.soft:                         # a prior, not held: mean H, its
                        cols = est._cols                    # covariance x soft
                        est.x[:, :, cols] = self.H
                        block = cov[np.ix_(cols, cols)] * args.soft
                        est.P[:, :, cols, :] = 0.0
                        est.P[:, :, :, cols] = 0.0
                        est.P[:, :, cols[:, None], cols[None, :]] = block
                        self.H = None
                elif self.still >= self.rest_n + self.agree / self.T:
                    self.origin = c.copy()                  # the model's gradient agrees
            elif self.H is not None and args.refit > 0 and self.still >= self.rest_n \
                    and self.still % int(round(args.refit / self.T)) == 0:
                self.H = self.fit(est, c)[0][est._cols]
            elif args.recheck > 0 and self.fitted and self.still >= self.rest_n \
                    and self.still % int(round(args.recheck / self.T)) == 0:
                x, cov = self.fit(est, c)                   # a fresh local fit at rest: the
                m = est.selected                            # model's gradient against it
                dg = x[1:1 + n] - est.x[0, m, 1:1 + n]
                Pg = est.P[0, m, 1:1 + n, 1:1 + n]
                C = cov[1:1 + n, 1:1 + n] + est.noise()[m] * est.w * Pg
                wald = float(dg @ np.linalg.solve(C, dg))
                act = wald > 9.0
                self.log.append((t, c, x[est._cols], x[1:1 + n], est.x[0, m, 1:1 + n].copy(),
                                 wald, act))
                if self.args.trace:
                    print('    recheck: lag chosen', self.chosen, 't', t, 'wald', wald)
                if act:
                    self.reseed(est, x, y, c)
        self.pending = float(y)
        if self.H is not None:
            cols = est._cols
            est.x[:, :, cols] = self.H
            est.P[:, :, cols, :] = 0.0
            est.P[:, :, :, cols] = 0.0
            est.P[:, :, cols, cols] = 1e-12


def run(tau, seed, args, cls=LocalCurvature):
    """Return (theta_hat (K, N), t, theta*, dither amplitude, the hook, the plant) of a run."""
    path = os.path.join(ROOT, 'config', 'dynamic_rls.yaml')
    # the estimator's own lag test off (lag_gate.py --core turns it on through args.extra)
    overrides = [f'plant.tau={tau}', 'estimator.lag_test=false'] + list(args.extra)
    overrides += [f'estimator.input_lags=[{tau}]'] if args.told else []
    overrides += ['plant.duration=30.0'] if tau >= 0.5 else []
    own = tau if args.told else 0.1                       # (config/dynamic_rls.yaml)
    hook = cls(args, 0.01, [tau] if args.fit_told else args.lags, own)
    seen = {}

    def before_update(plant, est, t, y, theta, dither):
        seen['plant'] = plant
        if not args.off:
            hook(plant, est, t, y, theta, dither)

    r = simulate(path, seed=seed, overrides=overrides, before_update=before_update)
    a = np.broadcast_to(np.asarray(r.params['controller']['dither_amplitude'], dtype=float),
                        (r.dimension,))
    return r.theta_hat, r.t, np.asarray(r.theta_star, dtype=float), a, hook, seen['plant']


def parser(doc=None):
    """Return the argument parser of the prototype's options (shared by its extensions)."""
    ap = argparse.ArgumentParser(description=(doc or __doc__).splitlines()[1])
    ap.add_argument('--seeds', type=int, default=5)
    ap.add_argument('--first', type=int, default=1)
    ap.add_argument('--taus', type=float, nargs='+', default=[0.02, 0.1, 0.3])
    ap.add_argument('--width', type=float, default=1.0, help='kernel width (dither amplitudes)')
    ap.add_argument('--memory', type=float, default=4.0, help='buffer (s)')
    ap.add_argument('--rest', type=float, default=0.2, help='rest before a fit (s)')
    ap.add_argument('--travel', type=float, default=2.0, help='(dither amplitudes)')
    ap.add_argument('--velocity', action='store_true')
    ap.add_argument('--speed-lag', type=float, default=0.0)
    ap.add_argument('--refit', type=float, default=0.0)
    ap.add_argument('--gate', type=float, default=0.0)
    ap.add_argument('--lags', type=float, nargs='+', default=None)
    ap.add_argument('--fit-told', action='store_true')
    ap.add_argument('--soft', type=float, default=0.0)
    ap.add_argument('--retell', action='store_true')
    ap.add_argument('--poly', type=int, default=0)
    ap.add_argument('--cubic', action='store_true')
    ap.add_argument('--seed-fit', action='store_true')
    ap.add_argument('--lag-z', type=float, default=0.0)
    ap.add_argument('--told', action='store_true')
    ap.add_argument('--off', action='store_true')
    ap.add_argument('--trace', type=int, default=0, help='print the fits of this seed')
    ap.add_argument('--set', dest='extra', action='append', default=[],
                    metavar='NODE.PARAM=VALUE', help='scenario override (repeatable)')
    ap.add_argument('--design', action='store_true')
    ap.add_argument('--recheck', type=float, default=0.0)
    ap.add_argument('--inflate', type=float, default=1.0)
    return ap


def design(args):
    """Set the options of ``--design`` in args."""
    args.lags, args.poly, args.lag_z, args.width = GRID, 6, 3.0, 1.5
    args.retell = args.seed_fit = args.cubic = True


def main():
    """Print the table."""
    args = parser().parse_args()
    if args.design:
        design(args)
    report(args)


def report(args, cls=LocalCurvature):
    """Run every tau and seed of args with the hook cls; print the table."""
    rows = []
    for tau in args.taus:
        settle, cycle, bias = [], [], []
        for seed in range(args.first, args.first + args.seeds):
            with np.errstate(all='ignore'):
                th, t, star, a, hook, plant = run(tau, seed, args, cls)
            st = settle_time(t, th, star)
            settle.append(np.inf if st is None else st)
            last = t >= t[-1] - 0.25 * (t[-1] - t[0])
            cycle.append(float(np.max(np.ptp(th[last], axis=0) / a)))
            for k, (tl, c, H, g, g_model, wald, act) in enumerate(hook.log):
                Ht = (hessian(plant, c) * np.outer(a, a))[hook_pairs(a.size)]
                if k == 0:
                    bias.append(float(H[0] / Ht[0]))
                if args.trace == seed:
                    print(f'  tau {tau} seed {seed} t {tl:.2f} centre {(c - star) / a} a '
                          f'H {H} true {Ht} g {g} model {g_model} wald {wald:.1f} {act}')
        if args.trace:
            print('  settle', settle)

        def fmt(v):
            return 'never' if np.isinf(v) else f'{v:.2f}'
        rows.append([f'{tau:g}', f'{fmt(np.median(settle))} / {fmt(np.max(settle))}',
                     f'{np.median(cycle):.3g} / {np.max(cycle):.3g}',
                     f'{np.median(bias):.2f}' if bias else '-',
                     ' '.join(fmt(s) for s in settle)])
    print(' '.join(sys.argv[1:]) or '(defaults)')
    print(text_table(['tau', 'settle (s)', 'limit_cycle (a)', 'H/H_true', 'per seed'], rows))


def monomials(u, degree):
    """Return every monomial of u (K, N) of total degree <= degree, as columns (K, q)."""
    cols = [np.ones(len(u))]
    for powers in itertools.product(range(degree + 1), repeat=u.shape[1]):
        if 0 < sum(powers) <= degree:
            cols.append(np.prod(u ** np.array(powers), axis=1))
    return np.stack(cols, axis=1)


def hook_pairs(n):
    """Return the index of the curvature coefficients (full Hessian, i <= j) in an N x N."""
    i, j = np.triu_indices(n)
    return i, j


if __name__ == '__main__':
    main()

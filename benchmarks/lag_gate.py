#!/usr/bin/env python3
"""
The local-curvature prototype with a gated restart (issue 11, untold lag): a prototype.

Usage::

    .venv/bin/python benchmarks/lag_gate.py [--seeds 5] [--taus 0.02 0.1 0.3]
        [--new-lag-only] [--retest S] [--window S] [--basin Z] [...]
        [every option of local_curvature.py]
    # the designs measured last (docs/paper_reproduction.md, "a gated restart"):
    .venv/bin/python benchmarks/lag_gate.py --seeds 20 --taus 0.02 0.1 0.3 1 --design2
    .venv/bin/python benchmarks/lag_gate.py --seeds 20 --taus 0.02 0.1 0.3 1 --design3
    # the core version (estimator lag_test: true, no hook), same table:
    .venv/bin/python benchmarks/lag_gate.py --seeds 10 --taus 0.02 0.1 0.3 --core

``benchmarks/local_curvature.py --design`` restarts every model from a local fit at the first
rest after the approach, whatever lag it chose.  Two failure modes of the dynamic study's own
case (tau 0.1, the model's lag 0.1) came from that: a wrong lag that passes the polynomial
lag test on a short, monotone approach, and a restart on the right lag from a local fit whose
small covariance locks in its error.  This hook (:class:`GatedCurvature`, a subclass of
``local_curvature.LocalCurvature``) adds:

- ``--new-lag-only``: restart only when the lag test chose a lag other than the model's own
  (the model's own lag then follows every restart), so a model whose lag the data confirm
  keeps its own fit;
- ``--then-design`` (with ``--new-lag-only``): the gate protects the told lag only; once a
  restart has taken another lag, every later fit restarts as in ``--design``;
- ``--retest S``: while theta_hat rests after travel, repeat the fit and the lag test every
  S s (the buffer grows with samples at rest, whose dither phase carries the lag), for up to
  ``--window`` s of rest (then the rest's centre becomes the new origin, as before);
- ``--basin Z``: another lag only if every lag whose misfit is within Z^2 residual variances
  of the best lies in one run of neighbouring grid lags around the best (the profile has
  one basin; a second basin within Z^2 means the approach did not tell the lag);
- ``--many``: the k-th test of one rest needs lag-z^2 + 2 ln k (the maximum of k chi-square
  variables with one degree of freedom grows as 2 ln k), so repeated tests do not add false
  lags;
- ``--vuong Z``: another lag only if Vuong's test for non-nested models prefers it at z > Z:
  sqrt(n) mean(d) / sd(d) with d the squared residuals of the model's own lag minus the
  chosen lag's, sample by sample (a misfit difference that a few samples carry, or that
  grows with n from a misfit both lags share, is not evidence);
- ``--span K``: another lag only if the lags within ``--basin`` (or ``--lag-z``) variances of
  the best are at most K neighbouring grid lags (the profile is narrow: the approach told
  the lag to within a factor 1.25^(K-1));
- ``--design2``: ``--design`` plus the options chosen on seeds 1..10 (:func:`design2`):
  ``--new-lag-only --then-design --retest 0.1 --window 2 --span 7`` and lag-z 4 (about 20
  tests in one rest: z^2 16 against 9 + 2 ln 20 = 15);
- ``--lag-dof``: the lag test's residual variance with n - q degrees of freedom, q the number
  of monomials of degree ``--poly`` in N variables (28 at N 2; n - poly - 1 before, right at
  N 1 only);
- ``--interior``: another lag only if the profile's minimum is an interior grid lag (a
  minimum at the grid's end, lag 0 or the largest, is not located: the profile cannot be
  seen to rise on both sides);
- ``--held``: a fit is due only after travel the buffer holds (the travel from the last
  fit's origin, counted at most as far as the buffer's centres lie from the current one): a
  creep at rest is not an approach, and a buffer of rest samples has no path to fit from;
- ``--curv-z Z`` / ``--slope Z`` / ``--then-gate Z`` (measured, not in a design): a restart
  that keeps the model's own lag only if the local fit's H is negative definite by Z se
  along its least curved eigenvector / its gradient rejects g = 0 / it rejects the model's
  gradient (chi^2_N at z-score Z);
- ``--design3``: ``--design2 --lag-dof --interior --held`` (:func:`design3`).
- ``--core``: no hook; the estimator's own lag test (``--set estimator.lag_test=true``,
  :mod:`rlses_ros.core.rls_tracking_lag`, the core version of ``--design3``).

The table is local_curvature.py's.
"""

import collections
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import local_curvature as lc  # noqa: E402,I100
from rlses_ros.core.rls_tracking import chi2_quantile  # noqa: E402,I100


class GatedCurvature(lc.LocalCurvature):
    """The local-curvature hook whose restart needs a lag the data tell apart from its own."""

    def __init__(self, args, T, lags=None, own=None):
        super().__init__(args, T, lags, own)
        self.grid = None if self.lags is None else len(lags)   # (the candidates' grid)
        self.agree = args.window
        self.retold = False                      # a lag other than the told one was taken
        self.centres = collections.deque(maxlen=self.buf.maxlen)   # the buffer's centres

    def period(self):
        """Return the samples between two fits at rest (``--retest``)."""
        return max(int(round(self.args.retest / self.T)), 1)

    def travelled(self, c, a):
        """Return the travel since the origin; ``--held``: only as far as the buffer holds it."""
        out = super().travelled(c, a)
        if self.args.held:
            self.centres.append(c)
            held = np.sqrt(np.max(np.sum(((np.array(self.centres) - c) / a) ** 2, axis=1)))
            out = min(out, float(held))
        return out

    def dof(self, n):
        """Return the lag test's residual degrees of freedom (``--lag-dof``: n - q)."""
        if not self.args.lag_dof:
            return super().dof(n)
        q = math.comb(self.dim + self.args.poly, self.args.poly)   # monomials of degree <= poly
        return max(n - q, 1)

    def decide(self, wald):
        """Restart only for a lag other than the model's own (``--new-lag-only``)."""
        if self.args.curv_z > 0 and self.own is not None \
                and self.chosen == self.lags[self.own] and not self.curved():
            return False                            # (a restart that keeps the lag: --curv-z)
        if self.args.new_lag_only and self.own is not None and not (
                self.args.then_design and self.retold):
            return self.chosen != self.lags[self.own]
        if self.args.slope > 0 and self.own is not None \
                and self.chosen == self.lags[self.own] and not self.sloped():
            return False                            # (a restart that keeps the lag: --slope)
        if self.args.then_gate > 0 and self.own is not None \
                and self.chosen == self.lags[self.own]:   # the lag kept: only if the local
            return wald > chi2_quantile(self.dim, self.args.then_gate)   # fit rejects g
        return super().decide(wald)

    def sloped(self):
        """Return whether the local fit's gradient rejects g = 0 (``--slope`` z, chi^2_N)."""
        x, cov, est = self.last
        g, C = x[1:1 + est.n], cov[1:1 + est.n, 1:1 + est.n]
        return float(g @ np.linalg.solve(C, g)) > chi2_quantile(est.n, self.args.slope)

    def curved(self):
        """
        Return whether the local fit's H is negative definite by ``--curv-z`` se.

        The restarted models step by Newton on the fit's H; along its least curved eigenvector
        v the curvature is lambda = v'Hv with se sqrt(J' C J), J = d lambda / d h (v_i^2 on
        the diagonal coefficients, 2 v_i v_j on the others), C the fit's covariance of h.
        """
        x, cov, est = self.last
        cols = est._cols
        H = np.zeros((est.n, est.n))
        H[est.pi, est.pj] = H[est.pj, est.pi] = x[cols]
        lam, V = np.linalg.eigh(H)
        v = V[:, -1]
        J = np.where(est.diag, 1.0, 2.0) * v[est.pi] * v[est.pj]
        se = float(np.sqrt(max(J @ cov[np.ix_(cols, cols)] @ J, 0.0)))
        self.curvature_z = -lam[-1] / se if se > 0 else np.inf
        return lam[-1] + self.args.curv_z * se < 0.0

    def fit(self, est, c):
        """Return the local fit of the chosen lag (kept for :meth:`curved`)."""
        x, cov = self.fit_gated(est, c)
        self.last = (x, cov, est)
        return x, cov

    def fit_gated(self, est, c):
        """Return the local fit of the chosen lag; the model's own unless one basin."""
        args = self.args
        z = args.lag_z
        if args.many and self.still >= self.rest_n:          # the k-th test of this rest:
            k = 1 + (self.still - self.rest_n) // self.period()     # z^2 + 2 ln k (the max
            args.lag_z = float(np.sqrt(z * z + 2.0 * np.log(k)))   # of k chi-square(1))
        self.dim = est.n
        try:
            out = super().fit(est, c)
        finally:
            args.lag_z = z
        if args.interior and self.own is not None and self.chosen != self.lags[self.own]:
            j = int(np.argmin(self.scores[:self.grid]))
            if j in (0, self.grid - 1):             # a minimum at the grid's end is not
                return self.keep_own()              # located: the lag is not told
        if (args.basin > 0 or args.span > 0) and self.own is not None \
                and self.chosen != self.lags[self.own]:
            s = self.scores[:self.grid]
            dof = self.dof(self.n_fit)
            z = args.basin if args.basin > 0 else args.lag_z
            inside = np.flatnonzero(s <= s.min() * (1.0 + z ** 2 / dof))
            run = inside[-1] - inside[0] + 1
            if run != inside.size or 0 < args.span < run:   # two basins, or too wide: the
                return self.keep_own()                      # lag is not told
        if args.vuong > 0 and self.own is not None and self.chosen != self.lags[self.own]:
            j = int(np.flatnonzero(self.lags == self.chosen)[0])
            d = self.residual(est, self.own) ** 2 - self.residual(est, j) ** 2
            if np.sqrt(d.size) * d.mean() <= args.vuong * d.std():   # (Vuong's test)
                return self.keep_own()
        return out

    def keep_own(self):
        """Take the model's own lag after all: return its local fit (x, cov)."""
        self.chosen, self.A = self.mine[3], self.mine[4]
        return self.mine[:2]

    def residual(self, est, j):
        """Return the residuals of the lag test's polynomial fit through candidate j."""
        raw = list(self.raw)[:-1]
        y = np.array([v for _, v in raw])
        pos = np.array([p[j] for p, _ in raw])
        V = lc.monomials((pos - pos.mean(axis=0)) / (4.0 * est._a), self.args.poly)
        return y - V @ np.linalg.lstsq(V, y, rcond=None)[0]

    def retell(self, est):
        """Give every lag model the chosen lag; it is the model's own from now on."""
        super().retell(est)
        self.retold = True
        if self.args.new_lag_only:
            self.own = int(np.argmin(np.abs(self.lags - self.chosen)))


def design2(args):
    """Set the options of ``--design2`` in args (``--design`` and the gate chosen)."""
    lc.design(args)
    args.new_lag_only = args.then_design = True
    args.retest, args.window, args.span, args.lag_z = 0.1, 2.0, 7, 4.0


def design3(args):
    """Set the options of ``--design3``: ``--design2 --lag-dof --interior --held``."""
    design2(args)
    args.lag_dof = args.interior = args.held = True


def main():
    """Print the table."""
    ap = lc.parser(__doc__)
    ap.add_argument('--new-lag-only', action='store_true')
    ap.add_argument('--retest', type=float, default=0.01, help='(s; 0.01: every sample)')
    ap.add_argument('--window', type=float, default=2.0, help='(s)')
    ap.add_argument('--basin', type=float, default=0.0)
    ap.add_argument('--span', type=int, default=0)
    ap.add_argument('--many', action='store_true')
    ap.add_argument('--vuong', type=float, default=0.0)
    ap.add_argument('--then-design', action='store_true')
    ap.add_argument('--design2', action='store_true')
    ap.add_argument('--lag-dof', action='store_true')
    ap.add_argument('--curv-z', type=float, default=0.0)
    ap.add_argument('--interior', action='store_true')
    ap.add_argument('--held', action='store_true')
    ap.add_argument('--then-gate', type=float, default=0.0)
    ap.add_argument('--slope', type=float, default=0.0)
    ap.add_argument('--design3', action='store_true')
    ap.add_argument('--core', action='store_true', help='the core lag test, no hook')
    ap.add_argument('--z', type=float, default=0.0, help='--lag-z after --design/--design2')
    args = ap.parse_args()
    if args.design:
        lc.design(args)
    if args.design2:
        design2(args)
    if args.design3:
        design3(args)
    if args.z > 0:
        args.lag_z = args.z
    if args.core:
        args.off = True
        args.extra.append('estimator.lag_test=true')
    lc.report(args, GatedCurvature)


if __name__ == '__main__':
    main()

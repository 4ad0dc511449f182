r"""
The refit at rest of the tracking RLS-ES (``rest_refit``): a landing's model local in position.

Why.  The long model learns its curvature H and gradient g from the path theta_hat travels
(a path sample 3 dither amplitudes from the centre carries about 600 times a dither sample's
information on H), so after an approach on a map that is not quadratic the fit at the
landing is the path's, not theta*'s: Newton steps with that H (5x too small on the paper
scalar map's flat side, 2x too large on its steep side) wander at rest or creep until the
change test restarts the fit (docs/paper_reproduction.md, "Other starts on the study maps").

What.  A ring buffer keeps the last :data:`REFIT_MEMORY` s of the positions the publishing
model saw (its centre plus its lagged dither) and y.  Once theta_hat rests (:data:`REFIT_REST`
s below the change test's rest speed) at >= :data:`REFIT_TRAVEL` dither amplitudes from the
origin (the start, then each refit's centre), counted at most as far as the buffer's centres
lie from the current one (a creep at rest that the buffer does not span is not an approach,
as the lag test counts it), every model and both twins restart from one fit of the buffer:
the quadratic model with the cubic terms by weighted least squares, the weights
:math:`\exp(-|\delta|^2/(2 w^2))` following each sample's distance delta (dither units) from
the current centre, w = :data:`~rlses_ros.core.rls_tracking_lag.LOCAL_WIDTH` (the fit of the
lag test, :func:`kernel_fit`): its coefficients, its covariance in the RLS's units, the
level's rate at its prior.  So the landing's g and H are those of the map around the landing,
from the path's samples near it and the rest's dither, whatever the path before.

Only where the path shows a map that is not quadratic (:func:`cubic_evidence`): the cubic
terms of one unweighted fit over the whole buffer must reduce its residual sum of squares by
more than sigma^2 times the chi^2 quantile (as many degrees of freedom as cubic terms) of
z = :data:`REFIT_Z`.  On a quadratic map the path-learnt model is exact and more precise than
any local fit (a quadratic N = 3, 20 dither amplitudes from the start: the refit's fit has
20 coefficients from 0.2 s of rest and a straight path, its curvature undetermined, and its
first step kicked theta_hat 3 dither amplitudes), so it is kept.  A gate on the local misfit
of the model or on a Wald test of its (g, H) against the fit does not separate the cases: the
model's error is a bias that its covariance does not carry, and 0.2 s of rest do not show it.

A detected change (the change test's restart, a jump restart, a lag retell) empties the
buffer and unsets the origin: its samples are of the map before the change, and a fit of
two maps misleads the gate (after a step of a quadratic map the buffer of both maps looks
cubic, so the gate let a refit drop the new map's data) and the fit (the paper scalar step:
the rest before the step outweighs the new approach).  The next approach is the new map's.

The start-up rule's bookkeeping follows the new covariance: it holds none of the prior's
information (``prior_share`` 0), so the rule's vague fit is the fit itself.  Left at 1 (the
share of a fresh start), the rule subtracted a curvature prior the fit never had, and the
scalar study settled in 13 s instead of 0.21 s (``benchmarks/far_start.py --share 1``): the
one earlier trial of this restart failed on that.  A refit is no detected change: it is
counted in ``refits``, not in ``restarts``.

One run or a batch: the buffer is written for every row at every sample; the fits, one per
approach, run row by row on the rows where one is due, in the code a single run runs.
"""

import numpy as np

from .rls_tracking_lag import _ring_put, held_travel, kernel_fit, set_row
from .rls_tracking_noise import chi2_quantile

__all__ = ['RestRefit', 'kernel_fit', 'REFIT_MEMORY', 'REFIT_REST', 'REFIT_TRAVEL']

#: s of samples the refit's buffer keeps (an approach and its first rest)
REFIT_MEMORY = 4.0
#: rest (s) before a refit: theta_hat has stopped, the approach's end is in the buffer
REFIT_REST = 0.2
#: travel (dither amplitudes) from the origin before a refit: an approach's worth of path
REFIT_TRAVEL = 2.0
#: s between two checks of a due refit while theta_hat rests
REFIT_PERIOD = 0.1
#: z-score of the refit's gate: the models restart only where the cubic terms of a fit over
#: the whole buffer reduce its residuals by more than sigma^2 x the chi^2 quantile of this z
#: (the path shows a map that is not quadratic, so a curvature learnt on it is biased)
REFIT_Z = 3.0


def cubic_evidence(model, cubic, pos, y, c, a):
    """
    Return the drop of one buffer fit's residual sum of squares that its cubic terms give.

    One unweighted fit over the whole buffer (pos (K, N), y (K,), around c (N,), a (N,)):
    on a quadratic map the drop is the noise's, sigma^2 chi^2 with as many degrees of
    freedom as cubic terms.
    """
    d = (pos - c) / a
    d = d / max(float(np.max(np.abs(d))), 1.0)                     # (conditioning)
    i, j, k = cubic
    quad = model.regressor(d)[:, :model.p - 1]                     # (the rate's column: 0)
    full = np.concatenate([quad, d[:, i] * d[:, j] * d[:, k]], axis=1)
    out = []
    for phi in (quad, full):
        coef = np.linalg.lstsq(phi, y, rcond=None)[0]
        r = y - phi @ coef
        out.append(float(r @ r))
    return out[0] - out[1]


def cubic_triples(n):
    """Return the index triples (3, q) i <= j <= k of the cubic terms of N components."""
    return np.array([(i, j, k) for i in range(n) for j in range(i, n)
                     for k in range(j, n)]).T


class RestRefit:
    """
    The refit at rest, a mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator`.

    It uses the model's ``centre``, ``phi``, ``x``, ``P``, ``P0``, ``w``, ``rest_motion``,
    ``_pick``, ``_restart`` and the StepRule's ``prior_share``.  With ``rest_refit`` False
    nothing of it runs.
    """

    _REST_STATE = ('rf_pos', 'rf_y', 'rf_cen', 'rf_head', 'rf_count', 'rf_still',
                   'rf_origin', 'refits')
    _REST_INT = ('rf_head', 'rf_count', 'rf_still', 'refits')

    def _rest_setup(self, rest_refit):
        """Set the refit's parameters."""
        self.rest_refit = bool(rest_refit)
        if not self.rest_refit:
            return
        T = self.sample_time
        self.rf_memory = max(int(round(REFIT_MEMORY / T)), 1)
        self.rf_rest = int(round(REFIT_REST / T))
        self.rf_period = max(int(round(REFIT_PERIOD / T)), 1)
        self.rf_cubic = cubic_triples(self.n)

    def _rest_key(self):
        """Return the refit's part of the batch layout (() when off)."""
        return ('rest_refit', self.rf_memory) if self.rest_refit else ()

    def _rest_reset(self):
        """Restore the refit's initial state (an empty buffer, no origin)."""
        self.refits = 0
        if not self.rest_refit:
            return
        K, n = self.rf_memory, self.n
        self.rf_pos = np.zeros((K, n))          # ring buffer: each sample's position
        self.rf_y = np.zeros(K)                 # ... its y
        self.rf_cen = np.full((K, n), np.nan)   # ... and the publishing model's centre
        self.rf_head, self.rf_count, self.rf_still = 0, 0, 0
        self.rf_origin = np.full(n, np.nan)

    def _rest_state(self):
        """Return the refit's state (copies; {} when off)."""
        if not self.rest_refit:
            return {}
        return {k: np.copy(getattr(self, k)) for k in self._REST_STATE}

    def _rest_set_state(self, state):
        """Continue the refit from :meth:`_rest_state` (fresh if the state has none)."""
        if not self.rest_refit or 'rf_pos' not in state \
                or np.shape(state['rf_pos']) != np.shape(self.rf_pos):
            return
        for key in self._REST_STATE:
            value = np.array(state[key])
            setattr(self, key, value if value.ndim else value.item())

    def _rest_arrays(self):
        """Return the names a batch stacks for the refit (() when off)."""
        return self._REST_STATE if self.rest_refit else ()

    def _rest_stacked(self):
        """Give a stacked estimator's refit counters their integer type."""
        if self.rest_refit:
            for name in self._REST_INT:
                setattr(self, name, getattr(self, name).astype(np.int64))

    def _rest_clear(self, clear):
        """Empty the buffer of the runs where ``clear`` (..) holds; their origin comes next."""
        if not self.rest_refit or not np.any(clear):
            return
        self.rf_count = np.where(clear, 0, self.rf_count)
        self.rf_cen = np.where(np.asarray(clear)[..., None, None], np.nan, self.rf_cen)
        self.rf_origin = np.where(np.asarray(clear)[..., None], np.nan, self.rf_origin)

    # -- per sample ----------------------------------------------------------------------------
    def _rest_refit(self, y, y_bm, moved, sig2):
        """Buffer sample k as the publishing model saw it; refit where a refit is due."""
        if not self.rest_refit:
            return
        n = self.n
        c = self._pick(self.centre)
        head = self.rf_head
        _ring_put(self.rf_pos, head, c + self._a * self._pick(self.phi)[..., 1:1 + n])
        _ring_put(self.rf_y, head, y)
        _ring_put(self.rf_cen, head, c)
        self.rf_head = (head + 1) % self.rf_memory
        self.rf_count = np.minimum(self.rf_count + 1, self.rf_memory)
        start = ~np.isfinite(self.rf_origin[..., 0])
        self.rf_origin = np.where(start[..., None], c, self.rf_origin)
        self.rf_still = np.where(self._pick(moved) <= self.rest_motion, self.rf_still + 1, 0)
        since = self.rf_still - self.rf_rest
        due = (since >= 0) & (since % self.rf_period == 0)
        if not np.any(due):
            return
        due = due & (held_travel(self.rf_cen, c, self.rf_origin, self._a) >= REFIT_TRAVEL)
        due = due & np.isfinite(self._pick(sig2))
        if np.any(due):
            self._rest_restart(y_bm, due, c, self._pick(sig2))

    def _rest_restart(self, y_bm, due, c, sig2):
        """Restart every model of the due rows from the fit of their buffer at centre c."""
        single = np.ndim(due) == 0
        fits = {}
        for i in ([None] if single else np.flatnonzero(due).tolist()):
            row = (lambda v: v) if single else (lambda v, i=i: v[i])
            set_row(self, i, 'rf_origin', row(c).copy())
            order = (row(self.rf_head) - row(self.rf_count)
                     + np.arange(row(self.rf_count))) % self.rf_memory   # oldest first
            pos, y = row(self.rf_pos)[order], row(self.rf_y)[order]
            evidence = cubic_evidence(self, self.rf_cubic, pos, y, row(c), row(self._a))
            fit = None
            if evidence > row(sig2) * chi2_quantile(self.rf_cubic.shape[1], REFIT_Z):
                fit = kernel_fit(self, self.rf_cubic, pos, y, row(c), row(self._a),
                                 row(self.w))
                g, H = self.unpack(fit[0])
                if not np.linalg.eigvalsh(H)[-1] < -np.sqrt(g @ g) / row(self.trust_radius):
                    fit = None                     # no maximum within the trust radius
            if fit is not None:
                fits[i] = fit
            elif not single:
                due[i] = False
        if not fits:
            return
        self._restart(y_bm, due[..., None] & np.ones(self.m, dtype=bool), detected=False)
        r = self._rate
        for i, (x, P) in fits.items():
            row = (lambda v: v) if i is None else (lambda v, i=i: v[i])
            x[r] = 0.0                                               # the rate at its prior
            P[r, :], P[:, r] = 0.0, 0.0
            P[r, r] = row(self.P0)[r, r]
            set_row(self, i, 'x', np.broadcast_to(x, (2, self.m, self.p)).copy())
            set_row(self, i, 'P', np.broadcast_to(P, (2, self.m, self.p, self.p)).copy())
            set_row(self, i, 'prior_share', np.zeros((2, self.m)))   # the fit holds no P0
        self.refits = self.refits + (1 if single else due.astype(np.int64))

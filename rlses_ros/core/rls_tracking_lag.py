r"""
The untold input lag of the tracking RLS-ES (``lag_test``): told by the approach, retold.

A dynamic plant's lag tau is told to the estimator (``input_lags``); told the wrong one, the
approach's samples are misplaced by the lag error times theta_hat's speed and the long
memory keeps the bias (docs/paper_reproduction.md, "Tracking", untold lag).  With
``lag_test`` on, the estimator also tests the lag on the data of its last
``lag_test_memory`` s:

1. *Candidates.*  Each candidate lag of ``lag_candidates`` and each told lag has its own pair
   of lag filters of theta and of the dither (as the lag models' ``lag_state``), advanced at
   every sample; a ring buffer keeps each sample's lagged position through every candidate
   and y.
2. *When a test is due* (:meth:`_lag_due`): once theta_hat rests (:data:`LAG_TEST_REST` s
   below the change test's rest speed) at >= :data:`LAG_TEST_TRAVEL` dither amplitudes from
   the origin (the start, then each test's centre), and then every :data:`LAG_TEST_PERIOD`
   s of the rest for :data:`LAG_TEST_WINDOW` s (the buffer gains rest samples, whose dither
   phase carries the lag; then the rest's centre becomes the origin).  The travel counts
   only as far as the buffer's centres lie from the current one: a slow creep at rest that
   the buffer does not span is not an approach, and a buffer of rest samples has no path to
   fit a curvature from (a retold model then restarted from a fit of undetermined curvature:
   the limit cycle of tau 0.5, docs/paper_reproduction.md, "the two held-out cycles").
   A test is also due, at the same travel, on the first sample where theta_hat reverses
   after a move (:meth:`_lag_reversed`): a loop that swings and never rests (a weak
   quadratic behind tau 0.5, a 20 a limit cycle) is tested at its turns.
3. *The lag test* (:meth:`_lag_choose`): through a wrong lag y stops being a function of the
   position, so each candidate's score is the mean squared residual of one polynomial of
   total degree :data:`LAG_TEST_DEGREE` in its positions over the buffer; the best
   candidate replaces the model's own lag only if its score is smaller by
   :data:`LAG_TEST_Z`\ ^2 residual variances (n - q degrees of freedom, q the polynomial's
   coefficients: 7 at N 1, 28 at N 2).
4. *The span gate* (:meth:`_lag_span`): and only if the best of ``lag_candidates`` is not
   the first or the last (a minimum at the grid's end is not located: the profile is not
   seen to rise on both sides; the ends are guards, so the lags that can be retold are the
   inner ones, 0.01-1.355 s by default) and the candidates within that margin of the best
   are one run of at most :data:`LAG_TEST_SPAN` neighbouring candidates (a flat or
   two-basin profile does not tell the lag); for a test due at a reversal, a run that does
   not reach the ends either (:data:`LAG_TEST_GUARD`: a best next to a guard as good as
   it is not located; a 1.355 s retold for 0.5 s drove the predictor into a 5.4 a cycle.
   Not at a rest, :data:`LAG_TEST_GUARD_REST`: there it slowed tau 1, whose lag lies
   next to the guard).
5. *The local fit* (:meth:`_local_fit`): the quadratic model with the cubic terms, fitted to
   the buffer through the chosen lag by weighted least squares, the weights
   exp(-|delta|^2 / (2 :data:`LOCAL_WIDTH`\ ^2)) following each sample's distance delta
   (dither units) from the candidate's centre (a curvature local in position, not along the
   path's length), its curvature pooled with a prior N(0, 100 x ``curvature_prior``)
   (:mod:`~rlses_ros.core.rls_tracking_pool`: a fit that leaves H undetermined, at a long
   lag's overshoot, restarts a model that steps along g instead of creeping).
6. *The restart and retell* (:meth:`_lag_retell`): where the chosen lag is not the model's
   own, or once a lag has been retold (from then on every test restarts), every model and
   both twins restart from the local fit (its coefficients, its covariance in the RLS's
   units, the level's rate at its prior) and every lag model gets the chosen lag, its
   filters at the candidate's state.  The models keep their centre (the told lag's): the
   next sample re-centres the fit by the move from there to the retold lag's centre, as
   the prototype measured (the fit kept at the candidate's centre instead: tau 0.02 seed 1
   settles in 4.57 s instead of 2.67 s, ``benchmarks/lag_gate.py --core``).
7. *The settle refit* (off: ``SETTLE_REFIT``, measured, not kept): once retold, a test also
   due, whatever the travel, on the sample a rest reaches the end of its window
   (:data:`LAG_TEST_REST` + :data:`LAG_TEST_WINDOW` s; once per rest), its fit pooled with
   the publishing model's curvature instead of the prior's (the module rls_tracking_pool):
   a landing biased by the quadratic model's misfit refitted there.

The choices and their measurements are those of ``benchmarks/lag_gate.py --design3``
(``--design2`` and the three checks above that traced its held-out limit cycles).  One
run or a batch: the per-sample work (filters, buffer) is vectorised over the batch; the
tests, rare, run row by row on the rows where one is due, in the code a single run runs.
At most N = 2 (the polynomial has C(N + 6, 6) coefficients: 7 at N 1, 28 at N 2, 84 at
N 3): for N > 2 the test is inactive (:attr:`lag_test` False; the told lags are used), so
that a scenario with ``lag_test: true`` runs on a plant of any dimension.
"""

import itertools

import numpy as np

from .errors import ParameterRangeError
from .filters import check_positive
from .rls_tracking_pool import pool_curvature, PRIOR_POOL, SETTLE_REFIT

__all__ = ['LagTest', 'LAG_GRID', 'MAX_LAG_TEST_DIMENSION', 'advance_lag_filters',
           'held_travel', 'kernel_fit', 'set_row']

#: default candidates: 0 and a geometric grid (ratio 1.25: neighbours' phase lags at the
#: dither differ less than the noise tells apart) from 0.01 to 1.7 s
LAG_GRID = tuple([0.0] + [float(f'{0.01 * 1.25 ** k:.4g}') for k in range(24)])
#: largest N with a lag test (its polynomial's coefficients grow as C(N + 6, 6))
MAX_LAG_TEST_DIMENSION = 2
#: rest (s) before a test: theta_hat has stopped, the approach is in the buffer
LAG_TEST_REST = 0.2
#: travel (dither amplitudes) from the origin before a test: an approach's worth of data
LAG_TEST_TRAVEL = 2.0
#: s between two tests of one rest: about 20 tests in a window
LAG_TEST_PERIOD = 0.1
#: s of rest over which the tests are repeated (tau 0.3's decisive evidence is the
#: overshoot's return, 1-2 s into the rest)
LAG_TEST_WINDOW = 2.0
#: degree of the lag test's polynomial in position (the map's shape over the approach)
LAG_TEST_DEGREE = 6
#: z of the lag test: about 20 tests in one rest, z^2 16 against 9 + 2 ln 20 = 15
LAG_TEST_Z = 4.0
#: neighbouring candidates within the margin at most (a factor 1.25^6 = 3.8 in the lag)
LAG_TEST_SPAN = 7
#: width (dither amplitudes) of the local fit's kernel
LOCAL_WIDTH = 1.5
#: scores below this share of y's variance are the fit's resolution (noise-free data)
RESOLUTION = 1e-20
#: dither amplitudes of the move a reversal ends (a test also due there; 0: off)
LAG_TEST_REVERSAL = 1.0
#: grid candidates at each end whose score must lie outside the near-best margin for a
#: retell at a reversal (the profile seen to rise on both sides); 0: only the argmin at an
#: end is refused
LAG_TEST_GUARD = 1
#: whether LAG_TEST_GUARD applies to the tests due at a rest too (False: at a reversal only)
LAG_TEST_GUARD_REST = False


def advance_lag_filters(state, lagged, alpha, theta, s):
    """
    Return (lag[theta]_k, lag[S]_k) (.., F, N) of F filter pairs, then advance them by theta_k.

    ``state`` (.., 2, F, N): each pair's lagged theta and lagged dither before theta_k acts,
    advanced in place; ``lagged``, ``alpha`` (.., F, 1): a pair not lagged passes theta_k and
    S_k.  The lag models' filters (``lag_state``) and the lag test's candidates run on it.
    """
    lx, ls = state[..., 0, :, :], state[..., 1, :, :]
    th, s_f = theta[..., None, :], s[..., None, :]
    xnow, snow = np.where(lagged, lx, th), np.where(lagged, ls, s_f)
    lx += alpha * (th - lx)                                           # (views of state)
    ls += alpha * (s_f - ls)
    return xnow, snow


def kernel_fit(model, cubic, pos, y, c, a, w):
    """
    Return (x (p,), P (p, p)) of the kernel-weighted local fit of one run's samples.

    ``model``: the estimator (its regressor and p), ``cubic`` (3, q): the index triples of
    the cubic terms, pos (K, N): the samples' positions, y (K,), c (N,): the centre, a (N,),
    w: the RLS's sample weight.  P is the fit's covariance in the RLS's units (x the noise
    variance is the coefficients' covariance).
    """
    p = model.p
    d = (pos - c) / a
    kernel = np.exp(-0.5 * np.sum(d * d, axis=1) / LOCAL_WIDTH ** 2)
    i, j, k = cubic
    phi = np.concatenate([model.regressor(d), d[:, i] * d[:, j] * d[:, k]], axis=1)
    A = phi.T @ (kernel[:, None] * phi) + 1e-9 * np.eye(phi.shape[1])
    level = np.mean(y)
    x = np.linalg.solve(A, phi.T @ (kernel * (y - level)))[:p]
    x[0] += level
    Pf = np.linalg.inv(A)[:p, :p] / w
    return x, 0.5 * (Pf + Pf.T)


def held_travel(centres, c, origin, a):
    """
    Return (..) the travel (dither amplitudes) from ``origin`` to the centre ``c`` (.., N).

    Counted at most as far as the ring buffer's centres ``centres`` (.., K, N; NaN where
    empty) lie from c: a slow creep that the buffer does not span is not an approach.
    """
    held = np.nanmax(np.sum(((centres - c[..., None, :]) / a[..., None, :]) ** 2, axis=-1),
                     axis=-1)
    d = (c - origin) / a
    return np.sqrt(np.minimum(np.sum(d * d, axis=-1), held))


def set_row(obj, i, name, value):
    """Set attribute name of obj's run i (None: the single run) to value."""
    if i is None:
        setattr(obj, name, value)
    else:
        getattr(obj, name)[i] = value


def _ring_put(ring, slot, value):
    """Write value into ring (.., K, ...) at slot (..) int: one slot per run of a batch."""
    if np.ndim(slot) == 0:
        ring[slot] = value
    else:
        ring[np.arange(np.size(slot)), slot] = value


def _powers(n, degree):
    """Return the exponents (q, N) of every monomial of total degree <= degree, 1 first."""
    rows = [p for p in itertools.product(range(degree + 1), repeat=n) if 0 < sum(p) <= degree]
    return np.array([(0,) * n] + rows, dtype=float)


class LagTest:
    """
    The lag test, a mixin of :class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator`.

    It uses the lag models' ``lags``, ``lagged``, ``alpha`` and ``lag_state``, the model's
    ``centre``, ``x``, ``P``, ``P0``, ``w``, ``regressor``, ``rest_motion``, ``_restart`` and
    ``_derive``.  With ``lag_test`` False nothing of it runs.
    """

    _LAG_PARAMS = ('cand_lags', 'cand_alpha', 'cand_lagged', 'told_lags')
    _LAG_STATE = ('cand_state', 'lt_pos', 'lt_y', 'lt_cen', 'lt_head', 'lt_count',
                  'lt_still', 'lt_origin', 'lt_own', 'lt_retold', 'lt_fresh', 'lt_rev')
    _LAG_INT = ('lt_head', 'lt_count', 'lt_still', 'lt_own')
    _LAG_BOOL = ('cand_lagged', 'lt_retold', 'lt_fresh', 'lt_rev')

    def _lag_setup(self, lag_test, candidates, memory):
        """Set the lag test's parameters (the told lags ``lags`` are set)."""
        self.lag_test = bool(lag_test) and self.n <= MAX_LAG_TEST_DIMENSION
        if not self.lag_test:
            return
        grid = np.atleast_1d(np.asarray(candidates, dtype=float))
        if grid.size < 3 or not np.all(np.isfinite(grid)) or np.any(grid < 0) \
                or np.any(np.diff(grid) <= 0):
            raise ParameterRangeError(
                f'lag_candidates: {grid.tolist()} is out of range: must be at least three '
                'entries (the two ends are guards), every entry >= 0, strictly increasing')
        T = self.sample_time
        self.lt_grid = grid.size                                    # L (the span's grid)
        self.told_lags = self.lags.copy()
        self.cand_lags = np.concatenate([grid, self.told_lags])     # C = L + M
        self.cand_lagged = self.cand_lags > 0
        safe = np.where(self.cand_lagged, self.cand_lags, 1.0)
        self.cand_alpha = np.where(self.cand_lagged, -np.expm1(-T / safe), 0.0)
        self.lt_memory = max(int(round(check_positive('lag_test_memory', memory) / T)), 1)
        self.lt_rest = int(round(LAG_TEST_REST / T))
        self.lt_period = max(int(round(LAG_TEST_PERIOD / T)), 1)
        self.lt_window = LAG_TEST_WINDOW / T
        self.lt_powers = _powers(self.n, LAG_TEST_DEGREE)
        n = self.n
        self.lt_cubic = np.array([(i, j, k) for i in range(n) for j in range(i, n)
                                  for k in range(j, n)]).T

    def _lag_key(self):
        """Return the lag test's part of the batch layout (() when off)."""
        if not self.lag_test:
            return ()
        return ('lag_test', tuple(self.cand_lags[:self.lt_grid].tolist()), self.lt_memory)

    def _lag_reset(self):
        """Restore the lag test's initial state and the told lags."""
        if not self.lag_test:
            return
        C, K, n = self.cand_lags.size, self.lt_memory, self.n
        self.lags = self.told_lags.copy()
        self.lagged = self.lags > 0
        self.alpha = self.cand_alpha[self.lt_grid:].copy()
        self._derive()
        self.cand_state = np.zeros((2, C, n))   # the candidates' lagged theta, lagged dither
        self.lt_pos = np.zeros((K, C, n))       # ring buffer: each sample's lagged positions
        self.lt_y = np.zeros(K)                 # ... and its y
        self.lt_cen = np.full((K, n), np.nan)   # ... and the publishing model's centre
        self.lt_head, self.lt_count, self.lt_still = 0, 0, 0
        self.lt_origin = np.full(n, np.nan)
        self.lt_own = -1                        # the model's own lag (-1: the selected told)
        self.lt_retold, self.lt_fresh, self.lt_rev = False, True, False

    def _lag_state(self):
        """Return the lag test's state (copies; {} when off), the retold lags with it."""
        if not self.lag_test:
            return {}
        out = {k: np.copy(getattr(self, k)) for k in self._LAG_STATE}
        out.update(lags=self.lags.copy(), alpha=self.alpha.copy(), told=self.told_lags.copy())
        return out

    def _lag_set_state(self, state):
        """
        Continue the lag test from :meth:`_lag_state` (fresh if the state has none).

        The retold lag is kept only if the state's told lags are this estimator's (a live
        change of ``input_lags`` tells the new ones).
        """
        if not self.lag_test:
            return
        if 'lt_pos' not in state or np.shape(state['lt_pos']) != np.shape(self.lt_pos):
            return
        for key in self._LAG_STATE:
            value = np.array(state[key])
            setattr(self, key, value if value.ndim else value.item())
        if np.array_equal(state['told'], self.told_lags):
            self.lags, self.alpha = np.array(state['lags']), np.array(state['alpha'])
            self.lagged = self.lags > 0
            self._derive()

    def _lag_stacked(self):
        """Give a stacked estimator's lag-test arrays their types (stack_like makes floats)."""
        if self.lag_test:
            for name in self._LAG_INT:
                setattr(self, name, getattr(self, name).astype(np.int64))
            for name in self._LAG_BOOL:
                setattr(self, name, getattr(self, name).astype(bool))

    def _lag_arrays(self):
        """Return the names a batch stacks for the lag test (() when off)."""
        return self._LAG_PARAMS + self._LAG_STATE if self.lag_test else ()

    # -- per sample (vectorised over a batch) -----------------------------------------------
    def _lag_advance(self, theta, s, y):
        """Advance the candidates' filters by theta_k, S_k; buffer their positions and y_k."""
        if not self.lag_test:
            return
        if np.any(self.lt_fresh):                                     # filters at rest
            init = np.stack([theta - s, np.zeros(np.shape(s))], axis=-2)[..., :, None, :]
            fresh = np.asarray(self.lt_fresh)[..., None, None, None]
            self.cand_state = np.where(fresh, init, self.cand_state)
            self.lt_fresh = np.zeros_like(self.lt_fresh) if np.ndim(self.lt_fresh) else False
        xnow, snow = advance_lag_filters(self.cand_state, self.cand_lagged[..., :, None],
                                         self.cand_alpha[..., :, None], theta, s)
        self.lt_centre = xnow - snow                                  # lag[theta_hat]_k
        head = self.lt_head
        _ring_put(self.lt_pos, head, xnow)
        _ring_put(self.lt_y, head, y)
        self.lt_head = (head + 1) % self.lt_memory
        self.lt_count = np.minimum(self.lt_count + 1, self.lt_memory)

    def _lag_due(self, moved):
        """
        Return (due, over) (..) bool: a test is due; its rest has lasted the window.

        A test is due where theta_hat has rested :data:`LAG_TEST_REST` s (``moved``, the
        publishing model's move of this sample, below the rest motion), every
        :data:`LAG_TEST_PERIOD` s from then on, at >= :data:`LAG_TEST_TRAVEL` dither
        amplitudes from the origin, counted at most as far as the buffer's centres lie from
        the current one (the travel the buffer holds).
        """
        c = self._pick(self.centre)
        start = ~np.isfinite(self.lt_origin[..., 0])
        still = np.where(self._pick(moved) <= self.rest_motion, self.lt_still + 1, 0)
        self.lt_still = np.where(start, self.lt_still, still)
        self.lt_origin = np.where(start[..., None], c, self.lt_origin)
        _ring_put(self.lt_cen, (self.lt_head - 1) % self.lt_memory, c)   # this sample's slot
        since = self.lt_still - self.lt_rest
        self.lt_turn = self._lag_reversed(c)              # (this sample's: the guard's mode)
        due = (since >= 0) & (since % self.lt_period == 0) | self.lt_turn
        if np.any(due):                                # the travel only where a test may be
            due = due & (held_travel(self.lt_cen, c, self.lt_origin, self._a)
                         >= LAG_TEST_TRAVEL)
        end = self.lt_rest + int(np.ceil(self.lt_window))      # the first sample of `over`
        self.lt_settle = (SETTLE_REFIT & np.asarray(self.lt_retold, dtype=bool)
                          & (self.lt_still == end) & ~due)
        return due | self.lt_settle, self.lt_still >= end

    def _lag_reversed(self, c):
        """
        Return (..) bool: True on the first sample where theta_hat reverses after a move.

        The centre's move over the last :data:`LAG_TEST_REST` s points against its move over
        the :data:`LAG_TEST_REST` s before, that move >= :data:`LAG_TEST_REVERSAL` dither
        amplitudes and the return >= a quarter of it: a loop that swings and never rests
        is tested at its turns.  (This sample's centre c is in the ring already.)
        """
        if not LAG_TEST_REVERSAL:
            return np.zeros(np.shape(self.lt_still), dtype=bool)
        m, K = self.lt_rest, self.lt_memory
        head = (np.asarray(self.lt_head) - 1) % K
        if np.ndim(head) == 0:
            c1, c2 = self.lt_cen[(head - m) % K], self.lt_cen[(head - 2 * m) % K]
        else:
            rows = np.arange(np.size(head))
            c1, c2 = self.lt_cen[rows, (head - m) % K], self.lt_cen[rows, (head - 2 * m) % K]
        d1, d0 = (c - c1) / self._a, (c1 - c2) / self._a
        n0, n1 = np.sqrt(np.sum(d0 * d0, axis=-1)), np.sqrt(np.sum(d1 * d1, axis=-1))
        with np.errstate(invalid='ignore'):
            now = (np.sum(d0 * d1, axis=-1) < 0) & (n0 >= LAG_TEST_REVERSAL) & (n1 >= 0.25 * n0)
        fire = now & ~np.asarray(self.lt_rev, dtype=bool)
        self.lt_rev = now
        return fire

    # -- the tests (row by row where one is due) --------------------------------------------
    def _lag_test(self, y_bm, moved):
        """Run the due tests; restart and retell where a test says so (after the change test)."""
        if not self.lag_test:
            return
        due, over = self._lag_due(moved)
        if not np.any(due):
            return
        single = np.ndim(due) == 0
        rows = [None] if single else np.flatnonzero(due).tolist()
        act = np.zeros(np.shape(due), dtype=bool)
        fits = {}
        centre = self._pick(self.centre)
        for i in rows:
            row = (lambda v: v) if single else (lambda v, i=i: v[i])
            order = (row(self.lt_head) - row(self.lt_count)
                     + np.arange(row(self.lt_count))) % self.lt_memory   # oldest first
            pos, y, a = row(self.lt_pos)[order], row(self.lt_y)[order], row(self._a)
            own = int(row(self.lt_own))
            own = self.lt_grid + int(row(self.selected)) if own < 0 else own
            lags = row(self.cand_lags)
            j, scores, dof = self._lag_choose(pos, y, a, own)
            if lags[j] != lags[own]:
                j = self._lag_span(scores, dof, j, own,
                                   LAG_TEST_GUARD_REST or bool(row(self.lt_turn)))
            if lags[j] != lags[own] or row(self.lt_retold):           # a new lag, or retold
                j = int(np.flatnonzero(lags == lags[j])[0])
                sel = int(row(self.selected))
                model = ((row(self.x)[0, sel], row(self.P)[0, sel])
                         if row(self.lt_settle) else None)
                fits[i] = (j, self._local_fit(pos[:, j, :], y, row(self.lt_centre)[j], a,
                                              row(self.w), row(self.P0), model))
                act[() if single else i] = True
                set_row(self, i, 'lt_origin', row(centre).copy())        # the test's centre
            elif row(over):                                           # the told lag holds:
                set_row(self, i, 'lt_origin', row(centre).copy())        # a new origin
        if fits:
            self._lag_retell(y_bm, act, fits)

    def _lag_choose(self, pos, y, a, own):
        """
        Return (the chosen candidate, the scores (C,), dof) of the lag test of one run.

        pos (K, C, N): the buffer's positions through each candidate, y (K,), a (N,), own:
        the model's own candidate.  The best candidate replaces own only if its score is
        smaller by z^2 residual variances.
        """
        yc = y - np.mean(y)
        scores = np.empty(pos.shape[1])
        for j in range(pos.shape[1]):
            p = pos[:, j, :]
            u = (p - p.mean(axis=0)) / (4.0 * a)
            V = np.prod(u[:, None, :] ** self.lt_powers[None, :, :], axis=2)
            coef = np.linalg.lstsq(V, yc, rcond=None)[0]
            scores[j] = np.mean((yc - V @ coef) ** 2)
        best = int(np.argmin(scores))
        dof = max(len(y) - len(self.lt_powers), 1)            # n - q
        floor = max(scores[best], RESOLUTION * np.mean(yc * yc))
        if (scores[own] - scores[best]) * len(y) / (floor * len(y) / dof) <= LAG_TEST_Z ** 2:
            best = own
        return best, scores, dof

    def _lag_span(self, scores, dof, chosen, own, guard=True):
        """Return chosen if the grid's best is inner and its near-best lags one narrow run."""
        s = scores[:self.lt_grid]
        if np.argmin(s) in (0, s.size - 1):             # a minimum at the grid's end: not
            return own                                  # located, the lag is not told
        inside = np.flatnonzero(s <= s.min() * (1.0 + LAG_TEST_Z ** 2 / dof))
        near_end = inside[0] < LAG_TEST_GUARD or inside[-1] >= s.size - LAG_TEST_GUARD
        if guard and LAG_TEST_GUARD and near_end:
            return own                                  # near-best at a guard: not located
        run = inside[-1] - inside[0] + 1
        if run != inside.size or LAG_TEST_SPAN < run:                 # two basins, too wide
            return own
        return chosen

    def _local_fit(self, pos, y, c, a, w, P0, model=None):
        """
        Return (x (p,), P (p, p)): the local fit (:func:`kernel_fit`), its curvature pooled.

        With the pooled prior H ~ N(0, PRIOR_POOL x P0's) (:mod:`rls_tracking_pool`), or
        at a settle refit with the publishing model's H (``model``: its long twin's x, P).
        """
        x, P = kernel_fit(self, self.lt_cubic, pos, y, c, a, w)
        h = self._cols
        if model is not None:
            return pool_curvature(x, P, h, model[0][h], model[1][np.ix_(h, h)])
        if not PRIOR_POOL:
            return x, P
        return pool_curvature(x, P, h, 0.0, PRIOR_POOL * P0[np.ix_(h, h)])

    def _lag_retell(self, y_bm, act, fits):
        """Restart every model of the acting rows from its local fit, retold its lag."""
        self._restart(y_bm, act[..., None] & np.ones(self.m, dtype=bool))
        r = self._rate
        for i, (j, (x, P)) in fits.items():
            row = (lambda v: v) if i is None else (lambda v, i=i: v[i])
            lag = row(self.cand_lags)[j]
            lagged = row(self.cand_lagged)[j]
            set_row(self, i, 'lags', np.full(self.m, lag))
            set_row(self, i, 'lagged', np.full(self.m, lagged))
            set_row(self, i, 'alpha', np.full(self.m, row(self.cand_alpha)[j]))
            if lagged:
                set_row(self, i, 'lag_state', np.broadcast_to(
                    row(self.cand_state)[:, j, None, :], (2, self.m, self.n)).copy())
            x = x.copy()
            x[r] = 0.0                                               # the rate at its prior
            P = P.copy()
            P[r, :], P[:, r] = 0.0, 0.0
            P[r, r] = row(self.P0)[r, r]
            set_row(self, i, 'x', np.broadcast_to(x, (2, self.m, self.p)).copy())
            set_row(self, i, 'P', np.broadcast_to(P, (2, self.m, self.p, self.p)).copy())
            set_row(self, i, 'lt_own', j)
            set_row(self, i, 'lt_retold', True)
        self._derive()

    def _lag_predict(self, step, theta_hat):
        """
        Return the step (theta units) from a lag-compensated centre where a lag was retold.

        The Newton step ``step`` is taken from the model's centre c = lag[theta_hat] (the
        point of its data), so theta_hat' = k step keeps moving until c, tau later, reaches
        the model's optimum c + step: with the lag in the loop the error decays at most at
        1 / (2 tau) and rings.  Where the data have told the lag (``lt_retold``), the step
        is taken from theta_hat instead, c + step - theta_hat (a Smith predictor with the
        retold lag): theta_hat goes to the model's optimum at the controller's rate.  Not
        before a retell: the told lag's model carries the approach's path bias, which the
        lagged law smooths (docs/paper_reproduction.md, "Tracking": the predictor step).
        """
        if not self.lag_test or not np.any(self.lt_retold):
            return step
        ahead = step + self._pick(self.centre) - theta_hat
        return np.where(np.asarray(self.lt_retold)[..., None], ahead, step)

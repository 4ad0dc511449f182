r"""
The tracking RLS-ES (``model: tracking``): local quadratic models that follow a changing plant.

What it estimates.  As :mod:`rlses_ros.core.rls_quadratic`, a local quadratic model of the
map around the current estimate, fitted by the paper's RLS (eqs. siso_static_rls1-3 /
11-31, sampled exactly), here in *dither units* (:math:`\delta_i = (\theta_i -
\hat\theta_i)/a_i`, coefficients :math:`g_i a_i`, :math:`H_{ij} a_i a_j`: every coefficient
in units of y, so the behaviour does not depend on the units of theta) and with the
quadratic regressors centred on their mean over the dither (:math:`\delta_i^2/2 - 1/4`):

.. math:: y \approx \bar c + g^T\delta + \sum_i H_{ii}(\delta_i^2/2 - 1/4)
          + \sum_{i<j} H_{ij}\delta_i\delta_j ,

so that the constant :math:`\bar c` (the mean output over the dither, the *level*) is
orthogonal to every other regressor while theta_hat rests: a change of the output level
cannot leak into g or H.

What it adds to the quadratic design, and why (docs/paper_reproduction.md, "Tracking"):

1. The level has its own memory and a rate r (a local linear trend, :mod:`~rlses_ros.core.
   rls_tracking_level`; ``level_memory``, ``rate_memory``), so a drift of y is followed
   without lag (not a false change at rest) while g and H keep their long memory; a prediction
   error above 5 sigma (and 5 times the recent errors' RMS) while theta_hat rests is taken
   for a step of the level (a *level jump*: the level's variance is reset, the short twin
   refits from there; at most one jump in 0.5 s), so a sensor offset is absorbed at once.
2. A prior that does not bias against large y*: the level's prior mean is the first sample
   y_0 (variance :data:`LEVEL_PRIOR`); the gradient starts at 0 with ``gradient_prior``, the
   curvature with the small ``curvature_prior`` (dither units, so the behaviour does not
   depend on the units of theta or y): the curvature is learnt from the path theta_hat
   travels, not from the weak curvature signal of the dither, which is what lets theta_hat
   approach an optimum at full speed.
3. Change detection with a fresh start: a twin RLS with a short memory (``short_forgetting``)
   runs on the same data; while theta_hat rests, a Wald test compares the two gradient
   estimates, :math:`W = \Delta g^T (\hat\sigma^2 w P^{(s)}_{gg})^{-1}\Delta g`; above the
   :math:`\chi^2_N` quantile of z-score ``change_threshold`` the plant has changed and both
   twins start afresh at the current point (level prior y_k, P = P0), so the old data stop
   pulling theta_hat back to the old optimum.  With ``jump_restart`` a level jump (1.) is
   taken for a change of the whole map and restarts them the same way at once.
4. No start-up kick (``start_significance`` kappa): until the data carry some curvature
   information (:meth:`start_rule`) the step is shrunk by :math:`\min(1, (|g|/(\kappa se))^4)`,
   near the start point with the g a vague curvature prior's fit carries, or its own step.
   Optional (off, they cost the approach): ``identify_periods`` dither periods of data before
   the first step; ``step_significance`` z0: a step of unknown curvature only while |g| > z0 se.
5. Dynamic plants: a bank of lag models (``input_lags``: y regressed on theta seen through
   :math:`1/(\tau_m s + 1)`, exact for a first-order input lag); the one with the smallest
   exponentially weighted squared prediction error (memory ``lag_selection_memory``)
   publishes.  One lag, the designer's, is the shipped setting (the prediction error does
   not single out the plant's lag at a slow dither: measured in the docs).  With
   ``lag_test`` the lag is also tested on the data and retold
   (:mod:`~rlses_ros.core.rls_tracking_lag`): every model restarts from a local fit through
   the retold lag, its curvature pooled with a weak prior (an undetermined H pinned near 0,
   so the model steps along g: :mod:`~rlses_ros.core.rls_tracking_pool`), and steps from
   theta_hat (a Smith predictor); a refit at the end of each rest after a retell is built
   but off (``SETTLE_REFIT``: it cost tau 0.3, measured in the docs).
6. Opt-in (``rest_refit``, off: measured in the docs, stop 25): after each approach on a map
   the path shows not to be quadratic, a restart from a fit local in position
   (:mod:`~rlses_ros.core.rls_tracking_rest`).

The noise level is a difference-based estimate over a fixed time
(:mod:`~rlses_ros.core.rls_tracking_noise`).

Per-step equations (model m of the lag bank, twin b = long / short; arrays of shape
(2, M, ...)):

.. math::

    x^{(m)}_k &= \mathrm{lag}_{\tau_m}[\theta]_k,\;
        s^{(m)}_k = \mathrm{lag}_{\tau_m}[S]_k
        && \text{(state before theta_k acts; } \tau_m = 0\text{: } \theta_k, S_k)\\
    c^{(m)}_k &= x^{(m)}_k - s^{(m)}_k, \quad d = (c_k - c_{k-1})/a,
        \quad \delta = s_k/a && \text{(centre, its move, the dither; dither units)}\\
    \hat h &\leftarrow A(d)\hat h, \quad P \leftarrow A(d) P A(d)^T e^{\gamma |d|}
        && \text{(re-centre exactly; forget by distance)}\\
    \phi &= [1, \delta, \delta_i^2/2 - 1/4, \delta_i\delta_j, 0], \quad F = I + T e_0 e_r^T
        && \text{(r: the level's rate)}\\
    \hat h &\leftarrow F\hat h, \quad \bar P = F P F^T/\lambda_b + q\,e_0 e_0^T + q_r e_r e_r^T,
        \; q = \frac{(T/\tau_c)^2}{w},\, q_r = \frac{T^2}{\tau_r^4 w},\,
        \lambda_b = e^{-\beta_b T} && \text{(trend; forgetting)}\\
    e &= y_k - \phi^T \hat h, \quad K = \bar P\phi/(1/w + \phi^T\bar P\phi)
        && \text{(eq. siso_static_rls31)}\\
    \hat h &\leftarrow \hat h + K e, \quad P \leftarrow \bar P - K\phi^T\bar P
        && \text{(eqs. siso_static_rls11, 21)}

then the noise estimate, the change test and the step of the selected model: the
safeguarded Newton step of :mod:`~rlses_ros.core.rls_quadratic` in dither units,
:math:`\Delta = V\,\mathrm{diag}(1/\max(-\lambda_i, |g|/R))\,V^T g` for :math:`H =
V\,\mathrm{diag}(\lambda)V^T`, published in theta units, :math:`a\circ\Delta` (so the
controller law :math:`\dot{\hat\theta} = k\cdot` output is unchanged).
"""

import numpy as np

from .errors import DimensionError, ParameterRangeError
from .filters import check_nonnegative, check_positive
from .limits import MAX_FULL_QUADRATIC_DIMENSION
from .rls_quadratic import HESSIANS, quadratic_layout
from .rls_tracking_change import _int, ChangeTest
from .rls_tracking_lag import advance_lag_filters, LAG_GRID, LagTest
from .rls_tracking_level import LevelTrend
from .rls_tracking_model import LocalQuadraticModel
from .rls_tracking_noise import chi2_quantile, NoiseEstimate
from .rls_tracking_rest import RestRefit
from .rls_tracking_step import StepRule
from .stacking import matvec, stack_like, vecdot

__all__ = ['TrackingRLSEstimator', 'chi2_quantile', 'LEVEL_PRIOR']

#: prior variance of the level (its prior mean is the first sample): vague
LEVEL_PRIOR = 1e6
#: theta_hat slower than this (dither amplitudes per second) is at rest for the change test
#: and the level jumps (a speed, so that "at rest" does not depend on the sample rate)
REST_SPEED = 5.0
#: time (s) spanned by the noise estimate's differences e_k - e_{k-m} (m >= 1): a slow misfit
#: enters them as at 100 Hz at any rate
NOISE_LAG = 0.01
#: samples a fit takes at its start point before theta_hat moves (the first step is 0); each
#: weighs at least START_TIME s of data, so the start point's pull on the curvature learnt
#: from the path does not shrink with T; the minimum data counts scale the same way
START_SAMPLES, START_TIME = 2, 0.01


class TrackingRLSEstimator(StepRule, NoiseEstimate, LevelTrend, LocalQuadraticModel, LagTest,
                           ChangeTest, RestRefit):
    """
    Local quadratic RLS models with a level of their own, change detection and lag models.

    Parameters
    ----------
    dimension : int
        N.
    sample_time : float
        T in s.
    forgetting, short_forgetting : float
        beta of the long model and of its short twin (1/s).
    level_memory, rate_memory : float
        Memories (s) of the output level and of its rate (0: the level forgets like the
        rest; no rate).
    gradient_prior, curvature_prior : float
        P0 of the gradient and of the curvature coefficients (dither units).
    hessian : str
        'full' or 'diagonal'.
    trust_radius : float
        R, cap on the step in dither amplitudes.
    distance_forgetting : float
        gamma per dither amplitude theta_hat moves.
    change_threshold : float
        z-score of the change test (0: no change detection).
    step_significance, start_significance : float
        z0: a step of unknown curvature only while the gradient is this significant (0: off);
        kappa of the start-up rule (0: off).
    identify_periods : int
        Dither periods of data before the first step and after a detected change.
    input_lags : list
        Time constants (s) of the lag models (0: static map).
    lag_selection_memory, noise_memory : float
        Memories (s) of the lag selection score and of the noise estimate.
    jump_restart : bool
        A level jump restarts the fit like a detected change (for plants whose whole map
        changes at once, e.g. the road under an ABS wheel); False: it moves the level only.
    lag_test, lag_candidates, lag_test_memory : bool, list, float
        The lag test (:mod:`~rlses_ros.core.rls_tracking_lag`), its candidate lags (s) and
        its buffer (s).
    rest_refit : bool
        After each approach, restart the models from a fit local in position
        (:mod:`~rlses_ros.core.rls_tracking_rest`).

    Stacked (:meth:`stack`, :mod:`rlses_ros.core.stacking`), every array below and every
    parameter gains a leading batch axis, and ``selected``, ``restarts``, ``level_jumps``
    become arrays per run: the change tests, level jumps, restarts and lag-model selections
    of the runs act through masks on their own rows, in the code a single run runs.

    Attributes
    ----------
    x, P : ndarray (2, M, p), (2, M, p, p)
        Coefficients and covariances: [long, short] twin x lag model.
    selected : int
        The lag model that publishes.
    restarts, refits : int
        Changes detected; refits at rest.

    """

    model = 'tracking'
    #: per-run parameters (a batch stacks them; runs of one layout may differ in every one)
    _PARAMS = ('lam', 'w', 'w_start', 'q_level', 'q_rate', 'P0', 'trust_radius', 'gamma',
               'w_threshold', 'z0', 'kappa', 'identify_periods', 'lags', 'lagged', 'alpha',
               'lam_sel', 'lam_n', 'jump_restart')

    def __init__(self, dimension, sample_time, *, forgetting=0.05, short_forgetting=2.0,
                 level_memory=0.2, rate_memory=0.3, gradient_prior=400.0, curvature_prior=0.16,
                 hessian='full', trust_radius=4.0, distance_forgetting=0.3,
                 change_threshold=5.0, step_significance=0.0, start_significance=3.5,
                 identify_periods=0, input_lags=(0.0,), lag_selection_memory=2.0,
                 noise_memory=5.0, jump_restart=False, lag_test=False,
                 lag_candidates=LAG_GRID, lag_test_memory=4.0, rest_refit=False):
        self.n = n = int(dimension)
        if self.n < 1:
            raise DimensionError('theta0: is empty: must have at least 1 entry')
        self.sample_time = T = check_positive('sample_time', sample_time)
        if hessian not in HESSIANS:
            raise ParameterRangeError(
                f"hessian: {hessian!r} is not allowed: must be 'full' or 'diagonal'")
        if hessian == 'full' and n > MAX_FULL_QUADRATIC_DIMENSION:
            raise ParameterRangeError(
                f"hessian: 'full' is not allowed with N = {n}: must be 'diagonal' for N > "
                f'{MAX_FULL_QUADRATIC_DIMENSION} (a full Hessian has '
                f'{1 + n + n * (n + 1) // 2} coefficients; each update costs their square)')
        self.hessian = hessian
        self.pairs = quadratic_layout(n, hessian)
        self.p = p = 1 + n + len(self.pairs) + 1     # level, g, H, the level's rate
        self.diag = np.array([i == j for i, j in self.pairs])
        self.pi = np.array([i for i, _ in self.pairs], dtype=int)
        self.pj = np.array([j for _, j in self.pairs], dtype=int)
        self._cols = 1 + n + np.arange(len(self.pairs))
        self._rate = 1 + n + len(self.pairs)
        beta = check_positive('forgetting', forgetting)
        beta_s = check_positive('short_forgetting', short_forgetting)
        self.lam = np.exp(-np.array([beta, beta_s]) * T)             # lambda_b = e^{-beta_b T}
        self.w = -np.expm1(-beta * T) / beta                         # sample weight w
        scale = max(1.0, START_TIME / T)  # samples per START_TIME
        self.w_start = self.w * scale                                # at the start point
        self.min_count = (2 + n + len(self.pairs)) * scale  # regressors + 1: before noise, tests
        self.min_weight = 3.0 * scale     # weight of the noise estimate before it is used
        self._level_setup(level_memory, rate_memory)
        prior = np.full(p, LEVEL_PRIOR)
        prior[1:1 + n] = check_positive('gradient_prior', gradient_prior)
        prior[self._cols] = check_positive('curvature_prior', curvature_prior)
        prior[self._rate] = self.rate_prior
        self.P0 = np.diag(prior)
        self.trust_radius = check_positive('trust_radius', trust_radius)
        self.gamma = check_nonnegative('distance_forgetting', distance_forgetting)
        self.change_threshold = float(change_threshold)
        self.w_threshold = chi2_quantile(n, self.change_threshold) if self.change_threshold \
            else np.inf
        self.z0 = float(step_significance)
        self.kappa = check_nonnegative('start_significance', start_significance)
        self.jump_restart = bool(jump_restart)
        self.identify_periods = int(identify_periods)
        lags = np.atleast_1d(np.asarray(input_lags, dtype=float))
        if lags.size < 1 or np.any(lags < 0) or not np.all(np.isfinite(lags)):
            raise ParameterRangeError(
                f'input_lags: {lags.tolist()} is out of range: every entry must be >= 0')
        self.lags = lags
        self.m = lags.size
        self.lagged = lags > 0
        safe = np.where(self.lagged, lags, 1.0)
        self.alpha = np.where(self.lagged, -np.expm1(-T / safe), 0.0)  # 1 - e^{-T/tau}
        self.lam_sel = np.exp(-T / check_positive('lag_selection_memory', lag_selection_memory))
        self.lam_n = np.exp(-T / check_positive('noise_memory', noise_memory))
        self.rest_motion = REST_SPEED * T  # dither amplitudes per step: theta_hat at rest
        self.jump_hold = 0.5 / T          # samples after a level jump before the next one
        self.noise_lag = max(1, int(round(NOISE_LAG / T)))   # m: e_k - e_{k-m}
        self._lag_setup(lag_test, lag_candidates, lag_test_memory)
        self._rest_setup(rest_refit)
        self._derive()
        self.reset()

    def _derive(self):
        """Set the parameters in the shapes the update broadcasts them in (batch: (B, 1..))."""
        batched = hasattr(self, 'batch')
        col = ((lambda v, k: np.reshape(v, np.shape(v) + (1,) * k)) if batched
               else (lambda v, k: v))
        self._rows = np.arange(self.batch) if batched else None
        self._w_m, self._inv_w_m = col(self.w, 1), col(1.0 / self.w, 1)        # (.., M)
        self._inv_w_start_m = col(1.0 / self.w_start, 1)
        self._q_bm = col(self.q_level, 2)                                        # (.., 2, M)
        self._q_rate_bm = col(self.q_rate, 2)
        self._p0_level_bm = col(self.P0[..., 0, 0], 2)
        self._P0_short = (self.P0 / self.lam[..., 1, None, None])[..., None, :, :]
        self._P0_bm = self.P0[..., None, None, :, :]
        self._lam_b = self.lam[..., :, None, None, None]
        self._gamma_m, self._thr_m = col(self.gamma, 1), col(self.w_threshold, 1)
        self._lam_sel_m, self._lam_n_m = col(self.lam_sel, 1), col(self.lam_n, 1)
        self._periods_n = col(2.0 * np.asarray(self.identify_periods, dtype=float), 1)
        self._alpha_m, self._lagged_m = self.alpha[..., :, None], self.lagged[..., :, None]
        self._significance = bool(np.any(self.z0 > 0))
        self._start = bool(np.any(self.kappa > 0))
        self._lam_2m = self.lam[..., :, None]                         # (.., 2, 1)
        self._p0_curv = np.diagonal(self.P0, axis1=-2, axis2=-1)[..., self._cols]
        self._jump_restart_m = col(np.asarray(self.jump_restart, dtype=bool), 1)

    # -- state --------------------------------------------------------------------------------
    def reset(self):
        """Restore the initial state (no data, the lag filters at rest)."""
        m, n, p = self.m, self.n, self.p
        self.x = np.zeros((2, m, p))
        self.P = np.broadcast_to(self.P0, (2, m, p, p)).copy()
        self.lag_state = np.zeros((2, m, n))         # lagged theta, lagged dither
        self.centre = np.full((m, n), np.nan)
        self.count = np.zeros(m)                     # samples since the (re)start
        self.noise_sums = np.zeros((3, m))           # sums of (e_k - e_{k-m})^2/2, 1, e_k^2
        self.e_prev = np.full((self.noise_lag, m), np.nan)   # e_{k-m} .. e_{k-1}
        self.score = np.zeros(m)
        self.half_periods = np.zeros((m, n))          # dither sign changes since the start
        self.last_sign = np.zeros(n)
        self.step = np.zeros(n)
        self.selected = 0
        self.restarts = 0
        self.level_jumps = 0
        self.since_jump = np.full(m, np.inf)          # samples since the last level jump
        self.prior_share, self.early = np.ones((2, m)), np.zeros((2, m))   # (StepRule)
        self.origin = np.full((m, n), np.nan)        # the first fit's start (StepRule)
        self.vague = np.zeros(2)                     # the vague fit's error sums (StepRule)
        self.phi = np.zeros((m, p))
        self._a = np.ones(n)
        self.first = True
        self._lag_reset()
        self._rest_reset()

    _STATE = ('x', 'P', 'lag_state', 'centre', 'count', 'noise_sums', 'e_prev', 'score',
              'half_periods', 'last_sign', 'since_jump', 'step', 'phi', 'prior_share', 'early',
              'origin', 'vague')

    def state(self):
        """Return every evolving array (copies), for a parameter change."""
        out = {k: getattr(self, k).copy() for k in self._STATE}
        out.update(selected=self.selected, restarts=self.restarts, first=self.first)
        return dict(out, **self._lag_state(), **self._rest_state())

    def set_state(self, state, covariance=True):
        """Continue from :meth:`state` of an estimator with the same layout."""
        if np.shape(state['x']) != self.x.shape:
            raise DimensionError('the model has another number of coefficients: starting afresh')
        P = self.P
        for key in self._STATE:
            setattr(self, key, np.array(state[key]))
        self.selected, self.restarts = state['selected'], state['restarts']
        self.first = state['first']
        self._lag_set_state(state)
        self._rest_set_state(state)
        if not covariance:
            self.P = P

    def batch_key(self):
        """Return the layout of this estimator (estimators of equal layout stack)."""
        return ('TrackingRLSEstimator', self.n, self.sample_time, self.hessian, self.m,
                self.first) + self._lag_key() + self._rest_key()

    @classmethod
    def stack(cls, estimators):
        """Return one estimator of B runs (equal :meth:`batch_key`): every row its own."""
        lag = estimators[0]._lag_arrays() + estimators[0]._rest_arrays()
        out = stack_like(estimators, arrays=cls._PARAMS + cls._STATE + ('_a',) + lag,
                         shared=('n', 'sample_time', 'hessian', 'm', 'first'))
        out.lagged = out.lagged.astype(bool)
        out._lag_stacked()
        out._rest_stacked()
        for name in ('selected', 'restarts', 'level_jumps'):
            out.__dict__[name] = np.array([getattr(e, name) for e in estimators], dtype=int)
        out._derive()
        return out

    def _pick(self, a):
        """Return the entries (..., M, ...) -> (...) of the publishing lag model of each run."""
        return a[self.selected] if self._rows is None else a[self._rows, self.selected]

    # -- interface ------------------------------------------------------------------------------
    @property
    def gradient(self):
        """Return the gradient estimate g (theta units) of the publishing model."""
        return self.unpack(self._pick(self.x[..., 0, :, :]))[0] / self._a

    @property
    def curvature(self):
        """Return the Hessian estimate H (theta units) of the publishing model."""
        a = self._a
        H = self.unpack(self._pick(self.x[..., 0, :, :]))[1]
        return H / (a[..., :, None] * a[..., None, :])

    @property
    def output(self):
        """Return the last step published (theta units)."""
        return self.step.copy()

    @property
    def covariance(self):
        """Return P of the publishing long model."""
        return self._pick(self.P[..., 0, :, :, :])

    @property
    def lag(self):
        """Return the time constant (s) of the publishing lag model."""
        lag = self._pick(self.lags)
        return float(lag) if np.ndim(lag) == 0 else lag

    def finite(self):
        """Return True if the coefficients and covariances are finite."""
        return bool(np.isfinite(self.x).all() and np.isfinite(self.P).all())

    def update(self, t, y, theta, dither):
        """Process step k: y_k, theta_k and its dither sample; return the output (theta units)."""
        theta = np.asarray(theta, dtype=float).reshape(np.shape(self.step))
        a = np.asarray(dither.amplitude, dtype=float)
        if (a <= 0).any():
            raise ParameterRangeError('dither_amplitude: every entry must be > 0 with model: '
                                      "'tracking' (the dither excites the local model)")
        self._a = a
        y = np.asarray(y, dtype=float)
        y_m, y_bm = y[..., None], y[..., None, None]                  # against (.., M), (.., 2, M)
        sign = np.sign(dither.unit)
        flips = (sign != 0) & (self.last_sign != 0) & (sign != self.last_sign)
        self.half_periods += flips[..., None, :]                      # zero crossings
        self.last_sign = np.where(sign != 0, sign, self.last_sign)
        s = dither.value
        self._lag_advance(theta, s, y)
        if self.first:
            self.lag_state[..., 0, :, :] = (theta - s)[..., None, :]  # lag filters at rest
        xnow, snow = advance_lag_filters(self.lag_state, self._lagged_m, self._alpha_m,
                                         theta, s)                    # lag[theta]_k, lag[S]_k
        centre = xnow - snow                                          # lag[theta_hat]_k
        a_m = a[..., None, :]
        moved = np.zeros(self.score.shape)
        if not self.first:
            d = (centre - self.centre) / a_m                          # move, dither units
            moved = np.sqrt(vecdot(d, d))
            shift = moved > 0
            if shift.any():
                A = self.shift_matrices(d)[..., None, :, :, :]        # (.., 1, M, p, p)
                x = matvec(A, self.x)                                 # h <- A h
                P = np.matmul(np.matmul(A, self.P), np.swapaxes(A, -1, -2))   # P <- A P A'
                P = P * np.exp(self._gamma_m * moved)[..., None, :, None, None]
                self.x = np.where(shift[..., None, :, None], x, self.x)   # models that stayed
                self.P = np.where(shift[..., None, :, None, None], P, self.P)   # keep theirs
        self.centre = centre
        self._forget_prior(moved)
        self.phi = phi = self.regressor(snow / a_m)
        if self.first:
            self.x[..., 0] = y_bm                                     # level prior: y_0
            self.first = False
        Pb = self._predict(moved)                                     # F, forget, walks
        phi_b = phi[..., None, :, :]
        e = y_bm - vecdot(self.x, phi_b)                              # e = y - phi'h
        sig_prev = self.noise()
        Pphi = matvec(Pb, phi_b)
        s_l = self._inv_w_m + vecdot(Pphi[..., 0, :, :], phi)
        usual = np.maximum(sig_prev * self._w_m * s_l, self.misfit())   # e^2 to expect
        jump = (np.isfinite(sig_prev) & (moved <= self.rest_motion) & (self.count > self.min_count)
                & (self.since_jump > self.jump_hold) & (e[..., 0, :] ** 2 > 25.0 * usual))
        self.since_jump = np.where(jump, 0.0, self.since_jump + 1.0)
        if jump.any():                                                # |e| > 5 sigma: let the
            Pb[..., 0, 0] = np.where(jump[..., None, :], Pb[..., 0, 0] + self._p0_level_bm,
                                     Pb[..., 0, 0])                   # level jump at once, and
            Pb[..., 1, :, :, :] = np.where(jump[..., None, None], self._P0_short,
                                           Pb[..., 1, :, :, :])       # the short twin refit
            self.x[..., 1, :, :] = np.where(jump[..., None], self.x[..., 0, :, :],
                                            self.x[..., 1, :, :])     # from here on
            self.level_jumps = _int(self.level_jumps + np.sum(jump, axis=-1))
            Pphi = matvec(Pb, phi_b)
        inv_w = np.where(self.count < START_SAMPLES, self._inv_w_start_m,
                         self._inv_w_m)[..., None, :]                 # 1/w (.., 1, M)
        K = Pphi / (inv_w + vecdot(Pphi, phi_b))[..., None]
        self.x = self.x + K * e[..., None]                            # h += K e
        P = Pb - K[..., :, None] * Pphi[..., None, :]                 # P -= K phi'P
        self.P = 0.5 * (P + np.swapaxes(P, -1, -2))
        self._early_noise(e[..., 0, :])
        self.count = self.count + 1.0
        self._noise(e[..., 0, :], sig_prev)
        self.score = self._lam_sel_m * self.score + e[..., 0, :] * e[..., 0, :]
        floor = (1e-6 * (1.0 + np.abs(y_m))) ** 2                     # resolution of the fit
        sig2 = np.maximum(self.noise(), floor)
        self._detect(y_bm, sig2, moved, jump & self._jump_restart_m)
        self.selected = _int(np.argmin(self.score, axis=-1))
        self._lag_test(y_bm, moved)
        self._rest_refit(y, y_bm, moved, sig2)
        self.step = self._lag_predict(self._step(sig2, 1e-12 * floor, y) * a, theta - s)
        return self.step.copy()

    def __repr__(self):
        return (f'TrackingRLSEstimator(n={self.n}, lags={np.asarray(self.lags).tolist()}, '
                f'selected={self.selected}, restarts={self.restarts})')

r"""
The rlses_ros RLS-ES design: a local quadratic model fitted by the paper's RLS.

The same RLS (eqs. siso_static_rls1-3 / 11-31, sampled exactly,
:class:`~rlses_ros.core.rls.RecursiveLeastSquares`) fits a local quadratic model of the
map around the current estimate :math:`\hat\theta_k = \theta_k - S(t_k)`,

.. math:: y \approx c + g^T \delta + \tfrac12 \delta^T H \delta, \qquad
          \delta = \theta - \hat\theta_k = S(t_k),

in theta units (g is the paper's :math:`h_\theta`; P0 is in the units of c, g and H).
The curvature H is what the paper's linear model (eq. lpm_filter_staticmap) lacks: without
it the gradient estimate of a forgetting window that spans a moving theta is a lagging
secant slope.  When theta_hat moves by d the parameters are re-expressed at the new centre
exactly (:meth:`RecursiveLeastSquares.transform`: :math:`c' = c + g^T d + \tfrac12 d^T H
d`, :math:`g' = g + H d`), so the RLS stays the exact weighted least-squares fit of all past
data; the old samples, far from the new centre, carry the curvature that the path of
theta_hat revealed.  ``distance_forgetting`` gamma inflates P by :math:`e^{\gamma |d/a|}`
per move (forgetting by distance, not only by time), so that the fit stays local on a map
that is not quadratic.  The constant c replaces the high-pass filter of eq. z,phi (y itself
is the regressand).  ``input_lag`` tau > 0 regresses y on theta seen through
:math:`1/(\tau s + 1)` (dynamic plants).

``output='newton'`` publishes the safeguarded Newton step :math:`-\hat H^{-1}\hat g`
(:meth:`QuadraticRLSEstimator.newton_step`) instead of the gradient: the controller (eq.
miso_controllaw, :math:`\dot{\hat\theta} = k\,\cdot`) then moves as
:math:`\dot{\hat\theta} = k(\theta^* - \hat\theta)` on a quadratic map whatever its
curvature, so one gain k (1/s) suits every map.  The step is computed in dither units,
floored and capped at R = ``trust_radius`` dither amplitudes and always uphill.

The dither comes with every sample (:class:`~rlses_ros.core.dither.DitherSample`, from the
controller that applied it): the estimator has no dither of its own.
"""

import numpy as np

from .errors import DimensionError, ParameterRangeError
from .filters import check_nonnegative, check_positive
from .limits import MAX_FULL_QUADRATIC_DIMENSION
from .rls import RecursiveLeastSquares
from .stacking import matvec, plain, stack_like, stacked, vecdot

__all__ = ['QuadraticRLSEstimator', 'OUTPUTS', 'HESSIANS', 'quadratic_layout']

#: what the estimator publishes: the gradient g (the paper) or the Newton step
OUTPUTS = ('gradient', 'newton')
#: curvature terms of the model: every pair (full) or the diagonal only
HESSIANS = ('full', 'diagonal')


def quadratic_layout(n, hessian):
    """Index pairs (i, j) of the curvature terms of the local quadratic model."""
    if hessian == 'diagonal':
        return [(i, i) for i in range(n)]
    return [(i, j) for i in range(n) for j in range(i, n)]


class QuadraticRLSEstimator:
    r"""
    Local quadratic model :math:`y \approx c + g^T\delta + \delta^T H\delta/2` fitted by RLS.

    Parameters
    ----------
    dimension : int
        N.
    sample_time : float
        T in s.
    forgetting : float
        beta in 1/s (memory at rest).
    initial_covariance : float
        P0 = p0 I for every coefficient (theta units).
    covariance_max : float or None
        Bound on tr(P)/n_par against wind-up (see :class:`RecursiveLeastSquares`).
    initial_gradient : list, optional
        g(0) in y per unit theta (default zeros).
    output : str
        'gradient' (publish g) or 'newton' (the safeguarded Newton step).
    hessian : str
        'full' or 'diagonal' curvature terms.
    trust_radius : float
        R, cap on the Newton step in dither amplitudes.
    distance_forgetting : float
        gamma, extra forgetting per dither amplitude that theta_hat moves.
    input_lag : float
        tau in s of the input lag 1/(tau s + 1) of a dynamic plant (0: static map).

    Attributes
    ----------
    rls : RecursiveLeastSquares
        The identifier; ``rls.x = [c, g, H terms]`` at the current centre.
    centre : ndarray or None
        theta_hat of the last sample (the model's centre).
    step : ndarray
        The last output (gradient or Newton step), theta units.

    """

    model = 'quadratic'

    def __init__(self, dimension, sample_time, *, forgetting=0.05, initial_covariance=1e6,
                 covariance_max=None, initial_gradient=None, output='newton', hessian='full',
                 trust_radius=4.0, distance_forgetting=0.3, input_lag=0.0):
        self.n = int(dimension)
        self.sample_time = check_positive('sample_time', sample_time)
        if output not in OUTPUTS:
            raise ParameterRangeError(
                f"output: {output!r} is not allowed: must be 'gradient' or 'newton'")
        if hessian not in HESSIANS:
            raise ParameterRangeError(
                f"hessian: {hessian!r} is not allowed: must be 'full' or 'diagonal'")
        if hessian == 'full' and self.n > MAX_FULL_QUADRATIC_DIMENSION:
            raise ParameterRangeError(
                f"hessian: 'full' is not allowed with N = {self.n}: must be 'diagonal' for N > "
                f'{MAX_FULL_QUADRATIC_DIMENSION} (a full Hessian has '
                f'{1 + self.n + self.n * (self.n + 1) // 2} coefficients; each update costs '
                'their square)')
        self.output_kind = output
        self.hessian = hessian
        self.trust_radius = check_positive('trust_radius', trust_radius)
        self.distance_forgetting = check_nonnegative('distance_forgetting', distance_forgetting)
        self.input_lag = lag = check_nonnegative('input_lag', input_lag)
        # dynamic plants: regress y on the input seen through the lag 1/(tau s + 1), exact ZOH
        self.lag_gain = -np.expm1(-sample_time / lag) if lag > 0 else 1.0
        self.pairs = quadratic_layout(self.n, hessian)
        self._rows = np.array([i for i, _ in self.pairs], dtype=np.intp)   # pair (i, j) of
        self._cols = np.array([j for _, j in self.pairs], dtype=np.intp)   # each H term, and
        self._half = np.where(self._rows == self._cols, 0.5, 1.0)          # its weight
        n_par = 1 + self.n + len(self.pairs)
        p0 = np.atleast_1d(np.asarray(initial_covariance, dtype=float))
        if p0.size != 1:
            raise DimensionError('initial_covariance: must be one number with model: '
                                 "'quadratic'")
        x0 = np.zeros(n_par)
        if initial_gradient is not None and len(np.atleast_1d(initial_gradient)):
            g0 = np.atleast_1d(np.asarray(initial_gradient, dtype=float))
            x0[1:1 + self.n] = np.broadcast_to(g0, (self.n,))
        self.rls = RecursiveLeastSquares(n_par, forgetting, float(p0[0]), sample_time,
                                         x0, covariance_max)
        self.reset()

    def reset(self):
        """Restore the initial state (no centre yet, the lag filter at rest)."""
        self.rls.reset()
        self.z = 0.0
        self.phi = np.zeros(self.rls.n)
        self.centre = None
        self.step = np.zeros(self.n)
        self.lagged = None          # (lagged theta, lagged dither) with input_lag > 0

    def state(self):
        """Return everything that evolves with the data (copies), for a parameter change."""
        copy = (lambda a: None if a is None else np.array(a))
        return {'rls': self.rls.state(), 'centre': copy(self.centre), 'step': self.step.copy(),
                'lagged': None if self.lagged is None else tuple(map(copy, self.lagged)),
                'z': self.z, 'phi': self.phi.copy()}

    def set_state(self, state, covariance=True):
        """
        Continue from :meth:`state` of an estimator with the same model layout.

        Raises DimensionError if the number of model coefficients differs (another
        ``hessian`` or dimension): such an estimator starts afresh.
        """
        if np.shape(state['rls']['x']) != self.rls.x.shape:
            raise DimensionError('the model has another number of coefficients: starting afresh')
        self.rls.set_state(state['rls'], covariance)
        self.centre, self.step = state['centre'], np.array(state['step'])
        self.lagged, self.z, self.phi = state['lagged'], state['z'], np.array(state['phi'])

    # -- the model -------------------------------------------------------------------------
    def unpack(self):
        """Return (g, H) of the quadratic model (theta units) at the current centre."""
        x = self.rls.x
        g = x[..., 1:1 + self.n]
        H = np.zeros(x.shape[:-1] + (self.n, self.n))
        terms = x[..., 1 + self.n:]
        H[..., self._rows, self._cols] = terms                       # H_ij = H_ji
        H[..., self._cols, self._rows] = terms
        return g, H

    def shift_matrix(self, d):
        r"""
        Return A with h' = A h for the centre moving by d (theta units).

        :math:`c' = c + g^T d + \tfrac12 d^T H d`, :math:`g'_i = g_i + (H d)_i`, H' = H.
        """
        n, npar = self.n, self.rls.n
        d = np.asarray(d, dtype=float)
        A = np.zeros(d.shape[:-1] + (npar, npar))
        A[..., np.arange(npar), np.arange(npar)] = 1.0
        A[..., 0, 1:1 + n] = d                                       # c' += g' d
        cols = 1 + n + np.arange(len(self.pairs))
        i, j = self._rows, self._cols
        A[..., 0, cols] = self._half * d[..., i] * d[..., j]         # c' += H_ii d_i^2 / 2,
        A[..., 1 + i, cols] = d[..., j]                              # (H_ij d_i d_j);
        off = i != j                                                 # g_i' += H_ij d_j,
        A[..., 1 + j[off], cols[off]] = d[..., i[off]]               # g_j' += H_ji d_i
        return A

    def regressor(self, delta):
        """Return the regressor phi = [1, delta, delta_i^2/2 | delta_i delta_j]."""
        quad = self._half * delta[..., self._rows] * delta[..., self._cols]   # d_i^2/2 | d_i d_j
        return np.concatenate((np.ones(delta.shape[:-1] + (1,)), delta, quad), axis=-1)

    def newton_step(self, g, H, a):
        r"""
        Return the safeguarded Newton step :math:`-\hat H^{-1}\hat g` in theta units.

        Computed in dither units (:math:`g_a = a\circ g`, :math:`H_a = H\circ aa^T`, so the
        step is scale free): along each eigenvector of :math:`H_a` the step is
        :math:`(V^T g_a)_i / \max(-\lambda_i, \|g_a\|/R)`.  A direction of clear negative
        curvature gets the Newton step; a direction whose curvature is not negative enough
        (a saddle, a convex region, or an estimate still unsure) gets a step of at most R
        dither amplitudes uphill, so the step is always uphill and never longer than
        R amplitudes (``trust_radius``: the model is trusted about as far as its data reach).
        """
        ga, Ha = g * a, H * (a[..., :, None] * a[..., None, :])    # dither units
        gn = np.sqrt(vecdot(ga, ga))
        idle = (gn == 0.0) | ~np.all(np.isfinite(Ha), axis=(-2, -1))
        if np.ndim(idle) == 0 and idle:
            return np.zeros(self.n)
        Ha = np.where(idle[..., None, None], 0.0, Ha)               # (rows left at rest)
        lam, V = np.linalg.eigh(Ha)                                  # H_a = V diag(lam) V'
        mag = np.maximum(-lam, (gn / self.trust_radius)[..., None])  # -lam, floored
        step = matvec(V, matvec(np.swapaxes(V, -1, -2), ga) / mag)   # uphill, |step| <= R
        return np.where(idle[..., None], 0.0, step * a)              # theta units

    @property
    def curvature(self):
        """Return the estimated Hessian H in theta units."""
        return self.unpack()[1]

    @property
    def gradient(self):
        """Return the current gradient estimate g (copy), in y per unit theta."""
        return self.unpack()[0].copy()

    @property
    def output(self):
        """Return what the controller integrates: the last gradient or Newton step."""
        return self.step.copy()

    @property
    def covariance(self):
        """Return the current RLS covariance P."""
        return self.rls.P

    def finite(self):
        """Return True if the estimate and every internal state are finite."""
        return bool(np.isfinite(self.rls.x).all() and np.isfinite(self.rls.P).all())

    def update(self, t, y, theta, dither):
        """
        Process step k: y_k, theta_k and the dither sample that theta_k carries.

        Return the output (the gradient, or with ``output='newton'`` the Newton step, in
        theta units).
        """
        theta = np.asarray(theta, dtype=float).reshape(np.shape(self.step))
        a = dither.amplitude
        if np.any(a <= 0):
            raise ParameterRangeError(
                "dither_amplitude: every entry must be > 0 with model: 'quadratic' "
                '(the dither excites the local model and sets its units)')
        s = dither.value
        if np.any(self.input_lag > 0):                               # x_k = lag[theta]_k (state
            if self.lagged is None:                                  # before theta_k acts)
                self.lagged = (theta - s, np.zeros_like(theta))      # start at rest
            x, xs = self.lagged
            self.lagged = (x + self.lag_gain * (theta - x), xs + self.lag_gain * (s - xs))
            theta, s = x, xs                                         # model y = q(lagged input)
        centre = theta - s                                           # theta_hat_k = theta - S
        if self.centre is not None:
            d = centre - self.centre
            moved = np.any(d != 0.0, axis=-1)
            if np.any(moved):
                rls = self.rls
                x, P = rls.x, rls.P
                rls.transform(self.shift_matrix(d))                  # re-centre at theta_hat_k
                if np.any(self.distance_forgetting > 0):             # forget by distance moved:
                    away = np.sqrt(vecdot(d / a, d / a))             # P <- P e^{gamma |d|/a}
                    rls.P = rls.P * np.exp(self.distance_forgetting * away)[..., None, None]
                if np.ndim(moved):                                   # rows that stayed keep
                    rls.x = np.where(moved[..., None], rls.x, x)     # their model
                    rls.P = np.where(moved[..., None, None], rls.P, P)
        self.centre = centre
        delta = theta - centre                                       # delta = S(t_k)
        self.phi = self.regressor(delta)
        self.z = plain(np.array(y, dtype=float))
        self.rls.update(self.z, self.phi)                            # RLS on y = c + g'd + ...
        g, H = self.unpack()
        self.step = self.newton_step(g, H, a) if self.output_kind == 'newton' else g
        return self.step.copy()

    def batch_key(self):
        """Return the layout of this estimator (estimators of equal layout stack)."""
        return ('QuadraticRLSEstimator', self.n, self.sample_time, self.output_kind,
                self.hessian, self.input_lag > 0, self.centre is None) + self.rls.batch_key()

    @classmethod
    def stack(cls, estimators):
        """Return one estimator of B runs: :mod:`rlses_ros.core.stacking`."""
        out = stack_like(estimators, arrays=('z', 'phi', 'step', 'trust_radius',
                                             'distance_forgetting', 'input_lag'),
                         shared=('sample_time', 'output_kind', 'hessian', 'pairs', 'centre',
                                 'lagged'), children=('rls',))
        out.lag_gain = stacked([e.lag_gain for e in estimators], 1)
        return out

    def __repr__(self):
        return (f'QuadraticRLSEstimator(n={self.n}, output={self.output_kind!r}, '
                f'gradient={self.gradient}, P_trace={np.trace(self.rls.P):.4g})')

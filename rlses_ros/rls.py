r"""
Recursive least squares with forgetting, and the paper's RLS gradient estimator.

Continuous-time RLS of the paper (scalar eqs. siso_static_rls1-3, vector eqs.
siso_static_rls11-31) for the parametric model :math:`z = h_\theta^T \phi`:

.. math::  \dot{\hat h}_\theta = P \epsilon \phi, \quad
           \dot P = \beta P - P \phi \phi^T P, \quad
           \epsilon = z - \hat h_\theta^T \phi .

This is the minimiser of the exponentially weighted cost
:math:`\int_0^t e^{-\beta(t-\tau)} (z - h^T\phi)^2 d\tau + e^{-\beta t}(h-h_0)^T P_0^{-1}(h-h_0)`.
For data held constant over each sample interval T the cost is a weighted sum, and its
exact minimiser is the discrete RLS below with forgetting factor
:math:`\lambda = e^{-\beta T}` and per-sample weight :math:`w = (1-\lambda)/\beta`
(-> T as beta -> 0).  So :class:`RecursiveLeastSquares` equals batch weighted least
squares with the same forgetting to rounding error (tested to 1e-9).  The scalar scheme is
the case N = 1 (then P is the paper's p).

Covariance wind-up: with forgetting and vanishing excitation (phi -> 0 near the optimum)
P grows like :math:`e^{\beta t}`.  ``covariance_max`` (optional) suspends forgetting in a
step where it would make :math:`\mathrm{tr}(P)/N` exceed the bound (bounded-gain forgetting,
Ioannou & Fidan, Adaptive Control Tutorial, sec. 3.7), so P stays bounded.
"""

import numpy as np

from .dither import Dither
from .errors import DimensionError, ParameterRangeError
from .filters import check_positive, HighPass

__all__ = ['RecursiveLeastSquares', 'RLSGradientEstimator']


def _as_covariance(initial_covariance, n):
    p0 = np.asarray(initial_covariance, dtype=float)
    if p0.ndim == 0:
        p0 = np.full(n, float(p0))
    if p0.ndim == 1:
        if p0.size == 1:
            p0 = np.full(n, p0[0])
        if p0.size != n:
            raise DimensionError(
                f'initial_covariance: has {p0.size} entries: must have 1 or {n} (the dimension)')
        if not np.all(np.isfinite(p0)) or np.any(p0 <= 0):
            raise ParameterRangeError(
                f'initial_covariance: {p0.tolist()} is out of range: every entry must be > 0')
        return np.diag(p0)
    if p0.shape != (n, n):
        raise DimensionError(f'initial_covariance: shape {p0.shape}: must be ({n}, {n})')
    if not np.all(np.isfinite(p0)) or np.any(np.linalg.eigvalsh(0.5 * (p0 + p0.T)) <= 0):
        raise ParameterRangeError('initial_covariance: must be symmetric positive definite')
    return p0.copy()


class RecursiveLeastSquares:
    """
    Exponentially weighted RLS, the exact sampled form of the paper's continuous RLS.

    Parameters
    ----------
    n : int
        Number of parameters (N >= 1).
    forgetting : float
        Forgetting factor beta in 1/s (> 0; the paper's beta).
    initial_covariance : float, (n,) or (n, n)
        P0 (the paper's p0 / P0), > 0.
    sample_time : float
        Sample time T in s.
    initial_estimate : array, optional
        h_0 (default zeros).
    covariance_max : float, optional
        Bound on tr(P)/N against wind-up (0 or None: no bound, the paper's law).

    Attributes
    ----------
    x : ndarray (n,)
        Current estimate.
    P : ndarray (n, n)
        Current covariance.

    """

    def __init__(self, n, forgetting, initial_covariance, sample_time,
                 initial_estimate=None, covariance_max=None):
        if int(n) < 1:
            raise DimensionError(f'dimension: {n!r} is out of range: must be >= 1')
        self.n = int(n)
        self.forgetting = check_positive('forgetting', forgetting)
        self.sample_time = check_positive('sample_time', sample_time)
        self.P0 = _as_covariance(initial_covariance, self.n)
        x0 = np.zeros(self.n) if initial_estimate is None else np.asarray(
            initial_estimate, dtype=float).reshape(-1)
        if x0.size == 1 and self.n > 1:
            x0 = np.full(self.n, x0[0])
        if x0.size != self.n:
            raise DimensionError(
                f'initial_gradient: has {x0.size} entries: must have {self.n} (the dimension)')
        if not np.all(np.isfinite(x0)):
            raise ParameterRangeError('initial_gradient: must be finite')
        self.x0 = x0
        if covariance_max is not None and float(covariance_max) != 0.0:
            self.covariance_max = check_positive('covariance_max', covariance_max)
        else:
            self.covariance_max = None
        self.lam = np.exp(-self.forgetting * self.sample_time)       # lambda = e^{-beta T}
        self.weight = -np.expm1(-self.forgetting * self.sample_time) / self.forgetting
        self.reset()

    def reset(self):
        """Restore the initial estimate and covariance."""
        self.x = self.x0.copy()
        self.P = self.P0.copy()
        self.forgetting_suspended = 0     # steps in which the wind-up bound acted

    def transform(self, A):
        r"""
        Change the parameter coordinates to :math:`h' = A h` (A invertible).

        The weighted least-squares cost is a quadratic in h, so in the new coordinates its
        minimiser is :math:`A\hat h` and its inverse Hessian :math:`A P A^T`: the estimator
        stays the exact batch weighted least-squares solution (used to re-centre the local
        quadratic model of :class:`RLSGradientEstimator` at the moving theta_hat).
        """
        A = np.asarray(A, dtype=float)
        self.x = A @ self.x                                          # h' = A h
        self.P = A @ self.P @ A.T                                    # P' = A P A'
        self.P = 0.5 * (self.P + self.P.T)                           # keep P symmetric

    def update(self, z, phi, extra_forgetting=0.0):
        r"""
        Process one sample (z_k, phi_k); return the new estimate.

        ``extra_forgetting`` (>= 0, default 0) discounts the past by a further factor
        :math:`e^{-\gamma_k}` in this step (time-varying forgetting: the estimate is still
        the exact weighted least-squares fit, with weights multiplied by that factor).
        """
        phi = np.asarray(phi, dtype=float).reshape(self.n)
        lam = self.lam * np.exp(-extra_forgetting) if extra_forgetting else self.lam
        P_bar = self.P / lam                                         # forgetting: P / lambda
        if self.covariance_max is not None and np.trace(P_bar) > self.covariance_max * self.n:
            P_bar = self.P                                           # wind-up guard: no forgetting
            self.forgetting_suspended += 1
        Pphi = P_bar @ phi
        gain = Pphi / (1.0 / self.weight + phi @ Pphi)               # K = P phi/(1/w + phi'P phi)
        eps = float(z) - self.x @ phi                                # eps = z - h' phi  (rls3/31)
        self.x = self.x + gain * eps                                 # h += K eps        (rls1/11)
        self.P = P_bar - np.outer(gain, Pphi)                        # P = P - K phi' P  (rls2/21)
        self.P = 0.5 * (self.P + self.P.T)                           # keep P symmetric
        return self.x

    def __repr__(self):
        return (f'RecursiveLeastSquares(n={self.n}, forgetting={self.forgetting}, '
                f'x={self.x}, trace_P={np.trace(self.P):.4g})')


def _quadratic_layout(n, hessian):
    """Index pairs (i, j) of the curvature terms of the local quadratic model."""
    if hessian == 'diagonal':
        return [(i, i) for i in range(n)]
    return [(i, j) for i in range(n) for j in range(i, n)]


class RLSGradientEstimator:
    r"""
    The paper's RLS gradient estimator :math:`\hat h_\theta` from samples of y and theta.

    ``model='linear'`` (the paper's scheme).  Regression (eq. z,phi):
    :math:`z = \frac{s}{s+\omega_l}[y]`,
    :math:`\phi = \frac{1}{s+\omega_l}[\dot\theta] = \frac{s}{s+\omega_l}[\theta]`, both with
    the same exact ZOH filter (:class:`~rlses_ros.filters.HighPass`), so that
    :math:`z = h_\theta^T\phi` holds exactly for a linear map.  ``regressor='difference'``
    uses eq. z_ydot instead, with backward differences :math:`z=\Delta y/T`,
    :math:`\phi=\Delta\theta/T`.

    ``model='quadratic'`` (the rlses_ros default design, see docs/paper_reproduction.md).
    The same RLS (eqs. siso_static_rls1-3 / 11-31, sampled exactly) fits a local quadratic
    model of the map around the current estimate :math:`\hat\theta_k = \theta_k - S(t_k)`,

    .. math:: y \approx c + g^T \delta + \tfrac12 \delta^T H \delta, \qquad
              \delta = \theta - \hat\theta_k = S(t_k),

    in theta units (g is the paper's :math:`h_\theta`; P0 is in the units of c, g and H).
    The curvature H is what the paper's linear model (eq. lpm_filter_staticmap) lacks:
    without it the gradient estimate of a forgetting window that spans a moving theta is a
    lagging secant slope, which is what makes the literal scheme overshoot.  When theta_hat
    moves by d the parameters are re-expressed at the new centre exactly
    (:meth:`RecursiveLeastSquares.transform`: :math:`c' = c + g^T d + \tfrac12 d^T H d`,
    :math:`g' = g + H d`), so the RLS stays the exact weighted least-squares fit of all past
    data; the old samples, far from the new centre, carry the curvature that the path of
    theta_hat revealed.  ``distance_forgetting`` gamma inflates P by :math:`e^{\gamma |d/a|}`
    per move (forgetting by distance, not only by time), so that the fit stays local on a
    map that is not quadratic.  The constant c replaces the high-pass filter of eq. z,phi
    (y itself is the regressand; no filter transient or lag).  ``input_lag`` tau > 0
    regresses y on theta seen through :math:`1/(\tau s + 1)` (dynamic plants).

    ``output='newton'`` publishes the safeguarded Newton step :math:`-\hat H^{-1}\hat g`
    (:meth:`_newton`) instead of the gradient: the controller (eq. miso_controllaw,
    :math:`\dot{\hat\theta} = k\,\cdot`) then moves as
    :math:`\dot{\hat\theta} = k(\theta^* - \hat\theta)` on a quadratic map whatever its
    curvature, so one gain k (1/s) suits every map.  The step is computed in dither units,
    floored and capped at R = ``trust_radius`` dither amplitudes and always uphill.

    Parameters
    ----------
    dimension : int
        N.
    sample_time : float
        T in s.
    forgetting : float
        beta in 1/s.
    initial_covariance : float or list
        P0 (quadratic model: one number for every coefficient, in theta units).
    filter_frequency : float
        omega_l of eq. z,phi (linear model only).
    covariance_max : float or None
        Bound on tr(P)/n_par against wind-up (see :class:`RecursiveLeastSquares`).
    initial_gradient : list, optional
        h_theta(0) (linear model; quadratic model: g(0) in y per unit theta).
    regressor : str
        'filtered' (eq. z,phi) or 'difference' (eq. z_ydot); linear model only.
    model : str
        'linear' (the paper) or 'quadratic'.
    output : str
        'gradient' (the paper: publish h_theta) or 'newton' (quadratic model only).
    hessian : str
        'full' or 'diagonal' curvature terms of the quadratic model.
    trust_radius : float
        R, cap on the Newton step in dither amplitudes.
    dither_amplitude, dither_frequency, dither_phase : list, optional
        The controller's dither S(t) (quadratic model: theta_hat = theta - S(t), and the
        units a_i).

    """

    def __init__(self, dimension, sample_time, forgetting=0.98, initial_covariance=1e3,
                 filter_frequency=1.0, covariance_max=None, initial_gradient=None,
                 regressor='filtered', model='linear', output='gradient', hessian='full',
                 trust_radius=10.0, dither_amplitude=None, dither_frequency=None,
                 dither_phase=None, distance_forgetting=0.0, input_lag=0.0):
        self.n = int(dimension)
        self.sample_time = check_positive('sample_time', sample_time)
        if regressor not in ('filtered', 'difference'):
            raise ParameterRangeError(
                f"regressor: {regressor!r} is not allowed: must be 'filtered' or 'difference'")
        if model not in ('linear', 'quadratic'):
            raise ParameterRangeError(
                f"model: {model!r} is not allowed: must be 'linear' or 'quadratic'")
        if output not in ('gradient', 'newton'):
            raise ParameterRangeError(
                f"output: {output!r} is not allowed: must be 'gradient' or 'newton'")
        if output == 'newton' and model != 'quadratic':
            raise ParameterRangeError(
                "output: 'newton' needs a curvature estimate: must be used with "
                "model: 'quadratic'")
        if hessian not in ('full', 'diagonal'):
            raise ParameterRangeError(
                f"hessian: {hessian!r} is not allowed: must be 'full' or 'diagonal'")
        self.regressor = regressor
        self.model = model
        self.output = output
        self.hessian = hessian
        self.trust_radius = check_positive('trust_radius', trust_radius)
        self.distance_forgetting = float(distance_forgetting)
        if not np.isfinite(self.distance_forgetting) or self.distance_forgetting < 0:
            raise ParameterRangeError(
                f'distance_forgetting: {distance_forgetting!r} is out of range: must be >= 0')
        self.filter_frequency = check_positive('filter_frequency', filter_frequency)
        self.dither = Dither(self.n, dither_amplitude, dither_frequency, dither_phase)
        lag = float(input_lag)
        if not np.isfinite(lag) or lag < 0:
            raise ParameterRangeError(f'input_lag: {input_lag!r} is out of range: must be >= 0')
        self.input_lag = lag
        # dynamic plants: regress y on the input seen through the lag 1/(tau s + 1), exact ZOH
        self.lag_gain = -np.expm1(-sample_time / lag) if lag > 0 else 1.0
        self.z_filter = HighPass(self.filter_frequency, sample_time, (), name='filter_frequency')
        self.phi_filter = HighPass(self.filter_frequency, sample_time, (self.n,),
                                   name='filter_frequency')
        if model == 'linear':
            self.pairs = []
            self.rls = RLSGradientEstimator._linear_rls(
                self.n, forgetting, initial_covariance, sample_time, initial_gradient,
                covariance_max)
        else:
            if np.any(self.dither.amplitude <= 0):
                raise ParameterRangeError(
                    "dither_amplitude: every entry must be > 0 with model: 'quadratic' "
                    '(the dither excites the local model and sets its units)')
            self.pairs = _quadratic_layout(self.n, hessian)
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

    @staticmethod
    def _linear_rls(n, forgetting, initial_covariance, sample_time, initial_gradient,
                    covariance_max):
        return RecursiveLeastSquares(n, forgetting, initial_covariance, sample_time,
                                     initial_gradient, covariance_max)

    def reset(self):
        """Restore the initial state; the filters start at the first sample (no transient)."""
        self.rls.reset()
        self._started = False
        self._prev = None
        self.z = 0.0
        self.phi = np.zeros(self.rls.n)
        self.centre = None
        self.step = np.zeros(self.n)
        self.lagged = None          # (lagged theta, lagged dither) with input_lag > 0

    # -- quadratic model ------------------------------------------------------------------
    def _unpack(self):
        """Return (g, H) of the quadratic model (theta units) at the current centre."""
        x = self.rls.x
        g = x[1:1 + self.n]
        H = np.zeros((self.n, self.n))
        for m, (i, j) in enumerate(self.pairs):
            H[i, j] = H[j, i] = x[1 + self.n + m]
        return g, H

    def _shift_matrix(self, d):
        r"""
        Return A with h' = A h for the centre moving by d (theta units).

        :math:`c' = c + g^T d + \tfrac12 d^T H d`, :math:`g'_i = g_i + (H d)_i`, H' = H.
        """
        n, npar = self.n, self.rls.n
        A = np.eye(npar)
        A[0, 1:1 + n] = d                                            # c' += g' d
        for m, (i, j) in enumerate(self.pairs):
            col = 1 + n + m
            if i == j:
                A[0, col] = 0.5 * d[i] * d[i]                        # c' += H_ii d_i^2 / 2
                A[1 + i, col] = d[i]                                 # g_i' += H_ii d_i
            else:
                A[0, col] = d[i] * d[j]                              # c' += H_ij d_i d_j
                A[1 + i, col] = d[j]                                 # g_i' += H_ij d_j
                A[1 + j, col] = d[i]                                 # g_j' += H_ji d_i
        return A

    def _regressor(self, delta):
        """Return the regressor phi = [1, delta, delta_i^2/2 | delta_i delta_j]."""
        quad = [0.5 * delta[i] * delta[i] if i == j else delta[i] * delta[j]
                for i, j in self.pairs]
        return np.concatenate(([1.0], delta, quad))

    def _newton(self, g, H):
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
        a = self.dither.amplitude
        ga, Ha = g * a, H * np.outer(a, a)                           # dither units
        gn = float(np.linalg.norm(ga))
        if gn == 0.0 or not np.all(np.isfinite(Ha)):
            return np.zeros(self.n)
        lam, V = np.linalg.eigh(Ha)                                  # H_a = V diag(lam) V'
        mag = np.maximum(-lam, gn / self.trust_radius)               # -lam, floored
        step = V @ ((V.T @ ga) / mag)                                # uphill, |step| <= R
        return step * a                                              # theta units

    @property
    def curvature(self):
        """Return the estimated Hessian in theta units (quadratic model; else None)."""
        if self.model != 'quadratic':
            return None
        _, H = self._unpack()
        return H

    @property
    def gradient(self):
        """Return the current gradient estimate (copy), in y per unit theta."""
        if self.model == 'linear':
            return self.rls.x.copy()
        g, _ = self._unpack()
        return g.copy()

    @property
    def covariance(self):
        """Return the current RLS covariance P."""
        return self.rls.P

    def _update_quadratic(self, t, y, theta):
        a = self.dither.amplitude
        dither = self.dither.value(t)
        if self.input_lag > 0:                                       # x_k = lag[theta]_k (state
            if self.lagged is None:                                  # before theta_k acts)
                self.lagged = (theta - dither, np.zeros(self.n))     # start at rest
            x, xs = self.lagged
            self.lagged = (x + self.lag_gain * (theta - x), xs + self.lag_gain * (dither - xs))
            theta, dither = x, xs                                    # model y = q(lagged input)
        centre = theta - dither                                      # theta_hat_k = theta - S
        if self.centre is not None:
            d = centre - self.centre
            if np.any(d != 0.0):
                self.rls.transform(self._shift_matrix(d))            # re-centre at theta_hat_k
                if self.distance_forgetting > 0:                     # forget by distance moved:
                    moved = float(np.linalg.norm(d / a))             # P <- P e^{gamma |d|/a}
                    self.rls.P = self.rls.P * np.exp(self.distance_forgetting * moved)
        self.centre = centre
        delta = theta - centre                                       # delta = S(t_k)
        self.phi = self._regressor(delta)
        self.z = float(y)
        self._started = True
        self.rls.update(self.z, self.phi)                            # RLS on y = c + g'd + ...
        g, H = self._unpack()
        self.step = self._newton(g, H) if self.output == 'newton' else g
        return self.step.copy()

    def update(self, t, y, theta):
        """
        Process the pair (y_k, theta_k) of step k; return the gradient estimate.

        With ``output='newton'`` the returned vector is the Newton step in theta units.
        """
        theta = np.asarray(theta, dtype=float).reshape(self.n)
        if self.model == 'quadratic':
            return self._update_quadratic(t, float(y), theta)
        if not self._started:
            # start the filters in steady state at the first sample: z_0 = 0, phi_0 = 0
            self.z_filter.reset(y)
            self.phi_filter.reset(theta)
            self._prev = (float(y), theta.copy())
            self._started = True
        if self.regressor == 'filtered':
            self.z = float(self.z_filter.update(y))                  # z = s/(s+wl) [y]
            self.phi = self.phi_filter.update(theta)                 # phi = s/(s+wl) [theta]
        else:
            y_prev, th_prev = self._prev
            self.z = (float(y) - y_prev) / self.sample_time          # z = dy/dt
            self.phi = (theta - th_prev) / self.sample_time          # phi = dtheta/dt
            self._prev = (float(y), theta.copy())
        return self.rls.update(self.z, self.phi).copy()

    def __repr__(self):
        return (f'RLSGradientEstimator(n={self.n}, model={self.model!r}, '
                f'gradient={self.gradient}, P_trace={np.trace(self.rls.P):.4g})')

r"""
Recursive least squares with forgetting: the identifier of both RLS gradient estimators.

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
the case N = 1 (then P is the paper's p).  The estimators built on it are
:class:`~rlses_ros.core.rls_linear.LinearRLSEstimator` (the paper's scheme) and
:class:`~rlses_ros.core.rls_quadratic.QuadraticRLSEstimator` (the rlses_ros design).

Covariance wind-up: with forgetting and vanishing excitation (phi -> 0 near the optimum)
P grows like :math:`e^{\beta t}`.  ``covariance_max`` (optional) suspends forgetting in a
step where it would make :math:`\mathrm{tr}(P)/N` exceed the bound (bounded-gain forgetting,
Ioannou & Fidan, Adaptive Control Tutorial, sec. 3.7), so P stays bounded.
"""

import numpy as np

from .errors import DimensionError, ParameterRangeError
from .filters import check_positive
from .stacking import count, matvec, stack_like, stacked, vecdot

__all__ = ['RecursiveLeastSquares']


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

    def state(self):
        """Return the estimate and covariance (copies) and the wind-up counter."""
        return {'x': self.x.copy(), 'P': self.P.copy(),
                'forgetting_suspended': self.forgetting_suspended}

    def set_state(self, state, covariance=True):
        """Restore :meth:`state`; ``covariance=False`` keeps this object's own P (P0)."""
        self.x = np.array(state['x'], dtype=float)
        if covariance:
            self.P = np.array(state['P'], dtype=float)
        self.forgetting_suspended = state['forgetting_suspended']

    def transform(self, A):
        r"""
        Change the parameter coordinates to :math:`h' = A h` (A invertible).

        The weighted least-squares cost is a quadratic in h, so in the new coordinates its
        minimiser is :math:`A\hat h` and its inverse Hessian :math:`A P A^T`: the estimator
        stays the exact batch weighted least-squares solution (used to re-centre the local
        quadratic model of :class:`~rlses_ros.core.rls_quadratic.QuadraticRLSEstimator` at the
        moving theta_hat).
        """
        A = np.asarray(A, dtype=float)
        self.x = matvec(A, self.x)                                   # h' = A h
        self.P = A @ self.P @ np.swapaxes(A, -1, -2)                 # P' = A P A'
        self.P = 0.5 * (self.P + np.swapaxes(self.P, -1, -2))        # keep P symmetric

    def update(self, z, phi, extra_forgetting=0.0):
        r"""
        Process one sample (z_k, phi_k); return the new estimate.

        ``extra_forgetting`` (>= 0, default 0) discounts the past by a further factor
        :math:`e^{-\gamma_k}` in this step (time-varying forgetting: the estimate is still
        the exact weighted least-squares fit, with weights multiplied by that factor).
        """
        phi = np.asarray(phi, dtype=float).reshape(self.x.shape)
        lam = self.lam * np.exp(-extra_forgetting) if np.any(extra_forgetting) else self.lam
        lam = np.asarray(lam)[..., None, None]
        P_bar = self.P / lam                                         # forgetting: P / lambda
        if self.covariance_max is not None:
            over = np.trace(P_bar, axis1=-2, axis2=-1) > self.covariance_max * self.n
            if np.any(over):                                         # wind-up guard:
                P_bar = np.where(over[..., None, None], self.P, P_bar)   # no forgetting
                self.forgetting_suspended = count(self.forgetting_suspended, over[..., None])
        Pphi = matvec(P_bar, phi)
        gain = Pphi / (1.0 / self.weight + vecdot(phi, Pphi))[..., None]  # K = P phi/(1/w +
        eps = z - vecdot(self.x, phi)                                # phi'P phi); eps = z - h'phi
        self.x = self.x + gain * eps[..., None]                      # h += K eps        (rls1/11)
        self.P = P_bar - gain[..., :, None] * Pphi[..., None, :]     # P = P - K phi' P  (rls2/21)
        self.P = 0.5 * (self.P + np.swapaxes(self.P, -1, -2))        # keep P symmetric
        return self.x

    def batch_key(self):
        """Return the layout of this RLS (estimators of equal layout stack)."""
        return ('RecursiveLeastSquares', self.n, self.sample_time, self.covariance_max is None)

    @classmethod
    def stack(cls, estimators):
        """Return one RLS of B runs (x (B, n), P (B, n, n)): :mod:`rlses_ros.core.stacking`."""
        out = stack_like(estimators, arrays=('x', 'P', 'x0', 'P0', 'lam', 'weight',
                                             'forgetting', 'forgetting_suspended'),
                         shared=('sample_time', 'n'))
        if estimators[0].covariance_max is not None:
            out.covariance_max = stacked([e.covariance_max for e in estimators])
        return out

    def __repr__(self):
        return (f'RecursiveLeastSquares(n={self.n}, forgetting={self.forgetting}, '
                f'x={self.x}, trace_P={np.trace(self.P):.4g})')

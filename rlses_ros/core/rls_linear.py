r"""
The paper's RLS gradient estimator: the linear parametric model :math:`z = h_\theta^T\phi`.

Regression (eq. z,phi):

.. math::  z = \frac{s}{s+\omega_l}[y], \qquad
           \phi = \frac{1}{s+\omega_l}[\dot\theta] = \frac{s}{s+\omega_l}[\theta],

both with the same exact ZOH filter (:class:`~rlses_ros.core.filters.HighPass`), so that
:math:`z = h_\theta^T\phi` holds exactly for a linear map; ``regressor='difference'`` uses
eq. z_ydot instead, with backward differences :math:`z=\Delta y/T`,
:math:`\phi=\Delta\theta/T`.  The identifier is the paper's RLS with forgetting (eqs.
siso_static_rls1-3 / siso_static_rls11-31), sampled exactly
(:class:`~rlses_ros.core.rls.RecursiveLeastSquares`).  The estimate is published as the
gradient :math:`\hat h_\theta` that the controller integrates (eq. siso_static_rls /
miso_controllaw).  ``config/paper/`` runs this scheme as the paper writes it.
"""

import numpy as np

from .errors import ParameterRangeError
from .filters import check_positive, HighPass
from .rls import RecursiveLeastSquares
from .stacking import plain, stack_like

__all__ = ['LinearRLSEstimator', 'REGRESSORS']

#: the two regressors of the paper: eq. z,phi ('filtered') and eq. z_ydot ('difference')
REGRESSORS = ('filtered', 'difference')


class LinearRLSEstimator:
    r"""
    RLS estimate of :math:`h_\theta` from the linear model :math:`z = h_\theta^T\phi`.

    Parameters
    ----------
    dimension : int
        N.
    sample_time : float
        T in s.
    forgetting : float
        beta in 1/s.
    initial_covariance : float or list
        P0: p0 (P0 = p0 I) or the diagonal.
    filter_frequency : float
        omega_l of eq. z,phi in rad/s.
    covariance_max : float or None
        Bound on tr(P)/N against wind-up (see :class:`RecursiveLeastSquares`).
    initial_gradient : list, optional
        h_theta(0) (default zeros).
    regressor : str
        'filtered' (eq. z,phi) or 'difference' (eq. z_ydot).

    Attributes
    ----------
    rls : RecursiveLeastSquares
        The identifier (estimate ``rls.x`` = h_theta, covariance ``rls.P``).
    z, phi : float, ndarray
        The regression pair of the last sample.

    """

    model = 'linear'

    def __init__(self, dimension, sample_time, *, forgetting=0.05, initial_covariance=1e6,
                 filter_frequency=1.0, covariance_max=None, initial_gradient=None,
                 regressor='filtered'):
        self.n = int(dimension)
        self.sample_time = check_positive('sample_time', sample_time)
        if regressor not in REGRESSORS:
            raise ParameterRangeError(
                f"regressor: {regressor!r} is not allowed: must be 'filtered' or 'difference'")
        self.regressor = regressor
        self.filter_frequency = check_positive('filter_frequency', filter_frequency)
        self.z_filter = HighPass(self.filter_frequency, sample_time, (), name='filter_frequency')
        self.phi_filter = HighPass(self.filter_frequency, sample_time, (self.n,),
                                   name='filter_frequency')
        self.rls = RecursiveLeastSquares(self.n, forgetting, initial_covariance, sample_time,
                                         initial_gradient, covariance_max)
        self.reset()

    def reset(self):
        """Restore the initial state; the filters start at the first sample (no transient)."""
        self.rls.reset()
        self._started = False
        self._prev = None
        self.z = 0.0
        self.phi = np.zeros(self.n)

    def state(self):
        """Return everything that evolves with the data (copies), for a parameter change."""
        return {'rls': self.rls.state(), 'started': self._started,
                'prev': None if self._prev is None else (self._prev[0], self._prev[1].copy()),
                'z_filter': self.z_filter.lowpass.x.copy(),
                'phi_filter': self.phi_filter.lowpass.x.copy(),
                'z': self.z, 'phi': self.phi.copy()}

    def set_state(self, state, covariance=True):
        """Continue from :meth:`state` of an estimator of the same dimension."""
        self.rls.set_state(state['rls'], covariance)
        self._started, self._prev = state['started'], state['prev']
        self.z_filter.lowpass.x = np.array(state['z_filter'])
        self.phi_filter.lowpass.x = np.array(state['phi_filter'])
        self.z, self.phi = state['z'], np.array(state['phi'])

    @property
    def gradient(self):
        """Return the current gradient estimate h_theta (copy), in y per unit theta."""
        return self.rls.x.copy()

    @property
    def output(self):
        """Return what the controller integrates: the gradient estimate."""
        return self.gradient

    @property
    def covariance(self):
        """Return the current RLS covariance P."""
        return self.rls.P

    def finite(self):
        """Return True if the estimate and every internal state are finite."""
        return all(np.isfinite(a).all() for a in (
            self.rls.x, self.rls.P, self.z_filter.lowpass.x, self.phi_filter.lowpass.x))

    def update(self, t, y, theta, dither=None):
        """Process the pair (y_k, theta_k) of step k; return the gradient estimate."""
        theta = np.asarray(theta, dtype=float).reshape(np.shape(self.phi))
        y = plain(np.array(y, dtype=float))
        if not self._started:
            # start the filters in steady state at the first sample: z_0 = 0, phi_0 = 0
            self.z_filter.reset(y)
            self.phi_filter.reset(theta)
            self._prev = (y, theta.copy())
            self._started = True
        if self.regressor == 'filtered':
            self.z = plain(self.z_filter.update(y))                  # z = s/(s+wl) [y]
            self.phi = self.phi_filter.update(theta)                 # phi = s/(s+wl) [theta]
        else:
            y_prev, th_prev = self._prev
            self.z = (y - y_prev) / self.sample_time                 # z = dy/dt
            self.phi = (theta - th_prev) / self.sample_time          # phi = dtheta/dt
            self._prev = (y, theta.copy())
        return self.rls.update(self.z, self.phi).copy()

    def batch_key(self):
        """Return the layout of this estimator (estimators of equal layout stack)."""
        return ('LinearRLSEstimator', self.n, self.sample_time, self.regressor,
                self._started) + self.rls.batch_key()

    @classmethod
    def stack(cls, estimators):
        """Return one estimator of B runs: :mod:`rlses_ros.core.stacking`."""
        return stack_like(estimators, arrays=('z', 'phi'),
                          shared=('sample_time', 'regressor', '_started', '_prev'),
                          children=('z_filter', 'phi_filter', 'rls'))

    def __repr__(self):
        return (f'LinearRLSEstimator(n={self.n}, gradient={self.gradient}, '
                f'P_trace={np.trace(self.rls.P):.4g})')

r"""
Newton-based extremum seeking by demodulation (Ghaffari, Krstić & Nešić 2012).

The multivariable Newton-based ES of A. Ghaffari, M. Krstić and D. Nešić, "Multivariable
Newton-based extremum seeking", Automatica 48 (2012): perturbation-based estimates of the
gradient and of the Hessian from the high-passed output, and a Riccati filter whose state
converges to the inverse of the Hessian estimate.  Per step k (dither sample
:math:`S_i = a_i u_i`, :math:`u_i = \sin(\omega_i t_k + \varphi_i)`, from the controller):

.. math::

    \hat y_k &= y_k - \eta_k, \qquad
        \eta_{k+1} = e^{-\omega_h T}\eta_k + (1 - e^{-\omega_h T}) y_k
        &&\text{(high-pass } s/(s+\omega_h)\text{)}\\
    M_i &= \frac{2}{a_i} u_i, \qquad
    N_{ii} = \frac{16}{a_i^2}\left(u_i^2 - \tfrac12\right), \qquad
    N_{ij} = \frac{4}{a_i a_j} u_i u_j \ (i \ne j)
        &&\text{(demodulation signals)}\\
    G_k &= \mathcal{L}_{\omega_l}[M \hat y]_k, \qquad
    \hat H_k = \mathcal{L}_{\omega_H}[N \hat y]_k
        &&\text{(optional low-passes; frequency 0: none)}\\
    \Gamma_{k+1} &= \Gamma_k\left(\lambda_r I + (1 - \lambda_r)\hat H_k \Gamma_k\right)^{-1},
        \quad \lambda_r = e^{-\omega_r T}
        &&\text{(Riccati } \dot\Gamma = \omega_r\Gamma - \omega_r\Gamma\hat H\Gamma\text{)}\\
    \text{output}_k &= -\Gamma_{k+1} G_k
        &&\text{(Newton step; the controller: } \dot{\hat\theta} = k\,\text{output)}

The averages of :math:`M\hat y` and :math:`N\hat y` are the gradient and the Hessian of the
map at :math:`\hat\theta` (for distinct :math:`\omega_i` with no
:math:`\omega_i = \omega_j + \omega_k`, :math:`2\omega_i = \omega_j` coincidences).  The
Riccati update is its exact sampled form for :math:`\hat H` held over the sample: with
:math:`Z = \Gamma^{-1}`, :math:`\dot Z = -\omega_r (Z - \hat H)`, a first-order low-pass of
:math:`\hat H`, so :math:`\Gamma_{k+1}^{-1} = \lambda_r\Gamma_k^{-1} + (1-\lambda_r)\hat H_k`;
written without :math:`\Gamma_k^{-1}` as above.  Averaged on a quadratic map the loop is
:math:`\dot{\hat\theta} = -k(\hat\theta - \theta^*)`: the rate k whatever the curvature
(the paper's point).

Maximisation: the Hessian at a maximum is negative definite, so :math:`\Gamma` must start
negative definite (``initial_inverse_hessian`` < 0; the Riccati's other equilibrium, 0, is
unstable) and stay so.  The Riccati diverges where the low-passed :math:`\hat H` becomes
singular (noise can make it cross zero), so, as a safeguard of this implementation (the
paper's analysis is local and noise-free), the eigenvalues of :math:`\Gamma_{k+1}` are
projected into :math:`[-\gamma_{max}, -\gamma_{min}]` (``inverse_hessian_bounds``; a
positive eigenvalue becomes :math:`-\gamma_{min}`, the cautious end), counted in
``projections``.  With the defaults every value is the paper's law itself until the
projection acts.
"""

import numpy as np

from .dither import expand
from .errors import DimensionError, ParameterRangeError
from .filters import check_positive, HighPass, LowPass
from .params import ParamSpec
from .stacking import matvec, plain, stack_like, stacked

__all__ = ['NewtonDemodulationEstimator', 'PARAMS', 'build', 'demodulation_matrices']

#: parameters of ``newton_demod_estimator`` besides the common ones
PARAMS = [
    ParamSpec('highpass_frequency', 2.0, 'omega_h of the high-pass s/(s+omega_h) on y, rad/s',
              low=0.0, low_open=True),
    ParamSpec('lowpass_frequency', 0.0, 'omega_l of the low-pass on the gradient estimate '
              'M y_hp, rad/s (0: none, the static-map scheme)', low=0.0),
    ParamSpec('hessian_lowpass_frequency', 0.0, 'low-pass on the Hessian estimate N y_hp, '
              'rad/s (0: none; the Riccati filter low-passes it with riccati_frequency)',
              low=0.0),
    ParamSpec('riccati_frequency', 0.5, 'omega_r of the Riccati filter '
              "Gamma' = omega_r Gamma - omega_r Gamma H Gamma, rad/s", low=0.0, low_open=True),
    ParamSpec('initial_inverse_hessian', [-0.01], 'Gamma(0): one value (Gamma = value I), '
              'or N diagonal values; < 0 (a maximum)', 'double_array'),
    ParamSpec('inverse_hessian_bounds', [1e-6, 1.0], '[gamma_min, gamma_max]: the '
              'eigenvalues of Gamma are kept in [-gamma_max, -gamma_min]', 'double_array',
              low=0.0, low_open=True),
]


def demodulation_matrices(unit, amplitude):
    """
    Return (M, N) of a dither sample: M_i = 2 u_i/a_i, N as in the module docstring.

    Parameters
    ----------
    unit, amplitude : arrays (N,)
        The dither's unit signal u_i = sin(w_i t + phi_i) and amplitudes a_i.

    """
    unit, amplitude = np.asarray(unit, dtype=float), np.asarray(amplitude, dtype=float)
    m = 2.0 * unit / amplitude                                       # M_i = (2/a_i) u_i
    inv = 1.0 / amplitude
    ui = unit * inv
    n = 4.0 * (ui[..., :, None] * ui[..., None, :])                  # N_ij = 4 u_i u_j/(a_i a_j)
    d = np.arange(unit.shape[-1])
    n[..., d, d] = 16.0 * inv * inv * (unit * unit - 0.5)            # N_ii = 16(u_i^2 - 1/2)/a_i^2
    return m, n


class NewtonDemodulationEstimator:
    """
    Gradient and Hessian by demodulation, inverse Hessian by a Riccati filter.

    Parameters
    ----------
    dimension : int
        N.
    sample_time : float
        T in s.
    highpass_frequency : float
        omega_h (> 0).
    lowpass_frequency, hessian_lowpass_frequency : float
        Low-passes of G and H_hat (0: none).
    riccati_frequency : float
        omega_r (> 0).
    initial_inverse_hessian : list
        Gamma(0) (1 or N values, each < 0).
    inverse_hessian_bounds : list
        [gamma_min, gamma_max], 0 < gamma_min < gamma_max.

    Stacked (:meth:`stack`), every state gains a leading batch axis and ``projections``
    becomes a count per run; the projection and a singular Riccati step act per row.

    Attributes
    ----------
    gamma : ndarray (N, N)
        The inverse Hessian estimate Gamma.
    projections : int
        Steps in which the eigenvalue projection acted.

    """

    def __init__(self, dimension, sample_time, *, highpass_frequency=2.0,
                 lowpass_frequency=0.0, hessian_lowpass_frequency=0.0, riccati_frequency=0.5,
                 initial_inverse_hessian=(-0.01,), inverse_hessian_bounds=(1e-6, 1.0)):
        self.n = int(dimension)
        if self.n < 1:
            raise DimensionError('theta0: is empty: must have at least 1 entry')
        self.sample_time = check_positive('sample_time', sample_time)
        self.highpass = HighPass(highpass_frequency, sample_time, (), name='highpass_frequency')
        self.g_filter = None if not lowpass_frequency else LowPass(
            lowpass_frequency, sample_time, (self.n,), name='lowpass_frequency')
        self.h_filter = None if not hessian_lowpass_frequency else LowPass(
            hessian_lowpass_frequency, sample_time, (self.n, self.n),
            name='hessian_lowpass_frequency')
        w_r = check_positive('riccati_frequency', riccati_frequency)
        self.lam = np.exp(-w_r * sample_time)                        # lambda_r = e^{-w_r T}
        g0 = np.array(expand('initial_inverse_hessian', initial_inverse_hessian, self.n))
        if np.any(g0 >= 0):
            raise ParameterRangeError(
                f'initial_inverse_hessian: {g0.tolist()} is out of range: every entry must be '
                '< 0 (the inverse Hessian at a maximum is negative definite)')
        bounds = np.atleast_1d(np.asarray(inverse_hessian_bounds, dtype=float))
        if bounds.size != 2 or not 0 < bounds[0] < bounds[1] or not np.all(np.isfinite(bounds)):
            raise ParameterRangeError(
                f'inverse_hessian_bounds: {bounds.tolist()} is out of range: must be '
                '[gamma_min, gamma_max] with 0 < gamma_min < gamma_max')
        self.gamma_min, self.gamma_max = float(bounds[0]), float(bounds[1])
        self.gamma0 = np.diag(np.clip(g0, -self.gamma_max, -self.gamma_min))
        self._lam, self._bounds = self.lam, (self.gamma_min, self.gamma_max)
        self.reset()

    def reset(self):
        """Restore the initial state (eta starts at the first sample, G = 0, Gamma(0))."""
        self._started = False
        self.g = np.zeros(self.n)
        self.h = np.zeros((self.n, self.n))
        self.gamma = self.gamma0.copy()
        self.step = np.zeros(self.n)
        self.projections = 0
        if self.g_filter is not None:
            self.g_filter.reset(0.0)
        if self.h_filter is not None:
            self.h_filter.reset(0.0)

    def state(self):
        """Return every state that evolves with the data (copies), for a parameter change."""
        return {'eta': self.highpass.lowpass.x.copy(), 'G': self.g.copy(), 'H': self.h.copy(),
                'Gamma': self.gamma.copy(), 'step': self.step.copy(), 'started': self._started,
                'projections': self.projections,
                'G_filter': None if self.g_filter is None else self.g_filter.x.copy(),
                'H_filter': None if self.h_filter is None else self.h_filter.x.copy()}

    def set_state(self, state, covariance=True):
        """Continue from :meth:`state`; ``covariance=False`` restarts Gamma from Gamma(0)."""
        self.highpass.lowpass.x = np.array(state['eta'])
        self.g, self.h = np.array(state['G']), np.array(state['H'])
        self.step, self._started = np.array(state['step']), state['started']
        self.projections = state['projections']
        if covariance:
            self.gamma = np.array(state['Gamma'])
        for filt, key in ((self.g_filter, 'G_filter'), (self.h_filter, 'H_filter')):
            if filt is not None and state.get(key) is not None:
                filt.x = np.array(state[key])

    @property
    def gradient(self):
        """Return the gradient estimate G (copy)."""
        return self.g.copy()

    @property
    def hessian(self):
        """Return the Hessian estimate H_hat of the last step (copy)."""
        return self.h.copy()

    @property
    def output(self):
        """Return what the controller integrates: the Newton step -Gamma G."""
        return self.step.copy()

    def finite(self):
        """Return True if every state is finite."""
        return bool(np.isfinite(self.highpass.lowpass.x).all() and np.isfinite(self.g).all()
                    and np.isfinite(self.gamma).all() and np.isfinite(self.h).all())

    def _riccati(self, h):
        """Gamma_{k+1} = Gamma (lam I + (1 - lam) H Gamma)^-1, eigenvalues projected."""
        eye, lam_r, (g_min, g_max) = np.eye(self.n), self._lam, self._bounds
        a = lam_r * eye + (1.0 - lam_r) * np.matmul(h, self.gamma)
        gamma = np.swapaxes(_solve(np.swapaxes(a, -1, -2), np.swapaxes(self.gamma, -1, -2)),
                            -1, -2)                                  # Gamma a^-1 (inf: singular)
        gamma = 0.5 * (gamma + np.swapaxes(gamma, -1, -2))           # keep Gamma symmetric
        finite = np.isfinite(gamma).all(axis=(-2, -1))
        lam, vec = np.linalg.eigh(np.where(finite[..., None, None], gamma, -eye))
        ok = finite & ((lam <= -g_min) & (lam >= -g_max)).all(axis=-1)
        if np.all(ok):
            return gamma
        lam = np.where(lam > 0, -g_min, lam)                         # wrong sign: cautious end
        lam = np.clip(lam, -g_max, -g_min)
        projected = np.matmul(vec * lam[..., None, :], np.swapaxes(vec, -1, -2))
        fallback = -np.asarray(g_min)[..., None] * eye
        self.projections = self.projections + (int(not ok) if np.ndim(ok) == 0
                                               else (~ok).astype(np.int64))
        return np.where(ok[..., None, None], gamma,
                        np.where(finite[..., None, None], projected, fallback))

    def update(self, t, y, theta, dither):
        """Process y_k with the dither of theta_k; return the Newton step -Gamma_{k+1} G_k."""
        a = dither.amplitude
        if np.any(a <= 0):
            raise ParameterRangeError('dither_amplitude: every entry must be > 0 for the '
                                      'Newton-based estimator (M = 2/a, N ~ 1/a^2)')
        if not self._started:
            self.highpass.reset(y)          # eta(0) = y(0): no start-up transient
            self._started = True
        hp = np.asarray(plain(self.highpass.update(y)))              # y_hp = y - eta
        m, nmat = demodulation_matrices(dither.unit, a)
        g = m * hp[..., None]                                        # M y_hp
        h = nmat * hp[..., None, None]                               # N y_hp
        self.g = g if self.g_filter is None else self.g_filter.update(g).copy()
        self.h = h if self.h_filter is None else self.h_filter.update(h).copy()
        self.gamma = self._riccati(self.h)
        self.step = matvec(-self.gamma, self.g)                      # -Gamma G (Newton step)
        return self.step.copy()

    def batch_key(self):
        """Return the layout of this estimator (estimators of equal layout stack)."""
        return ('NewtonDemodulationEstimator', self.n, self.sample_time,
                self.g_filter is None, self.h_filter is None, self._started)

    @classmethod
    def stack(cls, estimators):
        """Return one estimator of B runs: :mod:`rlses_ros.core.stacking`."""
        first = estimators[0]
        children = ('highpass',) + tuple(name for name in ('g_filter', 'h_filter')
                                         if getattr(first, name) is not None)
        out = stack_like(estimators, arrays=('g', 'h', 'gamma', 'gamma0', 'step', 'lam'),
                         shared=('n', 'sample_time', '_started'), children=children)
        out._lam = stacked([e.lam for e in estimators], 2)
        out._bounds = (stacked([e.gamma_min for e in estimators], 1),
                       stacked([e.gamma_max for e in estimators], 1))
        out.projections = np.array([e.projections for e in estimators], dtype=np.int64)
        return out

    def __repr__(self):
        return (f'NewtonDemodulationEstimator(n={self.n}, gradient={self.g}, '
                f'gamma_diag={np.diag(self.gamma)})')


def build(p):
    """Build the estimator from resolved ``newton_demod_estimator`` parameters ``p``."""
    return NewtonDemodulationEstimator(
        len(p['theta0']), p['sample_time'], highpass_frequency=p['highpass_frequency'],
        lowpass_frequency=p['lowpass_frequency'],
        hessian_lowpass_frequency=p['hessian_lowpass_frequency'],
        riccati_frequency=p['riccati_frequency'],
        initial_inverse_hessian=p['initial_inverse_hessian'],
        inverse_hessian_bounds=p['inverse_hessian_bounds'])


def _solve(a, b):
    """Return a^-1 b for matrices (..., n, n), inf in a row whose a is singular."""
    try:
        return np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
        for i in np.ndindex(out.shape[:-2]):
            try:
                out[i] = np.linalg.solve(a[i], b[i])
            except np.linalg.LinAlgError:
                out[i] = np.inf
        return out

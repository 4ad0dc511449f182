r"""
Classical perturbation/demodulation gradient estimator (section III, eqs. MISO-grad2).

.. math::
    \dot\eta = \omega_h (y - \eta), \qquad
    \dot{\hat G} = \omega_l M(t)(y - \eta) - \omega_l \hat G, \qquad
    M_i(t) = m_i \sin(\omega_i t + \varphi_i)

with :math:`m_i = 2/a_i` in section III.  The dither comes with every sample
(:class:`~rlses_ros.core.dither.DitherSample`, from the controller that applied it), so M
is :math:`m_i u_i` with the unit signal :math:`u_i = \sin(\omega_i t + \varphi_i)` of
the very dither that theta carried; only a demodulation at frequencies of its own
(``demod_frequency``, as in the paper's vector example) evaluates a sinusoid, at the step
time t.  Discretised with the exact ZOH filters of
:mod:`rlses_ros.core.filters`: the high-pass output :math:`y_k-\eta_k` is formed at step k, the
low-pass reports :math:`\hat G_{k+1}`, the estimate after the sample of step k.
"""

import numpy as np

from .dither import expand
from .errors import ParameterRangeError
from .filters import check_positive, HighPass, LowPass
from .params import ParamSpec
from .stacking import stack_like

__all__ = ['DemodulationEstimator', 'PARAMS', 'build']

#: parameters of ``demod_estimator`` besides the common ones
PARAMS = [
    ParamSpec('highpass_frequency', 0.6, 'omega_h in rad/s', low=0.0, low_open=True),
    ParamSpec('lowpass_frequency', 0.8, 'omega_l in rad/s', low=0.0, low_open=True),
    ParamSpec('demod_amplitude', [], 'amplitudes of M(t) (empty: 2/a_i)', 'double_array'),
    ParamSpec('demod_frequency', [], 'frequencies of M(t) in rad/s (empty: the dither '
              "frequencies, M = m u with the dither's unit signal u)", 'double_array',
              low=0.0, low_open=True),
    ParamSpec('demod_phase', [], 'phases of M(t) with demod_frequency (empty: 0)',
              'double_array'),
]


def _given(values):
    return values if values else None


class DemodulationEstimator:
    """
    High-pass, multiply by M(t), low-pass: the classical ES gradient estimate G_hat.

    Parameters
    ----------
    dimension : int
        N.
    sample_time : float
        T in s.
    highpass_frequency, lowpass_frequency : float
        omega_h and omega_l in rad/s (> 0).
    demod_amplitude : list, optional
        m_i (default 2/a_i of the dither that comes with the samples).
    demod_frequency, demod_phase : list, optional
        A demodulation at frequencies of its own (the paper's vector example); default: the
        dither's unit signal.

    """

    def __init__(self, dimension, sample_time, *, highpass_frequency=0.6,
                 lowpass_frequency=0.8, demod_amplitude=None, demod_frequency=None,
                 demod_phase=None):
        self.n = int(dimension)
        self.sample_time = check_positive('sample_time', sample_time)
        self.demod_amplitude = None if demod_amplitude is None else np.array(
            expand('demod_amplitude', demod_amplitude, self.n))
        self.demod_frequency = None
        if demod_frequency is not None or demod_phase is not None:
            self.demod_frequency = np.array(expand(
                'demod_frequency', demod_frequency, self.n, None if demod_frequency is None
                else demod_frequency, positive=True, allow_zero=False))
            self.demod_phase = np.array(expand('demod_phase', demod_phase, self.n, 0.0))
        self.highpass = HighPass(highpass_frequency, sample_time, (), name='highpass_frequency')
        self.lowpass = LowPass(lowpass_frequency, sample_time, (self.n,),
                               name='lowpass_frequency')
        self.reset()

    def reset(self):
        """Restore the initial state (eta starts at the first sample, G_hat at 0)."""
        self.lowpass.reset(0.0)
        self._started = False

    def state(self):
        """Return the filter states (copies), for a parameter change."""
        return {'eta': self.highpass.lowpass.x.copy(), 'G': self.lowpass.x.copy(),
                'started': self._started}

    def set_state(self, state, covariance=True):
        """Continue from :meth:`state` of an estimator of the same dimension."""
        self.highpass.lowpass.x = np.array(state['eta'])
        self.lowpass.x = np.array(state['G'])
        self._started = state['started']

    @property
    def gradient(self):
        """Return the current estimate G_hat (copy)."""
        return self.lowpass.x.copy()

    @property
    def output(self):
        """Return what the controller integrates: G_hat."""
        return self.gradient

    def finite(self):
        """Return True if the filter states are finite."""
        return bool(np.isfinite(self.highpass.lowpass.x).all() and
                    np.isfinite(self.lowpass.x).all())

    def demodulation(self, t, dither):
        """M at step time t for the dither sample of the step."""
        if self.demod_amplitude is not None:
            m = self.demod_amplitude
        elif np.all(dither.amplitude > 0):
            m = 2.0 / dither.amplitude                               # m_i = 2/a_i (sec. III)
        else:
            raise ParameterRangeError('dither_amplitude: must be > 0 when demod_amplitude is '
                                      'not given (M = (2/a) sin(w t))')
        if self.demod_frequency is None:
            return m * dither.unit                                   # M_i = m_i u_i
        return m * np.sin(self.demod_frequency * t + self.demod_phase)

    def update(self, t, y, theta, dither):
        """Process y_k at time t_k with the dither of theta_k; return G_hat_{k+1}."""
        if not self._started:
            self.highpass.reset(y)          # eta(0) = y(0): no start-up transient
            self._started = True
        hp = self.highpass.update(y)                                  # y - eta
        m = self.demodulation(t, dither)
        return self.lowpass.update(m * hp[..., None]).copy()          # G' = wl (M(y-eta) - G)

    def batch_key(self):
        """Return the layout of this estimator (estimators of equal layout stack)."""
        return ('DemodulationEstimator', self.n, self.sample_time,
                self.demod_amplitude is None, self.demod_frequency is None)

    @classmethod
    def stack(cls, estimators):
        """Return one estimator of B runs (arrays (B, N)): :mod:`rlses_ros.core.stacking`."""
        first = estimators[0]
        arrays = [name for name in ('demod_amplitude', 'demod_frequency', 'demod_phase')
                  if getattr(first, name, None) is not None]
        return stack_like(estimators, arrays=arrays, shared=('sample_time', '_started'),
                          children=('highpass', 'lowpass'))

    def __repr__(self):
        return f'DemodulationEstimator(n={self.n}, gradient={self.lowpass.x})'


def build(p):
    """Build the estimator from resolved ``demod_estimator`` parameters ``p``."""
    return DemodulationEstimator(
        len(p['theta0']), p['sample_time'], highpass_frequency=p['highpass_frequency'],
        lowpass_frequency=p['lowpass_frequency'],
        demod_amplitude=_given(p['demod_amplitude']),
        demod_frequency=_given(p['demod_frequency']), demod_phase=_given(p['demod_phase']))

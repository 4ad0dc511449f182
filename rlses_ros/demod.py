r"""
Classical perturbation/demodulation gradient estimator (section III, eqs. MISO-grad2).

.. math::
    \dot\eta = \omega_h (y - \eta), \qquad
    \dot{\hat G} = \omega_l M(t)(y - \eta) - \omega_l \hat G, \qquad
    M_i(t) = m_i \sin(\omega_i t + \varphi_i)

with :math:`m_i = 2/a_i` in section III.  Discretised with the exact ZOH filters of
:mod:`rlses_ros.filters`: the high-pass output :math:`y_k-\eta_k` is formed at step k, the
low-pass reports :math:`\hat G_{k+1}`, the estimate after the sample of step k.
"""

import numpy as np

from .dither import Dither, expand
from .filters import check_positive, HighPass, LowPass

__all__ = ['DemodulationEstimator']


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
    dither_amplitude, dither_frequency, dither_phase : list
        The controller's dither S(t); M defaults to (2/a_i) sin(w_i t + phase_i).
    demod_amplitude, demod_frequency, demod_phase : list, optional
        Override M(t) (the paper's vector example uses other values than 2/a at other
        frequencies).

    """

    def __init__(self, dimension, sample_time, highpass_frequency=0.6, lowpass_frequency=0.8,
                 dither_amplitude=None, dither_frequency=None, dither_phase=None,
                 demod_amplitude=None, demod_frequency=None, demod_phase=None):
        self.n = int(dimension)
        self.sample_time = check_positive('sample_time', sample_time)
        dither = Dither(self.n, dither_amplitude, dither_frequency, dither_phase)
        no_m = demod_amplitude is None or len(demod_amplitude) == 0
        if np.any(dither.amplitude == 0) and no_m:
            raise ValueError('dither_amplitude: must be > 0 when demod_amplitude is not given')
        default_m = (2.0 / dither.amplitude).tolist() if np.all(dither.amplitude > 0) else None
        self.demod_amplitude = np.array(expand('demod_amplitude', demod_amplitude, self.n,
                                               default_m))
        self.demod_frequency = np.array(expand('demod_frequency', demod_frequency, self.n,
                                               dither.frequency.tolist(), positive=True,
                                               allow_zero=False))
        self.demod_phase = np.array(expand('demod_phase', demod_phase, self.n,
                                           dither.phase.tolist()))
        self.highpass = HighPass(highpass_frequency, sample_time, (), name='highpass_frequency')
        self.lowpass = LowPass(lowpass_frequency, sample_time, (self.n,),
                               name='lowpass_frequency')
        self.reset()

    def reset(self):
        """Restore the initial state (eta starts at the first sample, G_hat at 0)."""
        self.lowpass.reset(0.0)
        self._started = False

    @property
    def gradient(self):
        """Return the current estimate G_hat (copy)."""
        return self.lowpass.x.copy()

    def demodulation(self, t):
        """M(t)."""
        return self.demod_amplitude * np.sin(self.demod_frequency * t + self.demod_phase)

    def update(self, t, y, theta=None):
        """Process y_k at time t_k; return the estimate G_hat_{k+1}."""
        if not self._started:
            self.highpass.reset(y)          # eta(0) = y(0): no start-up transient
            self._started = True
        hp = self.highpass.update(y)                                  # y - eta
        return self.lowpass.update(self.demodulation(t) * hp).copy()  # G' = wl (M(y-eta) - G)

    def __repr__(self):
        return f'DemodulationEstimator(n={self.n}, gradient={self.lowpass.x})'

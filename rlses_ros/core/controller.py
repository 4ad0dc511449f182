r"""
The ES controller law: :math:`\dot{\hat\theta} = k \hat h_\theta`, :math:`\theta=\hat\theta+S(t)`.

Eqs. siso_static_rls / miso_controllaw and miso (same as MISO, grad2 of the classical
scheme).  Discretised exactly for a gradient estimate held over the sample:
:math:`\hat\theta_{k+1} = \hat\theta_k + T k \hat h_k`.  Optional protections: bounds on
theta_hat and a rate limit on its change, both reported as saturation counts.
"""

import numpy as np

from .dither import Dither, DITHER_PARAMS, expand
from .errors import DimensionError, ParameterRangeError
from .filters import check_positive
from .params import ParamSpec
from .stacking import count, stack_like

__all__ = ['ESController', 'PARAMS', 'build']

#: parameters of ``es_controller`` besides the common ones (theta0, sample_time, ...)
PARAMS = DITHER_PARAMS + [
    ParamSpec('gain', 10.0, 'controller gain k (scalar or one per component; with the default '
              'Newton output a rate in 1/s)', 'number_or_array'),
    ParamSpec('theta_min', [], 'lower bounds of theta_hat (empty: none)', 'double_array'),
    ParamSpec('theta_max', [], 'upper bounds of theta_hat (empty: none)', 'double_array'),
    ParamSpec('rate_limit', 0.0, 'max |d theta_hat/dt| per component (0: none)',
              'number_or_array', low=0.0),
    ParamSpec('wait_for_subscribers', 0, 'lockstep: start once `theta` has this many '
              'subscribers', 'int', low=0, high=100),
]


def _given(values):
    """Return None for an empty list (the parameter's 'use the default')."""
    return values if values else None


class ESController:
    """
    Integrator controller with dither, bounds and rate limit.

    Parameters
    ----------
    theta0 : list
        Initial theta_hat (sets N).
    sample_time : float
        T in s.
    gain : float or list
        k (per component).  Positive k climbs to a maximum.
    dither_amplitude, dither_frequency, dither_phase : list, optional
        S(t) (defaults: :func:`rlses_ros.dither.default_frequencies`).
    theta_min, theta_max : list, optional
        Bounds on theta_hat (empty: none).
    rate_limit : float or list, optional
        Maximum |d theta_hat/dt| per component (0: none).

    """

    def __init__(self, theta0, sample_time, gain=10.0, dither_amplitude=None,
                 dither_frequency=None, dither_phase=None, theta_min=None, theta_max=None,
                 rate_limit=None):
        th0 = np.atleast_1d(np.asarray(theta0, dtype=float)).reshape(-1)
        if th0.size < 1:
            raise DimensionError('theta0: is empty: must have at least 1 entry')
        if not np.all(np.isfinite(th0)):
            raise ParameterRangeError(f'theta0: {th0.tolist()} is out of range: must be finite')
        self.n = th0.size
        self.theta0 = th0
        self.sample_time = check_positive('sample_time', sample_time)
        self.gain = np.array(expand('gain', gain, self.n))
        self.dither = Dither(self.n, dither_amplitude, dither_frequency, dither_phase)
        nyquist = np.pi / self.sample_time
        if np.any(self.dither.frequency >= nyquist):
            i = int(np.argmax(self.dither.frequency >= nyquist))
            given = 'given' if _given(dither_frequency) else 'default (30*1.3^i)'
            raise ParameterRangeError(
                f'dither_frequency: {self.dither.frequency[i]:g} rad/s (component {i}, '
                f'{given}) is out of range: every entry must be < pi/sample_time = '
                f'{nyquist:g} rad/s (the Nyquist frequency of the steps)')
        self.theta_min = self._bound('theta_min', theta_min, -np.inf)
        self.theta_max = self._bound('theta_max', theta_max, np.inf)
        if np.any(self.theta_min >= self.theta_max):
            raise ParameterRangeError(
                f'theta_min: {self.theta_min.tolist()} must be < theta_max '
                f'{self.theta_max.tolist()}')
        rl = 0.0 if rate_limit is None else rate_limit
        self.rate_limit = np.array(expand('rate_limit', rl, self.n, 0.0, positive=True))
        self.reset()

    def _bound(self, name, values, unbounded):
        if values is None or len(np.atleast_1d(values)) == 0:
            return np.full(self.n, unbounded)                      # empty: no bound
        return np.array(expand(name, values, self.n))

    def reset(self, theta_hat=None):
        """Restore theta_hat (default theta0, clipped into the bounds)."""
        start = self.theta0 if theta_hat is None else np.asarray(theta_hat, dtype=float)
        self.theta_hat = np.clip(start, self.theta_min, self.theta_max)
        self.saturated = np.zeros(self.n, dtype=bool)
        self.saturation_count = 0
        self.rate_limited_count = 0

    def state(self):
        """Return the state that a parameter change keeps: theta_hat and the counters."""
        return {'theta_hat': self.theta_hat.copy(), 'saturation_count': self.saturation_count,
                'rate_limited_count': self.rate_limited_count}

    def set_state(self, state):
        """Restore :meth:`state` (theta_hat clipped into this controller's bounds)."""
        self.reset(state['theta_hat'])
        self.saturation_count = state['saturation_count']
        self.rate_limited_count = state['rate_limited_count']

    def theta(self, t):
        """Return the applied parameter theta_hat + S(t)  (eq. miso)."""
        return self.theta_hat + self.dither.value(t)

    def output(self, t):
        """Return (theta_k, dither sample of step k): theta = theta_hat + S(t) (eq. miso)."""
        sample = self.dither.sample(t)
        return self.theta_hat + sample.value, sample

    def update(self, gradient, dt=None):
        """Integrate one sample with gradient estimate held; return the new theta_hat."""
        g = np.asarray(gradient, dtype=float).reshape(self.theta_hat.shape)
        T = self.sample_time if dt is None else dt
        step = T * self.gain * g                                   # theta_hat' = k h
        limited = self.rate_limit > 0
        if np.any(limited):
            cap = self.rate_limit * T
            clipped = np.where(limited, np.clip(step, -cap, cap), step)
            self.rate_limited_count = count(self.rate_limited_count, clipped != step)
            step = clipped
        new = self.theta_hat + step
        bounded = np.clip(new, self.theta_min, self.theta_max)
        self.saturated = bounded != new
        self.saturation_count = count(self.saturation_count, self.saturated)
        self.theta_hat = bounded
        return self.theta_hat.copy()

    def batch_key(self):
        """Return the layout of this controller (controllers of equal layout stack)."""
        return ('ESController', self.n, self.sample_time)

    @classmethod
    def stack(cls, controllers):
        """Return one controller of B runs (arrays (B, N)): :mod:`rlses_ros.core.stacking`."""
        return stack_like(controllers, arrays=(
            'theta0', 'gain', 'theta_min', 'theta_max', 'rate_limit', 'theta_hat', 'saturated',
            'saturation_count', 'rate_limited_count'), shared=('sample_time',),
            children=('dither',))

    def __repr__(self):
        return f'ESController(theta_hat={self.theta_hat.tolist()}, gain={self.gain.tolist()})'


def build(p):
    """Build the controller from resolved ``es_controller`` parameters ``p``."""
    return ESController(
        p['theta0'], p['sample_time'], gain=p['gain'],
        dither_amplitude=_given(p['dither_amplitude']),
        dither_frequency=_given(p['dither_frequency']), dither_phase=_given(p['dither_phase']),
        theta_min=_given(p['theta_min']), theta_max=_given(p['theta_max']),
        rate_limit=p['rate_limit'])

r"""
Sinusoidal dither S(t) (eq. grad1) and the default amplitudes and frequencies.

.. math:: S(t) = [a_1 \sin(\omega_1 t + \varphi_1), \dots, a_N \sin(\omega_N t + \varphi_N)]^T
"""

from typing import NamedTuple

import numpy as np

from .errors import DimensionError, ParameterRangeError
from .params import ParamSpec
from .stacking import stack_like

__all__ = ['Dither', 'DitherSample', 'DITHER_PARAMS', 'default_frequencies', 'expand']

#: base frequency (rad/s) and ratio of the derived defaults: 30, 39, 50.7, ... rad/s.
#: A geometric ratio of 1.3 keeps every pair distinct, and no frequency equals another's sum
#: or difference for N <= 5.  30 rad/s is 21 samples a period at T = 0.01 s and about 5
#: dither periods per second of data (why that default: docs/paper_reproduction.md).
DEFAULT_BASE_FREQUENCY = 30.0
DEFAULT_FREQUENCY_RATIO = 1.3
DEFAULT_AMPLITUDE = 0.02

#: the dither's parameters (declared by the controller, whose dither it is)
DITHER_PARAMS = [
    ParamSpec('dither_amplitude', [], 'dither amplitudes a_i (empty: 0.02 each)',
              'double_array', low=0.0),
    ParamSpec('dither_frequency', [], 'dither frequencies w_i in rad/s (empty: 30*1.3^i)',
              'double_array', low=0.0, low_open=True),
    ParamSpec('dither_phase', [], 'dither phases in rad (empty: 0)', 'double_array'),
]


class DitherSample(NamedTuple):
    r"""
    The dither of one step: :math:`S_i = a_i u_i` with the unit signal :math:`u_i`.

    ``unit`` is :math:`\sin(\omega_i t + \varphi_i)` and ``amplitude`` is :math:`a_i`;
    estimators take the perturbation and its scale from here instead of evaluating a
    dither of their own, so there is one source of S(t).
    """

    unit: np.ndarray
    amplitude: np.ndarray

    @property
    def value(self):
        """S = a u, the perturbation added to theta_hat."""
        return self.amplitude * self.unit


def default_frequencies(n, base=DEFAULT_BASE_FREQUENCY, ratio=DEFAULT_FREQUENCY_RATIO):
    """Return n distinct dither frequencies base * ratio**i (rad/s)."""
    return [float(base * ratio ** i) for i in range(int(n))]


def expand(name, values, n, default=None, positive=False, allow_zero=True):
    """Return a list of n floats from a scalar, a 1-list or an n-list (empty: default)."""
    if values is None or (np.ndim(values) > 0 and len(values) == 0):
        if default is None:
            raise DimensionError(f'{name}: is empty: must have {n} entries')
        values = default
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.size == 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise DimensionError(f'{name}: has {arr.size} entries: must have 1 or {n} (the dimension)')
    if not np.all(np.isfinite(arr)):
        raise ParameterRangeError(f'{name}: {arr.tolist()} is out of range: must be finite')
    if positive and (np.any(arr < 0) if allow_zero else np.any(arr <= 0)):
        rule = '>= 0' if allow_zero else '> 0'
        raise ParameterRangeError(f'{name}: {arr.tolist()} is out of range: each must be {rule}')
    return [float(v) for v in arr]


class Dither:
    """Per-component sinusoid; ``value(t)`` returns S(t)."""

    def __init__(self, n, amplitude=None, frequency=None, phase=None):
        self.n = int(n)
        self.amplitude = np.array(expand('dither_amplitude', amplitude, self.n,
                                         DEFAULT_AMPLITUDE, positive=True))
        self.frequency = np.array(expand('dither_frequency', frequency, self.n,
                                         default_frequencies(self.n), positive=True,
                                         allow_zero=False))
        self.phase = np.array(expand('dither_phase', phase, self.n, 0.0))

    def sample(self, t):
        """Return the :class:`DitherSample` at time t: u = sin(w t + phase), a."""
        return DitherSample(np.sin(self.frequency * t + self.phase), self.amplitude)

    def value(self, t):
        """S(t) = a sin(w t + phase)."""
        return self.sample(t).value

    def batch_key(self):
        """Return the layout of this dither (dithers of equal layout stack)."""
        return ('Dither', self.n)

    @classmethod
    def stack(cls, dithers):
        """Return one Dither of B runs (arrays (B, N)), see :mod:`rlses_ros.core.stacking`."""
        return stack_like(dithers, arrays=('amplitude', 'frequency', 'phase'))

    def __repr__(self):
        return (f'Dither(amplitude={self.amplitude.tolist()}, '
                f'frequency={self.frequency.tolist()})')

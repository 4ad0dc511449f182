r"""
First-order filters of the paper, discretised exactly for zero-order-hold inputs.

The paper's filters are continuous:

.. math::  z = \frac{s}{s+\omega_l}[y], \qquad \phi = \frac{1}{s+\omega_l}[\dot\theta]
           = \frac{s}{s+\omega_l}[\theta]                        \quad\text{(eq. z,phi)}

and, in the classical scheme, :math:`\dot\eta = \omega_h (y-\eta)` (high-pass output
:math:`y-\eta`) and :math:`\dot{\hat G} = \omega_l (M (y-\eta) - \hat G)` (eq. grad2).

Discretisation (step-invariant, "ZOH"): the input is held constant over each sample
interval :math:`[t_k, t_{k+1})`, which is exactly what happens to theta in rlses_ros (the
plant holds theta_k for one sample) and to the output of a static map of theta.  For such
inputs the state update

.. math::  x_{k+1} = e^{-a T} x_k + (1 - e^{-a T}) u_k

is exact (not a forward-Euler approximation).  The low-pass filter reports the state at the
end of the interval, :math:`x_{k+1}`; the high-pass filter reports :math:`u_k - x_k`, its
output right after the input took the value :math:`u_k`, so a change of the input shows at
once (no added delay) and a constant input gives exactly zero in steady state.
"""

import numpy as np

from .errors import ParameterRangeError
from .stacking import stack_like, stacked

__all__ = ['LowPass', 'HighPass', 'check_positive', 'check_nonnegative']


def check_positive(name, value, upper=None):
    """Return ``value`` as float if it is finite and > 0 (and <= upper), else raise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterRangeError(f'{name}: {value!r} is not a number: must be > 0') from None
    if not np.isfinite(v) or v <= 0.0 or (upper is not None and v > upper):
        rng = '> 0' if upper is None else f'in (0, {upper}]'
        raise ParameterRangeError(f'{name}: {value!r} is out of range: must be {rng}')
    return v


def check_nonnegative(name, value):
    """Return ``value`` as float if it is finite and >= 0, else raise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterRangeError(f'{name}: {value!r} is not a number: must be >= 0') from None
    if not np.isfinite(v) or v < 0.0:
        raise ParameterRangeError(f'{name}: {value!r} is out of range: must be >= 0')
    return v


class LowPass:
    r"""
    First-order low-pass :math:`a/(s+a)`, exact for inputs held over each sample.

    Parameters
    ----------
    frequency : float
        Corner frequency :math:`a` in rad/s, > 0.
    sample_time : float
        Sample time :math:`T` in s, > 0.
    shape : int or tuple
        Shape of the (vector) signal.
    initial : float or array
        Initial state.

    """

    def __init__(self, frequency, sample_time, shape=(), initial=0.0, name='frequency'):
        self.frequency = check_positive(name, frequency)
        self.sample_time = check_positive('sample_time', sample_time)
        self.decay = np.exp(-self.frequency * self.sample_time)   # e^{-aT}
        self.shape = shape
        self.initial = initial
        self.reset()

    def reset(self, initial=None):
        """Set the state to ``initial`` (default: the constructor's)."""
        init = self.initial if initial is None else initial
        self.x = np.array(np.broadcast_to(np.asarray(init, dtype=float), self.shape))

    def update(self, u):
        """Advance one sample with input ``u`` held; return the new state x_{k+1}."""
        # x_{k+1} = e^{-aT} x_k + (1 - e^{-aT}) u_k
        self.x = self.decay * self.x + (1.0 - self.decay) * np.asarray(u, dtype=float)
        return self.x

    def batch_key(self):
        """Return the layout of this filter (filters of equal layout stack)."""
        return ('LowPass', tuple(np.shape(self.x)))

    @classmethod
    def stack(cls, filters):
        """Return one filter of B runs (state (B, *shape)), see :mod:`rlses_ros.core.stacking`."""
        out = stack_like(filters, arrays=('x',), shared=('shape',))
        out.decay = stacked([f.decay for f in filters], len(filters[0].shape))
        out.frequency = stacked([f.frequency for f in filters])
        out.shape = (len(filters),) + tuple(filters[0].shape)
        return out

    def __repr__(self):
        return f'LowPass(frequency={self.frequency}, sample_time={self.sample_time}, x={self.x})'


class HighPass:
    r"""
    First-order high-pass :math:`s/(s+a)`, exact for inputs held over each sample.

    The output at step k is :math:`u_k - a\,\xi_k`, where :math:`\xi` is the state of
    :math:`1/(s+a)` (so :math:`a\xi` is the low-pass of u); it equals
    :math:`\frac{1}{s+a}[\dot u]` at :math:`t_k^+` for a piecewise-constant u.
    """

    def __init__(self, frequency, sample_time, shape=(), initial_input=0.0, name='frequency'):
        self.lowpass = LowPass(frequency, sample_time, shape, initial_input, name=name)

    @property
    def frequency(self):
        """Corner frequency in rad/s."""
        return self.lowpass.frequency

    def reset(self, initial_input=None):
        """Reset so that a constant input ``initial_input`` gives zero output."""
        self.lowpass.reset(initial_input)

    def update(self, u):
        """Return the output for input ``u`` at this step, then advance the state."""
        u = np.asarray(u, dtype=float)
        out = u - self.lowpass.x          # s/(s+a)[u] = u - a/(s+a)[u]
        self.lowpass.update(u)
        return out

    def batch_key(self):
        """Return the layout of this filter (filters of equal layout stack)."""
        return ('HighPass',) + self.lowpass.batch_key()

    @classmethod
    def stack(cls, filters):
        """Return one filter of B runs (see :meth:`LowPass.stack`)."""
        return stack_like(filters, children=('lowpass',))

    def __repr__(self):
        return f'HighPass(frequency={self.frequency}, state={self.lowpass.x})'

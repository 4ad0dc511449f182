r"""
A static map behind first-order input dynamics (section II-B plant).

.. math:: \dot x = (u - x)/\tau, \qquad y = h(x), \qquad u = \theta

An :math:`\dot x = f(x, u)`, :math:`y = h(x)` plant whose equilibria :math:`x = l(\theta) =
\theta` are exponentially stable (Assumption assump3) and whose output has its maximum at
:math:`x^* = \theta^*` (Assumption assump5).  The state update is exact for theta held over
the sample: :math:`x_{k+1} = x_k + (1 - e^{-T/\tau})(\theta_k - x_k)`.
"""

import numpy as np

from .maps import StaticMapPlant
from .plant import PlantParameterError

__all__ = ['DynamicPlant', 'lag_update']


def lag_update(t, x, u, params):
    """dx/dt = (u - x)/tau (python-control style ``updfcn``)."""
    return (np.asarray(u, dtype=float) - x) / params['tau']


class DynamicPlant(StaticMapPlant):
    """First-order lag of time constant ``tau`` (s) in front of a static map."""

    def __init__(self, map='paper_scalar', tau=0.1, theta0=None, noise_sigma=0.0,  # noqa: A002
                 seed=0, **params):
        super().__init__(map, noise_sigma, seed, **params)
        if not np.isfinite(tau) or tau <= 0:
            raise PlantParameterError(f'tau: {tau!r} is out of range: must be > 0')
        self.tau = float(tau)
        x0 = np.zeros(self.dimension) if theta0 is None or len(np.atleast_1d(theta0)) == 0 \
            else np.atleast_1d(np.asarray(theta0, dtype=float))
        if x0.size != self.dimension:
            raise PlantParameterError(f'theta0: has {x0.size} entries: must have {self.dimension}')
        self.x0 = x0
        self.state_fields = tuple(f'x_{i}' for i in range(self.dimension))
        self.x = x0.copy()

    def reset(self, seed=None):
        """Restore x = theta0 and restart the noise stream."""
        super().reset(seed)
        self.x = self.x0.copy()

    def _measure_true(self, t, theta):
        truth = {'y_true': float(self.value(self.x))}          # y = h(x)
        truth.update({f'x_{i}': float(v) for i, v in enumerate(self.x)})
        return truth

    def advance(self, t, theta, dt):
        """x_{k+1} = x_k + (1 - e^{-T/tau}) (theta_k - x_k), exact for theta held."""
        theta = np.asarray(theta, dtype=float).reshape(self.dimension)
        self.x = self.x + (-np.expm1(-dt / self.tau)) * (theta - self.x)

    def info(self):
        """Plant description including tau."""
        d = super().info()
        d['tau'] = self.tau
        return d

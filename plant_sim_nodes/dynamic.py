r"""
A static map behind first-order input dynamics (section II-B plant): ``dynamic_plant``.

.. math:: \dot x = (u - x)/\tau, \qquad y = h(x), \qquad u = \theta

An :math:`\dot x = f(x, u)`, :math:`y = h(x)` plant whose equilibria :math:`x = l(\theta) =
\theta` are exponentially stable (Assumption assump3) and whose output has its maximum at
:math:`x^* = \theta^*` (Assumption assump5).  The state update is exact for theta held over
the sample: :math:`x_{k+1} = x_k + (1 - e^{-T/\tau})(\theta_k - x_k)`.  Any map of
:mod:`plant_sim_nodes.maps` (a plug-in included) can sit behind the lag.
"""

import numpy as np
from rlses_ros.core.params import ParamSpec
from rlses_ros.core.registry import Executable
from rlses_ros.core.stacking import plain, stacked

from .maps import map_arguments, MAP_PARAMS, StaticMapPlant
from .plant import PLANT_PARAMS, PlantParameterError

__all__ = ['DynamicPlant', 'DYNAMIC_PLANT', 'build_dynamic_plant']


class DynamicPlant(StaticMapPlant):
    """First-order lag of time constant ``tau`` (s) in front of a static map."""

    def __init__(self, map='paper_scalar', tau=0.1, theta0=None, noise_sigma=0.0,  # noqa: A002
                 seed=0, **params):
        dimension = None if theta0 is None else len(np.atleast_1d(theta0)) or None
        super().__init__(map, noise_sigma, seed, dimension=dimension, **params)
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

    def state(self):
        """Return the noise stream and the lag state x."""
        return dict(super().state(), x=self.x.copy())

    def set_state(self, state):
        """Continue from :meth:`state`."""
        super().set_state(state)
        self.x = np.array(state['x'], dtype=float)

    def _measure_true(self, t, theta):
        truth = {'y_true': plain(self.value(self.x, t))}       # y = h(x)
        truth.update({f'x_{i}': plain(self.x[..., i]) for i in range(self.dimension)})
        return truth

    def advance(self, t, theta, dt):
        """x_{k+1} = x_k + (1 - e^{-T/tau}) (theta_k - x_k), exact for theta held."""
        theta = np.asarray(theta, dtype=float).reshape(self.x.shape)
        self.x = self.x + (-np.expm1(-dt / self.tau)) * (theta - self.x)

    @classmethod
    def stack(cls, plants):
        """Return B plants of one layout as one (state x (B, N), tau (B, 1))."""
        out = super().stack(plants)
        out.x, out.x0 = stacked([p.x for p in plants]), stacked([p.x0 for p in plants])
        out.tau = stacked([p.tau for p in plants], 1)
        return out

    def info(self):
        """Plant description including tau."""
        d = super().info()
        d['tau'] = self.tau
        return d


def build_dynamic_plant(p):
    """Build ``dynamic_plant`` from resolved parameters ``p``."""
    model, args = map_arguments(p)
    return DynamicPlant(model, p['tau'], p['theta0'], p['noise_sigma'], p['seed'], **args)


DYNAMIC_PLANT = Executable(
    'dynamic_plant', 'plant', tuple(PLANT_PARAMS + MAP_PARAMS + [
        ParamSpec('tau', 0.1, 'time constant of the input lag in s', low=0.0, low_open=True),
    ]), build_dynamic_plant, 'a map behind a first-order lag (time constant tau)')

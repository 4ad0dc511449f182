r"""
Static maps of the paper (section VI) and a quadratic map of any dimension.

- ``paper_scalar`` (VI-A): :math:`y = g\,(k_1(1-e^{-k_2 u}) - k_3 u)`, maximum at
  :math:`u^* = \ln(k_1 k_2/k_3)/k_2` (0.16688 with the defaults, y* = 9.4061; the paper's
  "theta* = 0.3, y* = 8.85" is not the maximum of this map: y(0.3) = 8.93).
- ``paper_vector`` (VI-B): :math:`y = \sum_i a\,2 m^*_i u^*_i u_i/(u^{*2}_i + u_i^2)`,
  maximum y* = a sum m*_i at u = u*.
- ``quadratic``: :math:`y = y^* - \tfrac12 \sum_i c_i (u_i - u^*_i)^2`.

Each map is a pure function ``value(u, params)``; :class:`StaticMapPlant` wraps it in the
:class:`~plant_sim_nodes.plant.Plant` interface with additive Gaussian measurement noise.
"""

import numpy as np

from .plant import Plant, PlantParameterError

__all__ = ['MAPS', 'StaticMapPlant', 'map_value', 'map_optimum', 'map_defaults']


def _vec(name, value, n=None, positive=False):
    arr = np.atleast_1d(np.asarray(value, dtype=float)).reshape(-1)
    if n is not None and arr.size == 1 and n > 1:
        arr = np.full(n, arr[0])
    if n is not None and arr.size != n:
        raise PlantParameterError(f'{name}: has {arr.size} entries: must have {n}')
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
        raise PlantParameterError(
            f'{name}: {arr.tolist()} is out of range: must be finite'
            + (' and > 0' if positive else ''))
    return arr


def map_defaults(name):
    """Return the default parameters of map ``name``."""
    if name == 'paper_scalar':
        return {'gain': 10.0, 'k1': 1.05, 'k2': 23.0, 'k3': 0.52}
    if name == 'paper_vector':
        return {'a': 1.0, 'm_star': [5.0, 9.0], 'u_star': [0.2, 0.3]}
    if name == 'quadratic':
        return {'y_star': 0.0, 'curvature': [1.0], 'u_star': [0.0]}
    raise PlantParameterError(f'map: {name!r} is not allowed: must be one of {sorted(MAPS)}')


def _check(name, p):
    if name == 'paper_scalar':
        for key in ('gain', 'k1', 'k2', 'k3'):
            _vec(key, p[key], 1, positive=True)
        if p['k1'] * p['k2'] <= p['k3']:
            raise PlantParameterError('k1: k1*k2 must be > k3 (else the map has no maximum '
                                      'at u > 0)')
        return 1
    if name == 'paper_vector':
        u = _vec('u_star', p['u_star'], positive=True)
        _vec('m_star', p['m_star'], u.size)
        _vec('a', p['a'], 1, positive=True)
        return u.size
    u = _vec('u_star', p['u_star'])
    _vec('curvature', p['curvature'], u.size, positive=True)
    _vec('y_star', p['y_star'], 1)
    return u.size


def map_value(name, u, p):
    """Return y = h(u) for map ``name`` with parameters ``p`` (dict)."""
    u = np.asarray(u, dtype=float)
    if name == 'paper_scalar':
        uu = u[0]
        return p['gain'] * (p['k1'] * (1.0 - np.exp(-p['k2'] * uu)) - p['k3'] * uu)
    if name == 'paper_vector':
        us = np.asarray(p['u_star'], dtype=float)
        ms = np.broadcast_to(np.asarray(p['m_star'], dtype=float), us.shape)
        return float(np.sum(p['a'] * 2.0 * ms * us * u / (us ** 2 + u ** 2)))
    us = np.asarray(p['u_star'], dtype=float)
    c = np.broadcast_to(np.asarray(p['curvature'], dtype=float), us.shape)
    return float(p['y_star'] - 0.5 * np.sum(c * (u - us) ** 2))


def map_optimum(name, p):
    """Return (u_star, y_star) of map ``name`` analytically."""
    if name == 'paper_scalar':
        u = np.log(p['k1'] * p['k2'] / p['k3']) / p['k2']            # h'(u) = 0
        return np.array([u]), float(map_value(name, [u], p))
    if name == 'paper_vector':
        us = np.asarray(p['u_star'], dtype=float)
        return us.copy(), float(p['a'] * np.sum(np.broadcast_to(p['m_star'], us.shape)))
    return np.asarray(p['u_star'], dtype=float).copy(), float(p['y_star'])


MAPS = ('paper_scalar', 'paper_vector', 'quadratic')


class StaticMapPlant(Plant):
    """y_k = h(theta_k) + noise_sigma * n_k (u = theta: the control law alpha is identity)."""

    state_fields = ()

    def __init__(self, map='paper_scalar', noise_sigma=0.0, seed=0, **params):  # noqa: A002
        if map not in MAPS:
            raise PlantParameterError(f'map: {map!r} is not allowed: must be one of {list(MAPS)}')
        p = map_defaults(map)
        unknown = set(params) - set(p)
        if unknown:
            raise PlantParameterError(
                f'{sorted(unknown)[0]}: is not a parameter of map {map!r}: allowed {sorted(p)}')
        p.update({k: v for k, v in params.items() if v is not None})
        for key in ('gain', 'k1', 'k2', 'k3', 'a', 'y_star'):
            if key in p:
                p[key] = float(np.atleast_1d(p[key])[0])
        self.map = map
        self.params = p
        n = _check(map, p)
        super().__init__(noise_sigma, seed, n)

    def value(self, u):
        """Noise-free y at input u."""
        return map_value(self.map, u, self.params)

    def _measure_true(self, t, theta):
        if theta.size != self.dimension:
            raise PlantParameterError(
                f'theta: has {theta.size} entries: must have {self.dimension}')
        return {'y_true': float(self.value(theta))}

    def optimum(self):
        """Analytic maximiser and maximum."""
        return map_optimum(self.map, self.params)

    def info(self):
        """Plant description with the map parameters."""
        d = super().info()
        params = {k: np.asarray(v).tolist() for k, v in self.params.items()}
        d.update({'map': self.map, 'params': params})
        return d

r"""
Static maps as plug-ins, and the ``static_map_plant`` that puts one behind the ES topics.

A map is found by name in the entry point group ``rlses_ros.maps`` (:func:`load_map`).
The entry point is either

- a plain callable ``h(u, t) -> float`` (u: numpy array of length N, t: time in s), a
  user's map: its optimum for the metrics is the plant parameter ``u_star`` (the
  maximiser) and ``y_star`` (the maximum; 0, the default, means h(u_star, 0)); or
- a :class:`MapModel`, a map with named parameters of its own.  The built-in maps are
  registered this way, in this package's ``setup.py``, exactly like a user's:

  - ``paper_scalar`` (VI-A): :math:`y = g\,(k_1(1-e^{-k_2 u}) - k_3 u)`, maximum at
    :math:`u^* = \ln(k_1 k_2/k_3)/k_2` (0.16688 with the defaults, y* = 9.4061);
  - ``paper_vector`` (VI-B): :math:`y = \sum_i a\,2 m^*_i u^*_i u_i/(u^{*2}_i + u_i^2)`,
    maximum y* = a sum m*_i at u = u*;
  - ``quadratic``: :math:`y = y^* - \tfrac12 \sum_i c_i (u_i - u^*_i)^2`;
  - ``power``: :math:`y = y^* - \sum_i c_i |u_i - u^*_i|^p` (``exponent`` p; p = 4: a
    flat top, whose curvature vanishes at the maximum);
  - ``rotated_quadratic``: :math:`y = y^* - \tfrac12 (u - u^*)^T Q\,\mathrm{diag}(c)\,Q^T
    (u - u^*)`, a full Hessian with eigenvalues c_i: Q is the product of the plane rotations
    by ``rotation`` rad in the planes (0, 1), (1, 2), ..., (N-2, N-1).

:class:`StaticMapPlant` wraps a map in the :class:`~plant_sim_nodes.plant.Plant`
interface with additive Gaussian measurement noise, and with the changes of
:mod:`plant_sim_nodes.changes` (the optimum moves, the output level steps or drifts): its
``plant_state`` carries the current optimum, ``theta_star_<i>`` and ``y_star`` (NaN for a
map without a known optimum).
"""

from dataclasses import dataclass
import importlib.metadata
from typing import Callable, Dict

import numpy as np
from rlses_ros.core.params import ParamSpec
from rlses_ros.core.registry import Executable
from rlses_ros.core.stacking import matvec, plain, stacked, vecdot

from .changes import change_arguments, CHANGE_PARAMS, PlantChange
from .plant import Plant, PLANT_PARAMS, PlantParameterError, stack_plants

__all__ = ['MAP_GROUP', 'MapModel', 'StaticMapPlant', 'available_maps', 'load_map',
           'MAP_PARAMS', 'STATIC_MAP_PLANT', 'paper_scalar', 'paper_vector', 'quadratic',
           'rotated_quadratic', 'power', 'rotation_matrix', 'build_static_map_plant']

#: entry point group of the maps
MAP_GROUP = 'rlses_ros.maps'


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


@dataclass(frozen=True)
class MapModel:
    """
    A map :math:`y = h(u, t; p)` with named parameters p.

    ``defaults`` are the parameters and their default values (names of plant
    parameters); ``value(u, t, p)`` evaluates the map, ``optimum(p)`` returns
    (u_star array, y_star) and ``check(p)`` raises PlantParameterError for an unusable p
    and returns the dimension N.  ``batched``: ``value`` also takes a batch, u (B, N) and
    every parameter with a leading axis (B, ...), and returns (B,) (the built-in maps do).
    """

    name: str
    defaults: Dict[str, object]
    value: Callable
    optimum: Callable
    check: Callable
    batched: bool = False


def _check_scalar(p):
    for key in ('gain', 'k1', 'k2', 'k3'):
        _vec(key, p[key], 1, positive=True)
    if p['k1'] * p['k2'] <= p['k3']:
        raise PlantParameterError('k1: k1*k2 must be > k3 (else the map has no maximum '
                                  'at u > 0)')
    return 1


def _scalar_value(u, t, p):
    uu = u[..., 0]
    return p['gain'] * (p['k1'] * (1.0 - np.exp(-p['k2'] * uu)) - p['k3'] * uu)


def _scalar_optimum(p):
    u = np.log(p['k1'] * p['k2'] / p['k3']) / p['k2']                # h'(u) = 0
    return np.array([u]), float(_scalar_value(np.array([u]), 0.0, p))


def _check_vector(p):
    u = _vec('u_star', p['u_star'], positive=True)
    _vec('m_star', p['m_star'], u.size)
    _vec('a', p['a'], 1, positive=True)
    return u.size


def _vector_value(u, t, p):
    us = np.asarray(p['u_star'], dtype=float)
    ms = np.broadcast_to(np.asarray(p['m_star'], dtype=float), us.shape)
    a = np.asarray(p['a'], dtype=float)[..., None]
    return plain(np.sum(a * 2.0 * ms * us * u / (us ** 2 + u ** 2), axis=-1))


def _vector_optimum(p):
    us = np.asarray(p['u_star'], dtype=float)
    return us.copy(), float(p['a'] * np.sum(np.broadcast_to(p['m_star'], us.shape)))


def _check_quadratic(p):
    u = _vec('u_star', p['u_star'])
    _vec('curvature', p['curvature'], u.size, positive=True)
    _vec('y_star', p['y_star'], 1)
    return u.size


def _quadratic_value(u, t, p):
    us = np.asarray(p['u_star'], dtype=float)
    c = np.broadcast_to(np.asarray(p['curvature'], dtype=float), us.shape)
    return plain(p['y_star'] - 0.5 * np.sum(c * (u - us) ** 2, axis=-1))


def _quadratic_optimum(p):
    return np.asarray(p['u_star'], dtype=float).copy(), float(p['y_star'])


def _check_power(p):
    n = _check_quadratic(p)
    if not float(np.atleast_1d(p['exponent'])[0]) > 1.0:
        raise PlantParameterError(f"exponent: {p['exponent']!r} is out of range: must be > 1")
    return n


def _power_value(u, t, p):
    us = np.asarray(p['u_star'], dtype=float)
    c = np.broadcast_to(np.asarray(p['curvature'], dtype=float), us.shape)
    e = np.asarray(p['exponent'], dtype=float)[..., None]
    return plain(p['y_star'] - np.sum(c * np.abs(u - us) ** e, axis=-1))


def rotation_matrix(n, angle):
    """Return Q = G(0, 1) G(1, 2) ... G(n-2, n-1), plane rotations by ``angle`` rad."""
    q = np.eye(n)
    c, s = np.cos(angle), np.sin(angle)
    for i in range(n - 1):
        g = np.eye(n)
        g[i, i], g[i, i + 1], g[i + 1, i], g[i + 1, i + 1] = c, -s, s, c
        q = q @ g
    return q


def _rotated_hessian(p):
    us = np.asarray(p['u_star'], dtype=float)
    c = np.broadcast_to(np.asarray(p['curvature'], dtype=float), us.shape)
    q = rotation_matrix(us.size, float(p['rotation']))
    return q @ np.diag(c) @ q.T                                      # H = Q diag(c) Q'


def _check_rotated(p):
    n = _check_quadratic(p)
    _vec('rotation', p['rotation'], 1)
    return n


def _rotated_value(u, t, p):
    d = u - np.asarray(p['u_star'], dtype=float)
    hess = p.get('_hessian')
    if hess is None:
        hess = _rotated_hessian(p)
    return plain(p['y_star'] - 0.5 * vecdot(d, matvec(hess, d)))    # y* - d' H d / 2


paper_scalar = MapModel('paper_scalar', {'gain': 10.0, 'k1': 1.05, 'k2': 23.0, 'k3': 0.52},
                        _scalar_value, _scalar_optimum, _check_scalar, batched=True)
paper_vector = MapModel('paper_vector', {'a': 1.0, 'm_star': [5.0, 9.0], 'u_star': [0.2, 0.3]},
                        _vector_value, _vector_optimum, _check_vector, batched=True)
quadratic = MapModel('quadratic', {'y_star': 0.0, 'curvature': [1.0], 'u_star': [0.0]},
                     _quadratic_value, _quadratic_optimum, _check_quadratic, batched=True)
power = MapModel('power', {'y_star': 0.0, 'curvature': [1.0], 'u_star': [0.0], 'exponent': 4.0},
                 _power_value, _quadratic_optimum, _check_power, batched=True)
rotated_quadratic = MapModel(
    'rotated_quadratic', {'y_star': 0.0, 'curvature': [1.0, 10.0], 'u_star': [0.0, 0.0],
                          'rotation': 0.5},
    _rotated_value, _quadratic_optimum, _check_rotated, batched=True)


def _user_map(name, function):
    """Wrap a plain callable h(u, t) as a MapModel with optimum u_star, y_star."""
    def check(p):
        u = _vec('u_star', p['u_star']) if len(np.atleast_1d(p['u_star'])) else None
        return None if u is None else u.size

    def optimum(p):
        if not len(np.atleast_1d(p['u_star'])):
            return None, None
        u = np.asarray(p['u_star'], dtype=float)
        y = float(p['y_star']) if p['y_star'] else float(function(u.copy(), 0.0))
        return u, y

    return MapModel(name, {'u_star': [], 'y_star': 0.0},
                    lambda u, t, p: function(u, t), optimum, check)


_entries = {}


def _map_entries():
    """Return {name: entry point} of the maps, read once per process (as the registry does)."""
    if MAP_GROUP not in _entries:
        found = {}
        for entry in importlib.metadata.entry_points(group=MAP_GROUP):
            found.setdefault(entry.name, entry)
        _entries[MAP_GROUP] = found      # (each lookup reads every installed package's
    return _entries[MAP_GROUP]           # metadata: as long as a short offline run)


def available_maps():
    """Return the names of every registered map (entry point group ``rlses_ros.maps``)."""
    return tuple(sorted(_map_entries()))


def load_map(name):
    """Return the MapModel registered as ``name``; an unknown name lists the known ones."""
    entry = _map_entries().get(name)
    if entry is not None:
        value = entry.load()
        if isinstance(value, MapModel):
            return value
        if callable(value):
            return _user_map(name, value)
        raise PlantParameterError(f'map: {name!r} ({entry.value}) is neither a MapModel nor '
                                  'a callable h(u, t)')
    raise PlantParameterError(
        f'map: {name!r} is not allowed: must be one of {list(available_maps())}')


class StaticMapPlant(Plant):
    """
    y_k = h(theta_k - s(t_k), t_k) + o(t_k) + noise_sigma * n_k (u = theta).

    s and o are the optimum shift and the output change of ``change``
    (:class:`~plant_sim_nodes.changes.PlantChange`; default: none).
    """

    def __init__(self, map='paper_scalar', noise_sigma=0.0, seed=0,  # noqa: A002
                 dimension=None, change=None, **params):
        model = map if isinstance(map, MapModel) else load_map(map)
        p = {k: (list(v) if isinstance(v, list) else v) for k, v in model.defaults.items()}
        unknown = set(params) - set(p)
        if unknown:
            raise PlantParameterError(
                f'{sorted(unknown)[0]}: is not a parameter of map {model.name!r}: allowed '
                f'{sorted(p)}')
        p.update({k: v for k, v in params.items() if v is not None})
        for key in ('gain', 'k1', 'k2', 'k3', 'a', 'y_star', 'rotation', 'exponent'):
            if key in p:
                p[key] = float(np.atleast_1d(p[key])[0])
        self.map = model.name
        self.model = model
        self.params = p
        n = model.check(p)
        if n is None:
            if dimension is None:
                raise PlantParameterError(f'u_star: map {model.name!r} needs u_star or theta0 '
                                          'for its dimension')
            n = dimension
        if model is rotated_quadratic:
            self._eval = dict(p, _hessian=_rotated_hessian(p))      # H computed once
        else:
            self._eval = p
        super().__init__(noise_sigma, seed, n)
        self.change = PlantChange(n, **(change or {}))
        star, y_star = model.optimum(p)
        self._theta_star0 = None if star is None else np.asarray(star, dtype=float)
        self._y_star0 = None if y_star is None else float(y_star)
        self.optimum_fields = tuple(f'theta_star_{i}' for i in range(n)) + ('y_star',)
        self.state_fields = self.optimum_fields

    def value(self, u, t=0.0):
        """Noise-free y at input u and time t: h(u - s(t), t) + o(t)."""
        u = np.asarray(u, dtype=float)
        return self.change.shifted_output(
            self.model.value(self.change.shifted_input(u, t), t, self._eval), t)

    def current_optimum(self, t):
        """Return (theta*(t), y*(t)) = (theta*_0 + s(t), y*_0 + o(t)); NaN if unknown."""
        if self._theta_star0 is None:
            return np.full(self.dimension, np.nan), float('nan')
        star = self._theta_star0 + self.change.optimum_shift(t) if self.change.moves \
            else self._theta_star0
        return star, self.change.shifted_output(self._y_star0, t)

    def optimum_truth(self, t):
        """Return the ``theta_star_<i>`` and ``y_star`` fields of step time t."""
        star, y_star = self.current_optimum(t)
        truth = {f'theta_star_{i}': plain(star[..., i]) for i in range(self.dimension)}
        truth['y_star'] = plain(y_star)
        return truth

    def steady_output(self, t, u):
        """Return h(u, t): the map (behind the lag of a dynamic plant, x = u at rest)."""
        return float(self.value(u, t))

    def _measure_true(self, t, theta):
        if theta.shape[-1:] != (self.dimension,):
            raise PlantParameterError(
                f'theta: has {theta.size} entries: must have {self.dimension}')
        truth = {'y_true': plain(self.value(theta, t))}
        truth.update(self.optimum_truth(t))
        return truth

    def batch_key(self):
        """Return the layout of this plant (None: its map takes no batch)."""
        if not self.model.batched or self._theta_star0 is None:
            return None
        shapes = tuple((k, np.shape(v)) for k, v in sorted(self.params.items()))
        return (type(self).__name__, self.model.name, self.dimension, shapes,
                self.change.batch_key())

    @classmethod
    def stack(cls, plants):
        """Return B plants of one layout as one (map parameters, changes, optima (B, ...))."""
        out = stack_plants(plants)
        out.params = {k: stacked([p.params[k] for p in plants]) for k in plants[0].params}
        out._eval = {k: stacked([p._eval[k] for p in plants]) for k in plants[0]._eval}
        out.change = PlantChange.stack([p.change for p in plants])
        out._theta_star0 = stacked([p._theta_star0 for p in plants])
        out._y_star0 = stacked([p._y_star0 for p in plants])
        return out

    def optimum(self):
        """Return the maximiser and the maximum of the map at t = 0."""
        return self.model.optimum(self.params)

    def info(self):
        """Plant description with the map parameters and its changes."""
        d = super().info()
        params = {k: np.asarray(v).tolist() for k, v in self.params.items()}
        d.update({'map': self.map, 'params': params, 'change': self.change.info()})
        return d


#: the map parameters of ``static_map_plant`` and ``dynamic_plant`` (names are a contract)
MAP_PARAMS = [
    ParamSpec('map', 'paper_scalar', 'static map (entry point group rlses_ros.maps)', 'string',
              choices=available_maps(), read_only=True),
    ParamSpec('gain', 10.0, 'paper_scalar: output gain', low=0.0, low_open=True),
    ParamSpec('k1', 1.05, 'paper_scalar: k1', low=0.0, low_open=True),
    ParamSpec('k2', 23.0, 'paper_scalar: k2', low=0.0, low_open=True),
    ParamSpec('k3', 0.52, 'paper_scalar: k3', low=0.0, low_open=True),
    ParamSpec('a', 1.0, 'paper_vector: a', low=0.0, low_open=True),
    ParamSpec('m_star', [], 'paper_vector: peak values m*_i (empty: [5, 9])', 'double_array'),
    ParamSpec('u_star', [], 'paper_vector / quadratic / your map: maximiser (empty: map '
              'default)', 'double_array'),
    ParamSpec('curvature', [], 'quadratic, power: coefficients c_i > 0 (empty: 1 each); '
              'rotated_quadratic: the eigenvalues of its Hessian (empty: [1, 10])',
              'double_array', low=0.0, low_open=True),
    ParamSpec('y_star', 0.0, 'quadratic / your map: maximum value (your map, 0: h(u_star))'),
    ParamSpec('exponent', 4.0, 'power: the exponent p of y = y* - sum c_i |u_i - u*_i|^p',
              low=1.0, low_open=True),
    ParamSpec('rotation', 0.5, 'rotated_quadratic: angle (rad) of the plane rotations of its '
              'Hessian'),
] + CHANGE_PARAMS


def map_arguments(p):
    """Return the map parameters of resolved plant parameters (empty list: map default)."""
    model = load_map(p['map'])
    return model, {k: p[k] for k in model.defaults
                   if not (isinstance(p[k], list) and not p[k])}


def build_static_map_plant(p):
    """Build ``static_map_plant`` from resolved parameters ``p``."""
    model, args = map_arguments(p)
    return StaticMapPlant(model, p['noise_sigma'], p['seed'], dimension=len(p['theta0']),
                          change=change_arguments(p), **args)


STATIC_MAP_PLANT = Executable(
    'static_map_plant', 'plant', tuple(PLANT_PARAMS + MAP_PARAMS), build_static_map_plant,
    'a static map y = h(theta) with Gaussian noise (paper_scalar, paper_vector, quadratic, '
    'rotated_quadratic, or your map); its optimum may move and its output level change')

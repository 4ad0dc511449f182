"""
Parameter tables of the plant nodes and the factory that builds a plant from them.

The names are part of the product contract (SPEC section 6).  Empty lists and 0.0 mean
"the model's default" (for ``u_star``, ``m_star``, ``curvature``: the map's defaults; for
``mu_max`` and ``lambda_star``: the road preset).
"""

from rlses_ros.params import COMMON, ParamSpec as _p

from .abs_wheel import ABSWheel, ROAD_PRESETS
from .dynamic import DynamicPlant
from .maps import MAPS, StaticMapPlant

__all__ = ['PLANT_PARAMS', 'make_plant', 'PLANT_KINDS']

_PLANT_COMMON = COMMON + [
    _p('noise_sigma', 0.0, 'standard deviation of the Gaussian measurement noise', low=0.0),
    _p('seed', 0, 'seed of the noise stream', 'int', low=0, high=2 ** 31 - 1),
    _p('duration', 10.0, 'length of the run in simulation seconds (0: until stopped)',
       low=0.0),
]

_MAP = [
    _p('map', 'paper_scalar', 'static map', 'string', choices=MAPS),
    _p('gain', 10.0, 'paper_scalar: output gain', low=0.0, low_open=True),
    _p('k1', 1.05, 'paper_scalar: k1', low=0.0, low_open=True),
    _p('k2', 23.0, 'paper_scalar: k2', low=0.0, low_open=True),
    _p('k3', 0.52, 'paper_scalar: k3', low=0.0, low_open=True),
    _p('a', 1.0, 'paper_vector: a', low=0.0, low_open=True),
    _p('m_star', [], 'paper_vector: peak values m*_i (empty: [5, 9])', 'double_array'),
    _p('u_star', [], 'paper_vector / quadratic: maximiser (empty: map default)',
       'double_array'),
    _p('curvature', [], 'quadratic: curvatures c_i > 0 (empty: 1 each)', 'double_array',
       low=0.0, low_open=True),
    _p('y_star', 0.0, 'quadratic: maximum value'),
]

PLANT_PARAMS = {
    'static_map_plant': _PLANT_COMMON + _MAP,
    'dynamic_plant': _PLANT_COMMON + _MAP + [
        _p('tau', 0.1, 'time constant of the input lag in s', low=0.0, low_open=True),
    ],
    'abs_wheel_plant': [s for s in _PLANT_COMMON if s.name != 'noise_sigma'] + [
        _p('noise_sigma', 0.1, 'noise on the measured acceleration dv/dt (m/s^2)', low=0.0),
        _p('mass', 400.0, 'quarter-car mass m (kg)', low=0.0, low_open=True),
        _p('radius', 0.3, 'wheel radius R (m)', low=0.0, low_open=True),
        _p('inertia', 1.7, 'wheel inertia I (kg m^2)', low=0.0, low_open=True),
        _p('bearing_friction', 0.01, 'bearing friction B', low=0.0),
        _p('road', 'wet', 'road preset (mu_max, lambda*)', 'string',
           choices=tuple(sorted(ROAD_PRESETS))),
        _p('mu_max', 0.0, 'peak friction (0: road preset)', low=0.0, high=2.0),
        _p('lambda_star', 0.0, 'slip at peak friction (0: road preset)', low=0.0, high=1.0),
        _p('v0', 30.0, 'initial speed (m/s)', low=0.0, low_open=True, high=100.0),
        _p('v_stop', 1.0, 'speed at which the stop is complete (m/s)', low=0.0, low_open=True),
        _p('slip_gain', 50.0, 'closed-loop rate c of the slip controller (1/s)', low=0.0,
           low_open=True),
        _p('substeps', 20, 'RK4 substeps per sample', 'int', low=1, high=10000),
    ],
}

PLANT_KINDS = tuple(PLANT_PARAMS)

_MAP_KEYS = {
    'paper_scalar': ('gain', 'k1', 'k2', 'k3'),
    'paper_vector': ('a', 'm_star', 'u_star'),
    'quadratic': ('y_star', 'curvature', 'u_star'),
}


def make_plant(kind, p):
    """Build the plant ``kind`` from resolved parameters ``p`` (see :data:`PLANT_PARAMS`)."""
    if kind == 'abs_wheel_plant':
        return ABSWheel(mass=p['mass'], radius=p['radius'], inertia=p['inertia'],
                        bearing_friction=p['bearing_friction'], road=p['road'],
                        mu_max=p['mu_max'] or None, lambda_star=p['lambda_star'] or None,
                        v0=p['v0'], v_stop=p['v_stop'], noise_sigma=p['noise_sigma'],
                        seed=p['seed'], slip_gain=p['slip_gain'], substeps=p['substeps'],
                        theta0=p['theta0'])
    params = {k: p[k] for k in _MAP_KEYS[p['map']] if not (isinstance(p[k], list) and not p[k])}
    if kind == 'static_map_plant':
        return StaticMapPlant(p['map'], p['noise_sigma'], p['seed'], **params)
    if kind == 'dynamic_plant':
        return DynamicPlant(p['map'], p['tau'], p['theta0'], p['noise_sigma'], p['seed'],
                            **params)
    raise ValueError(f'plant: {kind!r} is not allowed: must be one of {list(PLANT_KINDS)}')

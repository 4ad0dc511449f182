"""
Build controllers, estimators and plants from resolved node parameters.

One place turns parameter dictionaries (from a scenario file, a ROS node's declared
parameters or the simulator's overrides) into core objects, so the nodes and the offline
simulator construct exactly the same thing.
"""

from plant_sim_nodes.specs import make_plant, PLANT_PARAMS

from .controller import ESController
from .demod import DemodulationEstimator
from .params import NODE_PARAMS, resolve
from .rls import RLSGradientEstimator

__all__ = ['ALL_PARAMS', 'ESTIMATOR_KINDS', 'resolve_params', 'make_controller',
           'make_estimator', 'make_plant']

ALL_PARAMS = {'es_controller': NODE_PARAMS['controller'], **{
    k: v for k, v in NODE_PARAMS.items() if k != 'controller'}, **PLANT_PARAMS}
ESTIMATOR_KINDS = ('rls_estimator', 'demod_estimator')


def resolve_params(kind, overrides, node=''):
    """Return the validated parameters of executable ``kind`` with ``overrides`` applied."""
    if kind not in ALL_PARAMS:
        raise ValueError(f'executable: {kind!r} is not allowed: must be one of '
                         f'{sorted(ALL_PARAMS)}')
    return resolve(ALL_PARAMS[kind], overrides, node)


def _list_or_none(v):
    return v if v else None


def make_controller(p):
    """Build the ESController from resolved ``es_controller`` parameters."""
    return ESController(p['theta0'], p['sample_time'], p['gain'],
                        _list_or_none(p['dither_amplitude']),
                        _list_or_none(p['dither_frequency']), _list_or_none(p['dither_phase']),
                        _list_or_none(p['theta_min']), _list_or_none(p['theta_max']),
                        p['rate_limit'])


def make_estimator(kind, p):
    """Build the estimator from resolved ``rls_estimator`` / ``demod_estimator`` parameters."""
    n = len(p['theta0'])
    if kind == 'rls_estimator':
        return RLSGradientEstimator(n, p['sample_time'], p['forgetting'],
                                    p['initial_covariance'], p['filter_frequency'],
                                    p['covariance_max'] or None,
                                    _list_or_none(p['initial_gradient']), p['regressor'],
                                    p['model'], p['output'], p['hessian'], p['trust_radius'],
                                    _list_or_none(p['dither_amplitude']),
                                    _list_or_none(p['dither_frequency']),
                                    _list_or_none(p['dither_phase']),
                                    p['distance_forgetting'], p['input_lag'])
    if kind == 'demod_estimator':
        return DemodulationEstimator(n, p['sample_time'], p['highpass_frequency'],
                                     p['lowpass_frequency'], _list_or_none(p['dither_amplitude']),
                                     _list_or_none(p['dither_frequency']),
                                     _list_or_none(p['dither_phase']),
                                     _list_or_none(p['demod_amplitude']),
                                     _list_or_none(p['demod_frequency']),
                                     _list_or_none(p['demod_phase']))
    raise ValueError(f'estimator: {kind!r} is not allowed: must be one of {ESTIMATOR_KINDS}')

"""
``rls_estimator``: its parameter table and the builder of its three models.

``model: tracking`` (default) builds the rlses_ros design
(:class:`~rlses_ros.core.rls_tracking.TrackingRLSEstimator`); ``model: quadratic`` its
predecessor without a level of its own, change detection or lag models
(:class:`~rlses_ros.core.rls_quadratic.QuadraticRLSEstimator`); ``model: linear`` the
paper's scheme (:class:`~rlses_ros.core.rls_linear.LinearRLSEstimator`).  Parameters of the
other models are accepted and ignored, so one scenario can switch with ``model`` alone.
"""

from .errors import ParameterRangeError
from .params import ParamSpec
from .rls_linear import LinearRLSEstimator, REGRESSORS
from .rls_quadratic import HESSIANS, OUTPUTS, QuadraticRLSEstimator
from .rls_tracking import TrackingRLSEstimator
from .rls_tracking_lag import LAG_GRID

__all__ = ['PARAMS', 'MODELS', 'build']

#: 'linear': the paper's z = h' phi; 'quadratic': the local quadratic model
MODELS = ('linear', 'quadratic', 'tracking')

#: parameters of ``rls_estimator`` besides the common ones
PARAMS = [
    ParamSpec('forgetting', 0.05, 'forgetting factor beta in 1/s', low=0.0, low_open=True,
              high=1000.0),
    ParamSpec('initial_covariance', 1e6, 'P0: scalar (P0 = p0 I) or diagonal list',
              'number_or_array', low=0.0, low_open=True),
    ParamSpec('filter_frequency', 1.0, 'omega_l of the regressor filters s/(s+wl), rad/s',
              low=0.0, low_open=True),
    ParamSpec('covariance_max', 0.0, 'bound on tr(P)/N against wind-up (0: none)', low=0.0),
    ParamSpec('initial_gradient', [], 'h_theta(0) (empty: zeros)', 'double_array'),
    ParamSpec('regressor', 'filtered', "'filtered' (eq. z,phi) or 'difference' (eq. z_ydot)",
              'string', choices=REGRESSORS),
    ParamSpec('model', 'tracking', "'linear': the paper's z = h' phi; 'quadratic': local "
              'quadratic model y = c + g delta + delta H delta / 2 around theta_hat = '
              "theta - S(t); 'tracking' (default): the quadratic model with a level of its "
              'own, change detection and a bank of lag models', 'string', choices=MODELS),
    ParamSpec('output', 'newton', "'gradient': publish h_theta (the paper); 'newton': "
              "publish the safeguarded Newton step -H^-1 h_theta (model 'quadratic')",
              'string', choices=OUTPUTS),
    ParamSpec('hessian', 'full', "curvature terms of the quadratic model: 'full' or "
              "'diagonal'", 'string', choices=HESSIANS),
    ParamSpec('trust_radius', 4.0, 'cap on the Newton step, in dither amplitudes', low=0.0,
              low_open=True),
    ParamSpec('distance_forgetting', 0.3, 'quadratic model: extra forgetting per dither '
              'amplitude that theta_hat moves (data far from theta_hat lose weight)',
              low=0.0),
    ParamSpec('input_lag', 0.0, 'quadratic model: time constant (s) of the input lag of a '
              'dynamic plant; y is regressed on theta seen through 1/(tau s + 1) (0: static '
              'map)', low=0.0),
    ParamSpec('short_forgetting', 2.0, "model 'tracking': forgetting (1/s) of the "
              'short-memory twin that the change test compares with', low=0.0, low_open=True),
    ParamSpec('level_memory', 0.2, "model 'tracking': memory (s) of the output level (a "
              'random walk; 0: it forgets like the other coefficients)', low=0.0),
    ParamSpec('rate_memory', 0.3, "model 'tracking': memory (s) of the output level's rate "
              '(a random walk, c += T r before each update: the level follows a drift without '
              'lag; 0: no rate)', low=0.0),
    ParamSpec('gradient_prior', 400.0, "model 'tracking': prior variance of the gradient "
              'coefficients (dither units, RLS units)', low=0.0, low_open=True),
    ParamSpec('curvature_prior', 0.16, "model 'tracking': prior variance of the curvature "
              'coefficients (dither units; small: the curvature is learnt from the path)',
              low=0.0, low_open=True),
    ParamSpec('change_threshold', 5.0, "model 'tracking': z-score of the change test "
              '(0: no change detection)', low=0.0),
    ParamSpec('step_significance', 0.0, "model 'tracking': a step of unknown curvature is "
              'taken only while the gradient is this many standard errors from 0 (0: off)',
              low=0.0),
    ParamSpec('start_significance', 3.5, "model 'tracking': kappa of the start-up rule: until "
              'the data carry 5 % of the curvature information, the step is shrunk by '
              'min(1, (|g| / (kappa se))^4), se the standard error of g (kappa grows with '
              "N as (N(N+2)/3)^(1/4) and with the noise estimate's few first samples); "
              'within 2 dither amplitudes of the start point |g| is what a fit with a vague '
              'curvature prior carries along g, and where that fit predicts the data better '
              'it takes the step (0: off)', low=0.0),
    ParamSpec('identify_periods', 0, "model 'tracking': dither periods of data before the "
              'first step, and after a detected change (0: none)', 'int', low=0, high=100),
    ParamSpec('input_lags', [0.0], "model 'tracking': time constants (s) of the bank of lag "
              'models; the one that predicts y best publishes (0: static map)',
              'double_array', low=0.0),
    ParamSpec('lag_selection_memory', 2.0, "model 'tracking': memory (s) of the lag "
              'selection score', low=0.0, low_open=True),
    ParamSpec('noise_memory', 5.0, "model 'tracking': memory (s) of the noise estimate",
              low=0.0, low_open=True),
    ParamSpec('jump_restart', False, "model 'tracking': a level jump restarts the fit like a "
              'detected change (a plant whose whole map changes at once)', 'bool'),
    ParamSpec('lag_test', False, "model 'tracking': test the input lag on the last "
              'lag_test_memory s at each rest after an approach, and where another of '
              'lag_candidates fits y significantly better, restart every lag model from a '
              'local fit through that lag, retold it, and step from theta_hat from then on '
              '(a dynamic plant whose lag is not told; inactive for N > 2)', 'bool'),
    ParamSpec('lag_candidates', list(LAG_GRID), "model 'tracking': the lag test's candidate "
              'lags (s), at least three, strictly increasing (neighbours form the span the '
              'test asks for; the two ends are guards, never retold; the told input_lags are '
              'candidates too)', 'double_array', low=0.0, high=1e3,
              max_items=64),
    ParamSpec('lag_test_memory', 4.0, "model 'tracking': the lag test's buffer (s): the "
              'last approach and its rest', low=0.0, low_open=True, high=30.0),
    ParamSpec('rest_refit', False, "model 'tracking': once theta_hat rests after an approach "
              '(>= 2 dither amplitudes), restart every model from a fit of the last 4 s '
              'weighted by the distance of each sample from the current centre (quadratic with '
              'cubic terms, kernel width 1.5 dither amplitudes): the gradient and curvature of '
              'the landing local in position, not those of the path; only where the buffer is '
              'not quadratic and the fit has a maximum within trust_radius; a detected change '
              'empties the buffer (opt-in: it costs the re-settle ratio after an optimum step, '
              'docs)', 'bool'),
]


def _given(values):
    return values if values else None


def build(p):
    """Build the estimator of resolved ``rls_estimator`` parameters ``p``."""
    n, T = len(p['theta0']), p['sample_time']
    if p['model'] == 'linear':
        if p['output'] == 'newton':
            raise ParameterRangeError(
                "output: 'newton' needs a curvature estimate: must be used with "
                "model: 'quadratic'")
        return LinearRLSEstimator(
            n, T, forgetting=p['forgetting'], initial_covariance=p['initial_covariance'],
            filter_frequency=p['filter_frequency'], covariance_max=p['covariance_max'] or None,
            initial_gradient=_given(p['initial_gradient']), regressor=p['regressor'])
    if p['model'] == 'tracking':
        return TrackingRLSEstimator(
            n, T, forgetting=p['forgetting'], short_forgetting=p['short_forgetting'],
            level_memory=p['level_memory'], rate_memory=p['rate_memory'],
            gradient_prior=p['gradient_prior'],
            curvature_prior=p['curvature_prior'], hessian=p['hessian'],
            trust_radius=p['trust_radius'], distance_forgetting=p['distance_forgetting'],
            change_threshold=p['change_threshold'],
            step_significance=p['step_significance'],
            start_significance=p['start_significance'],
            identify_periods=p['identify_periods'], input_lags=p['input_lags'],
            lag_selection_memory=p['lag_selection_memory'], noise_memory=p['noise_memory'],
            jump_restart=p['jump_restart'], lag_test=p['lag_test'],
            lag_candidates=p['lag_candidates'], lag_test_memory=p['lag_test_memory'],
            rest_refit=p['rest_refit'])
    return QuadraticRLSEstimator(
        n, T, forgetting=p['forgetting'], initial_covariance=p['initial_covariance'],
        covariance_max=p['covariance_max'] or None,
        initial_gradient=_given(p['initial_gradient']), output=p['output'],
        hessian=p['hessian'], trust_radius=p['trust_radius'],
        distance_forgetting=p['distance_forgetting'], input_lag=p['input_lag'])

"""
Declared parameters of every rlses_ros node: one table for the nodes and the simulator.

Each node's parameters are a list of :class:`ParamSpec`.  The ROS nodes declare them with a
``ParameterDescriptor`` built from the spec (description, range) and validate every value,
at start and at run time, with :func:`validate`; the offline simulator reads the same table
to fill in defaults, so a scenario means the same thing with and without ROS.
"""

from dataclasses import dataclass, field
import math

from .errors import ParameterRangeError

__all__ = ['ParamSpec', 'NODE_PARAMS', 'validate', 'resolve', 'COMMON']


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, type, allowed range and a description."""

    name: str
    default: object
    description: str
    kind: str = 'double'          # double, double_array, number_or_array, int, string, bool,
    #                               string_array
    low: float = None
    high: float = None
    low_open: bool = False        # True: value must be > low (else >= low)
    choices: tuple = ()
    read_only: bool = False
    extra: dict = field(default_factory=dict)

    def range_text(self):
        """Human text of the allowed range ('> 0', 'in [0, 1]', "one of 'a', 'b'")."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        parts = []
        if self.low is not None:
            parts.append(('> ' if self.low_open else '>= ') + f'{self.low:g}')
        if self.high is not None:
            parts.append(f'<= {self.high:g}')
        return ' and '.join(parts) if parts else 'any value'


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def validate(spec, value, node=''):
    """
    Return ``value`` converted to the spec's type, or raise ParameterRangeError.

    The message names the node, the parameter, the value and the allowed range.
    """
    where = f'{node}.{spec.name}' if node else spec.name

    def fail(why):
        raise ParameterRangeError(f'{where}: {value!r} {why}')

    def check_number(v):
        if not _num(v):
            fail(f'is not a number: must be {spec.range_text()}')
        v = float(v)
        if math.isnan(v) or math.isinf(v):
            fail(f'is out of range: must be finite and {spec.range_text()}')
        if spec.low is not None and (v < spec.low or (spec.low_open and v == spec.low)):
            fail(f'is out of range: must be {spec.range_text()}')
        if spec.high is not None and v > spec.high:
            fail(f'is out of range: must be {spec.range_text()}')
        return v

    k = spec.kind
    if value is None and k in ('double_array', 'string_array'):
        return []           # an empty list in a ROS 2 parameter file arrives as 'not set'
    if k == 'double':
        return check_number(value)
    if k in ('double_array', 'number_or_array'):
        if _num(value):
            if k == 'double_array':
                return [check_number(value)]
            return check_number(value)
        if not isinstance(value, (list, tuple)):
            fail(f'is not a list of numbers: must be a list with entries {spec.range_text()}')
        return [check_number(v) for v in value]
    if k == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                fail(f'is not an integer: must be {spec.range_text()}')
        check_number(value)
        return int(value)
    if k == 'bool':
        if not isinstance(value, bool):
            fail('is not a bool: must be true or false')
        return value
    if k == 'string':
        if not isinstance(value, str):
            fail('is not a string')
        if spec.choices and value not in spec.choices:
            fail(f'is not allowed: must be {spec.range_text()}')
        return value
    if k == 'string_array':
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            fail('is not a list of strings')
        return list(value)
    raise AssertionError(f'unknown kind {k}')  # pragma: no cover (table error)


def _p(*args, **kw):
    return ParamSpec(*args, **kw)


#: parameters every node of a run declares (put them under ``/**`` in a scenario)
COMMON = [
    _p('mode', 'lockstep', "'lockstep': step on simulation time as fast as possible; "
       "'realtime': wall-clock timers at `rate`", 'string', choices=('lockstep', 'realtime')),
    _p('sample_time', 0.01, 'simulation step T in s (lockstep) and the discretisation step',
       low=0.0, low_open=True, high=1.0),
    _p('rate', 100.0, 'timer rate in Hz in real-time mode', low=0.0, low_open=True,
       high=10000.0),
    _p('theta0', [0.0], 'initial theta_hat; its length sets the dimension N', 'double_array'),
    _p('stale_timeout', 0.5, 'real-time mode: inputs older than this (s) are stale',
       low=0.0, low_open=True),
]

_DITHER = [
    _p('dither_amplitude', [], 'dither amplitudes a_i (empty: 0.02 each)', 'double_array',
       low=0.0),
    _p('dither_frequency', [], 'dither frequencies w_i in rad/s (empty: 30*1.3^i)',
       'double_array', low=0.0, low_open=True),
    _p('dither_phase', [], 'dither phases in rad (empty: 0)', 'double_array'),
]

NODE_PARAMS = {
    'controller': COMMON + _DITHER + [
        _p('gain', 10.0, 'controller gain k (scalar or one per component; with the default '
           'Newton output a rate in 1/s)', 'number_or_array'),
        _p('theta_min', [], 'lower bounds of theta_hat (empty: none)', 'double_array'),
        _p('theta_max', [], 'upper bounds of theta_hat (empty: none)', 'double_array'),
        _p('rate_limit', 0.0, 'max |d theta_hat/dt| per component (0: none)',
           'number_or_array', low=0.0),
        _p('wait_for_subscribers', 0, 'lockstep: start once `theta` has this many '
           'subscribers', 'int', low=0, high=100),
    ],
    'rls_estimator': COMMON + _DITHER + [
        _p('forgetting', 0.05, 'forgetting factor beta in 1/s', low=0.0, low_open=True,
           high=1000.0),
        _p('initial_covariance', 1e6, 'P0: scalar (P0 = p0 I) or diagonal list',
           'number_or_array', low=0.0, low_open=True),
        _p('filter_frequency', 1.0, 'omega_l of the regressor filters s/(s+wl), rad/s',
           low=0.0, low_open=True),
        _p('covariance_max', 0.0, 'bound on tr(P)/N against wind-up (0: none)', low=0.0),
        _p('initial_gradient', [], 'h_theta(0) (empty: zeros)', 'double_array'),
        _p('regressor', 'filtered', "'filtered' (eq. z,phi) or 'difference' (eq. z_ydot)",
           'string', choices=('filtered', 'difference')),
        _p('model', 'quadratic', "'linear': the paper's z = h' phi; 'quadratic': local "
           'quadratic model y = c + g delta + delta H delta / 2 around theta_hat = theta - S(t) '
           '(needs the dither under /**)', 'string', choices=('linear', 'quadratic')),
        _p('output', 'newton', "'gradient': publish h_theta (the paper); 'newton': publish "
           "the safeguarded Newton step -H^-1 h_theta (model 'quadratic')", 'string',
           choices=('gradient', 'newton')),
        _p('hessian', 'full', "curvature terms of the quadratic model: 'full' or 'diagonal'",
           'string', choices=('full', 'diagonal')),
        _p('trust_radius', 4.0, 'cap on the Newton step, in dither amplitudes', low=0.0,
           low_open=True),
        _p('distance_forgetting', 0.3, 'quadratic model: extra forgetting per dither amplitude '
           'that theta_hat moves (data far from theta_hat lose weight)', low=0.0),
        _p('input_lag', 0.0, 'quadratic model: time constant (s) of the input lag of a dynamic '
           'plant; y is regressed on theta seen through 1/(tau s + 1) (0: static map)',
           low=0.0),
    ],
    'demod_estimator': COMMON + _DITHER + [
        _p('highpass_frequency', 0.6, 'omega_h in rad/s', low=0.0, low_open=True),
        _p('lowpass_frequency', 0.8, 'omega_l in rad/s', low=0.0, low_open=True),
        _p('demod_amplitude', [], 'amplitudes of M(t) (empty: 2/a_i)', 'double_array'),
        _p('demod_frequency', [], 'frequencies of M(t) (empty: the dither frequencies)',
           'double_array', low=0.0, low_open=True),
        _p('demod_phase', [], 'phases of M(t) (empty: the dither phases)', 'double_array'),
    ],
}


def resolve(specs, overrides, node=''):
    """Defaults of ``specs`` updated by ``overrides`` (validated); unknown keys ignored."""
    out = {}
    for spec in specs:
        out[spec.name] = validate(spec, overrides.get(spec.name, spec.default), node)
    return out

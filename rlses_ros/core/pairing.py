"""
How an estimator pairs a measurement y with the controller sample that caused it.

The controller publishes, with every theta_k, the dither sample it added (topic ``dither``:
the unit signal u and the amplitude a, so S = a u, and the dither time).  The estimator
pairs y with the controller sample that was applied when y was measured:

- lockstep: the sample whose stamp equals y's stamp minus ``input_delay`` (a whole number
  of steps: y_k pairs with theta_{k-m}, m = input_delay / T; the first m steps have no
  sample and hold the estimate);
- real time: the newest sample stamped at or before y's stamp minus ``input_delay`` (the
  sample the plant held when it measured y, for a plant whose output responds
  ``input_delay`` s after its input changes: a transport delay or a network link).

The offline simulator (:mod:`rlses_ros.core.simulator`) pairs the same way in lockstep.
"""

import collections

from .errors import ParameterRangeError
from .params import ParamSpec
from .timebase import step_ns

__all__ = ['PAIRING_PARAMS', 'delay_ns', 'delay_steps', 'HeldSamples']

#: parameters of every estimator executable (besides its own table)
PAIRING_PARAMS = [
    ParamSpec('input_delay', 0.0, "s from the controller's sample to the y it causes "
              '(transport delay; lockstep: a whole number of sample_time steps); y is paired '
              'with the sample stamped input_delay before it', low=0.0, high=60.0,
              read_only=True),
]


def delay_steps(input_delay, sample_time):
    """
    Return input_delay in whole steps of ``sample_time`` (lockstep).

    Raises ParameterRangeError if it is not a whole number of steps.
    """
    steps = round(float(input_delay) / float(sample_time))
    if abs(steps * step_ns(sample_time) - step_ns(input_delay)) > 1:
        raise ParameterRangeError(
            f'input_delay: {input_delay!r} is out of range: must be a whole number of '
            f'sample_time steps ({sample_time!r} s) in lockstep mode')
    return int(steps)


def delay_ns(params):
    """Return the pairing delay in ns of resolved estimator parameters ``params``."""
    if params['mode'] == 'lockstep':
        return delay_steps(params['input_delay'], params['sample_time']) * step_ns(
            params['sample_time'])
    return step_ns(params['input_delay'])


class HeldSamples:
    """
    Real time: the controller's recent samples (theta and dither of one stamp), in order.

    :meth:`find` returns the newest complete sample stamped at or before a time, the one a
    plant that holds its newest input applied then.
    """

    def __init__(self, keep=1024):
        self.samples = collections.OrderedDict()     # stamp -> [theta, (t, dither)]
        self.keep = keep

    def put(self, ns, index, value):
        """Store ``value`` (0: theta, 1: (t, dither)) of stamp ``ns``; False if too old."""
        entry = self.samples.get(ns)
        if entry is None:
            if self.samples and ns < next(reversed(self.samples)):
                return False                         # older than the newest: out of order
            entry = self.samples[ns] = [None, None]
            if len(self.samples) > self.keep:
                self.samples.popitem(last=False)
        entry[index] = value
        return True

    def find(self, ns):
        """Return (stamp, theta, (t, dither)) of the newest complete sample <= ns, or None."""
        for stamp, (theta, dither) in reversed(self.samples.items()):
            if stamp <= ns and theta is not None and dither is not None:
                return stamp, theta, dither
        return None

"""
The sizes a run may have: its number of steps and its dimension N.

Every step of a run is a row of the offline simulator's arrays, of the run monitor's live
arrays and of the record, so a run is limited to :data:`MAX_STEPS` steps (lockstep:
duration / sample_time; real time: duration x rate); at the speeds measured on a small
machine that is an hour or more of wall time and about half a gigabyte of record.  The
dimension N (the length of ``theta0``) is limited to :data:`MAX_DIMENSION`: the linear RLS
keeps an (N+1) x (N+1) covariance and the classical estimator N filters, so that costs
little; the quadratic RLS with a full Hessian regresses on 1 + N + N(N+1)/2 coefficients,
its covariance and every update grow with the square of that, so it is limited further to
N <= :data:`MAX_FULL_QUADRATIC_DIMENSION` (measured in docs/design.md, "Limits").
"""

from .errors import ParameterRangeError

__all__ = ['MAX_STEPS', 'MAX_DIMENSION', 'MAX_FULL_QUADRATIC_DIMENSION', 'check_steps']

#: steps of one run at most
MAX_STEPS = 1_000_000
#: entries of theta0 at most
MAX_DIMENSION = 100
#: N at most for the quadratic RLS with hessian 'full' (496 coefficients)
MAX_FULL_QUADRATIC_DIMENSION = 30


def check_steps(duration, step, where='plant.duration', unit='sample_time'):
    """Raise ParameterRangeError if ``duration`` / ``step`` exceeds :data:`MAX_STEPS`."""
    if duration and duration / step > MAX_STEPS:
        raise ParameterRangeError(
            f'{where}: {duration!r} is out of range: must be <= {MAX_STEPS * step:g} s '
            f'(at most {MAX_STEPS} steps of {unit} {step:g} s; 0: endless)')

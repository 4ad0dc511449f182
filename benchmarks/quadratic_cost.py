"""
Milliseconds per update of the quadratic RLS with a full Hessian, by dimension N.

The basis of :data:`rlses_ros.core.limits.MAX_FULL_QUADRATIC_DIMENSION`: the model has
1 + N + N(N+1)/2 coefficients and every update costs their square.  Prints, for each N,
the coefficients, the size of the covariance and the mean time of an update (up to 200
updates or 1 s each, in this process).

    .venv/bin/python benchmarks/quadratic_cost.py [--beyond-limit] [N ...]

``--beyond-limit`` lifts the limit in this process, to measure what it keeps out.
"""

import sys
import time

import numpy as np
from rlses_ros.core.dither import Dither
from rlses_ros.core.registry import build, resolve_params


def update_ms(n):
    """Return the mean ms of one update of the full quadratic RLS of dimension ``n``."""
    frequencies = [10.0 + i for i in range(n)]
    p = resolve_params('rls_estimator', {'theta0': [0.0] * n, 'model': 'quadratic',
                                         'hessian': 'full', 'dither_amplitude': [0.02] * n,
                                         'dither_frequency': frequencies}, 'estimator')
    estimator = build('rls_estimator', p)
    dither = Dither(n, [0.02] * n, frequencies)
    theta_hat = np.zeros(n)
    start, k = time.perf_counter(), 0
    while time.perf_counter() - start < 1.0 and k < 200:
        t = 0.01 * k
        sample = dither.sample(t)
        theta = theta_hat + sample.value
        estimator.update(t, -float(np.sum((theta - 0.3) ** 2)), theta, sample)
        k += 1
    return 1e3 * (time.perf_counter() - start) / k


def main(argv):
    """Print the table for the dimensions in ``argv`` (default 2 10 20 30)."""
    if '--beyond-limit' in argv:
        argv = [a for a in argv if a != '--beyond-limit']
        import rlses_ros.core.rls_quadratic as quadratic
        quadratic.MAX_FULL_QUADRATIC_DIMENSION = 10 ** 6
    for n in [int(a) for a in argv] or [2, 10, 20, 30]:
        coefficients = 1 + n + n * (n + 1) // 2
        print(f'N = {n:3d}: {coefficients:5d} coefficients, covariance '
              f'{coefficients ** 2 * 8 / 1e6:7.2f} MB, {update_ms(n):8.2f} ms per update')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))

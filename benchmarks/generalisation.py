"""
The generalisation sweep of benchmarks/monte_carlo.py: quadratic maps of any dimension.

The default design (declared defaults of rls_estimator and es_controller) on
y = 5 - sum_i c (u_i - u*_i)^2 / 2, dimension 1..5, curvature c in {1, 10, 100, 1000},
sigma 0.05, 30 s, u* uniform in [-1, 1], theta0 = u* +- 0.3 per component; the dither
amplitude 0.02 ('default') or sqrt(2 sigma / c) ('scaled').  Settling is absolute: every
component within +-0.02 of u*.
"""

import numpy as np
from rlses_ros.analysis.metrics import compute_metrics, settle_time

#: generalisation sweep
GEN_DIMS = (1, 2, 3, 4, 5)
GEN_CURVATURES = (1.0, 10.0, 100.0, 1000.0)
GEN_SIGMA = 0.05
GEN_DURATION = 30.0
GEN_Y_STAR = 5.0
GEN_OFFSET = 0.3
GEN_TOL = 0.02
GEN_DEFAULT_AMPLITUDE = 0.02
GEN_TEMPLATE = """
/**:
  ros__parameters:
    theta0: {theta0}
    dither_amplitude: {amplitude}
plant:
  ros__parameters:
    map: quadratic
    u_star: {u_star}
    curvature: {curvature}
    y_star: {y_star}
    noise_sigma: {sigma}
    duration: {duration}
estimator:
  ros__parameters:
    hessian: {hessian}
"""


def gen_case(n, seed):
    """Return (u_star, theta0) of sweep case (n, seed): u* in [-1, 1], 0.3 away per component."""
    rng = np.random.default_rng(1000 + seed + 17 * n)
    u_star = rng.uniform(-1.0, 1.0, n).round(3)
    theta0 = (u_star + rng.choice([-1.0, 1.0], n) * GEN_OFFSET).round(3)
    return u_star.tolist(), theta0.tolist()


def gen_amplitude(c, dither):
    """Return the dither amplitude: 0.02 ('default') or sqrt(2 sigma / c) ('scaled')."""
    if dither == 'default':
        return GEN_DEFAULT_AMPLITUDE
    return round(float(np.sqrt(2.0 * GEN_SIGMA / c)), 4)


def gen_text(n, c, seed, dither, hessian):
    """Return the scenario text of sweep case (n, c, seed, dither, hessian)."""
    u_star, theta0 = gen_case(n, seed)
    return GEN_TEMPLATE.format(theta0=theta0, amplitude=[gen_amplitude(c, dither)] * n,
                               u_star=u_star, curvature=[c] * n, y_star=GEN_Y_STAR,
                               sigma=GEN_SIGMA, duration=GEN_DURATION, hessian=hessian)


def gen_metrics(r):
    """Metrics of a generalisation run: settling is absolute, every component within 0.02."""
    u_star = np.asarray(r.plant_info['theta_star'])
    m = compute_metrics(r)
    err = r.theta_hat - u_star
    st = settle_time(r.t, err, np.zeros(u_star.size), tol=GEN_TOL)   # absolute band +-0.02
    finite = bool(np.all(np.isfinite(r.theta_hat)))
    return {'settle_time': np.inf if st is None or not finite else float(st),
            'final_error': float(m['final_error']) if finite else np.inf,
            'y_loss': float(m['y_loss']) if finite else np.inf,
            'diverged': float(not finite)}

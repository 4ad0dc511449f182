# Literal paper reading, scalar RLS-ES (VI-A, eqs. z,phi and siso_static_rls-rls3):
# k 0.01, p0 1e3, beta 0.98, theta0 0.01, sigma 0.05, NO dither (section IV uses none).
# Paper silent: omega_l of eq. z,phi -> 0.8 rad/s (the value of the classical omega_l);
# h(0) = 0 (initial_gradient empty). With h(0) = 0 and no dither phi stays 0 and theta never
# moves: this file shows it. No covariance bound (the paper's law).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.0]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: static_map_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    map: paper_scalar
    noise_sigma: 0.05
    seed: 1
    duration: 20.0
estimator:
  ros__parameters:
    model: linear
    output: gradient
    regressor: filtered
    filter_frequency: 0.8
    forgetting: 0.98
    initial_covariance: 1000.0
    covariance_max: 0.0
controller:
  ros__parameters:
    gain: 0.01

# Literal paper reading, vector RLS-ES (VI-B, eqs. siso_static_rls11-31, miso):
# u0 [0.1, 0.1], k [0.01, 0.01], P0 1e4, beta 0.98, S = [0.01 sin 7t, 0.01 sin 10t], sigma 0.05.
# Paper silent: omega_l 0.8 rad/s, h(0) = 0.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.1, 0.1]
    dither_amplitude: [0.01, 0.01]
    dither_frequency: [7.0, 10.0]
rlses_run:
  ros__parameters:
    plant: static_map_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    map: paper_vector
    noise_sigma: 0.05
    seed: 1
    duration: 30.0
estimator:
  ros__parameters:
    model: linear
    output: gradient
    regressor: filtered
    filter_frequency: 0.8
    forgetting: 0.98
    initial_covariance: 10000.0
    covariance_max: 0.0
controller:
  ros__parameters:
    gain: [0.01, 0.01]

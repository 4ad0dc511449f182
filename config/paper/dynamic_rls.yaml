# Literal paper reading, scalar RLS-ES on the dynamic plant (IV-B: 'applies unchanged'):
# the numbers of VI-A (k 0.01, p0 1e3, beta 0.98, no dither), omega_l 0.8, h(0) = 0.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.0]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: dynamic_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    map: paper_scalar
    tau: 0.1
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

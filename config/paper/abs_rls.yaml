# Literal paper reading, ABS RLS-ES (VI-C): beta 0.95, k = -0.01 in the paper's traction sign
# convention (slip and mu negative while braking) = +0.01 in the braking convention of the
# plant (lambda, mu >= 0; plant_sim_nodes/abs_wheel.py). Paper silent: p0 -> 1e3 (VI-A),
# omega_l 0.8, no dither (scalar scheme), initial slip reference 0.05.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.05]
    dither_amplitude: [0.0]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: abs_wheel_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    road: wet
    v0: 30.0
    v_stop: 1.0
    noise_sigma: 0.1
    seed: 1
    duration: 20.0
estimator:
  ros__parameters:
    model: linear
    output: gradient
    regressor: filtered
    filter_frequency: 0.8
    forgetting: 0.95
    initial_covariance: 1000.0
    covariance_max: 0.0
controller:
  ros__parameters:
    gain: 0.01

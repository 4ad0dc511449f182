# Vector static map (paper VI-B), default rlses_ros RLS-ES design.
# y = sum_i 2 m*_i u*_i u_i / (u*_i^2 + u_i^2), u* = [0.2, 0.3], y* = 14.
# Paper values kept: u0 [0.1, 0.1], dither frequencies 7 and 10 rad/s, sigma 0.05, P0 1e4
# is not used (the quadratic model's P0 is in dither units, 1e3 as in the scalar case).
# Chosen: dither amplitude 0.02 (paper 0.01: too small to identify the curvature under the
# noise), quadratic model + Newton output, forgetting 0.2 + distance forgetting 2, gain 10
# (a rate, 1/s, see scalar_rls.yaml).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.1, 0.1]
    dither_amplitude: [0.02, 0.02]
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
    model: quadratic
    output: newton
    hessian: full
    forgetting: 0.2
    distance_forgetting: 2.0
    initial_covariance: 1000.0
    covariance_max: 1000000.0
    trust_radius: 4.0
    significance: 1.0
    curvature_confidence: 2.0
controller:
  ros__parameters:
    gain: 10.0

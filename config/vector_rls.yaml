# Vector static map (paper VI-B), the rlses_ros default RLS-ES design.
# y = sum_i a 2 m*_i u*_i u_i / (u*_i^2 + u_i^2), m* = [5, 9], u* = [0.2, 0.3]: maximum
# y* = 14 at u = u*.
# Kept from the paper: u0 = [0.1, 0.1], sigma 0.05.
# Replaced (see scalar_rls.yaml for the reasons, the same defaults serve every map): dither
# amplitude 0.02 (paper 0.01) at 30 and 39 rad/s (the default 30 * 1.3^i; paper 7 and 10:
# S(t) = [a sin 30t, a sin 39t]), trust radius 4 dither amplitudes, the quadratic model with
# a full 2x2 curvature (6 RLS coefficients), the Newton output, beta 0.05 + distance
# forgetting 0.3, P0 1e6 I, k = 10 1/s
# (the paper's k = [0.01, 0.01] and P0 = 1e4 belong to its linear model: config/paper/).
# Measured (20 seeds, benchmarks/monte_carlo.py --seeds 20): settle (+-2 % in every
# component) median 0.80 s, worst 7.56 s, y_loss 0.161 %.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.1, 0.1]
    dither_amplitude: [0.02, 0.02]
    dither_frequency: [30.0, 39.0]
rlses_run:
  ros__parameters:
    plant: static_map_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    map: paper_vector
    noise_sigma: 0.05
    seed: 1
    duration: 20.0
estimator:
  ros__parameters:
    model: quadratic
    output: newton
    hessian: full
    forgetting: 0.05
    distance_forgetting: 0.3
    initial_covariance: 1000000.0
    trust_radius: 4.0
controller:
  ros__parameters:
    gain: 10.0

# Scalar static map (paper VI-A), default rlses_ros RLS-ES design.
# Map y = 10 (1.05 (1 - e^{-23 u}) - 0.52 u): maximum at u* = 0.16688, y* = 9.4061 (the
# paper's "theta* = 0.3, y* = 8.85" is not on this map: y(0.3) = 8.93).
# Paper values kept: theta0 0.01, noise sigma 0.05, T 0.01 s.
# Chosen where the paper is silent or its scheme cannot work (docs/paper_reproduction.md):
# - dither 0.02 sin 7t: the paper's scalar scheme has no dither, and with h(0) = 0 nothing
#   moves (z = h phi with phi = 0). 0.02 is the smallest amplitude that identifies the
#   curvature under sigma 0.05 (dither loss 1/4 |h''| a^2 = 0.12 % of y*).
# - model quadratic + output newton: local quadratic RLS around theta_hat, Newton step with
#   saddle-free / trust-region / significance safeguards (rlses_ros/rls.py).
# - forgetting 0.2 1/s plus distance_forgetting 2 per dither amplitude moved: short memory
#   while theta_hat moves (the local model stays local), long memory at rest (noise).
# - gain 10 1/s: with the Newton output k is a rate, theta_hat' = k (theta* - theta_hat).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
    dither_frequency: [7.0]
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

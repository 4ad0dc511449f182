# Scalar static map (paper VI-A), the rlses_ros default RLS-ES design.
# Map y = 10 (1.05 (1 - e^{-23 u}) - 0.52 u): maximum at u* = ln(k1 k2/k3)/k2 = 0.16688,
# y* = 9.4061. The paper's "theta* = 0.3, y* = 8.85" is not on this map (y(0.3) = 8.93).
# Kept from the paper: theta0 0.01, noise sigma 0.05, the map constants. Sample time 0.01 s
# (the paper is continuous; 100 Hz resolves the 30 rad/s dither with 21 samples a period).
# Replaced, because the paper's scalar scheme cannot work as written (docs/paper_reproduction.md):
# - dither 0.02 sin 30t: the paper's scalar scheme has none, and with h(0) = 0, phi = 0 and
#   nothing ever moves. 0.02 costs 1/4 |h''| a^2 = 0.13 % of y* (target: y_loss <= 0.5 %).
#   30 rad/s (the paper's vector example uses 7 and 10): about 5 dither periods per second
#   of data, so the local model is identified during the approach; a static map allows any
#   frequency the sampling resolves.
# - model quadratic: the same RLS (eqs. siso_static_rls1-3, sampled exactly) fits
#   y = c + g d + h d^2/2 around theta_hat (d = theta - theta_hat), re-centred exactly as
#   theta_hat moves. The curvature is learned mostly from the path theta_hat travels.
# - output newton: the estimator publishes the step -g/h (capped at trust_radius = 4 dither
#   amplitudes, uphill when h is not clearly negative) in place of the gradient, so the
#   controller law theta_hat' = k * (estimator output) is unchanged and k is a rate (1/s):
#   the same k = 10 works for any curvature.
# - forgetting beta 0.05 1/s (the paper's 0.98 forgets the data of the approach too slowly
#   for a quadratic fit of this exponential map but far too fast to average the noise at
#   rest) plus distance_forgetting 0.3 per dither amplitude theta_hat moves: memory is short
#   while moving (the local model stays local) and long at rest (20 s: noise is averaged).
# - P0 = 1e6 I: a vague prior (the paper's p0 = 1e3 belongs to its linear model).
# Measured (20 seeds, benchmarks/monte_carlo.py --seeds 20): settle (+-2 %) median 0.21 s,
# worst 0.21 s, y_loss 0.127 %.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
    dither_frequency: [30.0]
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
    forgetting: 0.05
    distance_forgetting: 0.3
    initial_covariance: 1000000.0
    trust_radius: 4.0
controller:
  ros__parameters:
    gain: 10.0

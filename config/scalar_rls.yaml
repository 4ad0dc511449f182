# Scalar static map (paper VI-A), the rlses_ros default RLS-ES design (model: tracking).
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
# - model tracking: the same RLS (eqs. siso_static_rls1-3, sampled exactly) fits a local
#   quadratic y = c + g d + h (d^2/2 - 1/4) around theta_hat in dither units, re-centred
#   exactly as theta_hat moves, publishes the safeguarded Newton step (capped at
#   trust_radius = 4 dither amplitudes), so the controller law theta_hat' = k * output is
#   unchanged and k = 10 1/s is a rate. What makes it track (every default of
#   rls_estimator, the same on every static map): the level c has its own 0.2 s memory
#   (output offsets and drifts), a short-memory twin (0.5 s) against which a change test
#   runs at rest (a moved optimum restarts the fit), the level's prior mean is the first
#   sample (large y*); until the data carry 5 % of the curvature information the step is
#   shrunk by min(1, (|g| / (3.5 se))^4), and within 2 dither amplitudes of the start point
#   to what a fit with a vague curvature prior carries along g (start_significance: no
#   start-up kick at theta* on a gradient that is noise or the prior's curvature; median
#   kick 2.2 -> 0.40 dither amplitudes, noise-free 1.7 -> 0.40).
# - forgetting beta 0.05 1/s plus distance_forgetting 0.3 per dither amplitude theta_hat
#   moves: memory is short while moving (the local model stays local) and long at rest
#   (20 s: noise is averaged).
# Measured: docs/paper_reproduction.md (benchmarks/monte_carlo.py, benchmarks/tracking.py).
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
    model: tracking
    forgetting: 0.05
    distance_forgetting: 0.3
    trust_radius: 4.0
controller:
  ros__parameters:
    gain: 10.0

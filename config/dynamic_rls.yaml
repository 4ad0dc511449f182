# Dynamic plant (section II-B / IV-B): the scalar map of VI-A behind a first-order lag,
# x' = (u - x)/tau, tau = 0.1 s, y = h(x). The paper gives no dynamic example; this one
# keeps the VI-A map, theta0 and noise so the two studies compare.
# The default design of scalar_rls.yaml, with two choices for the lag:
# - input_lag 0.1 s: the estimator regresses y on theta seen through 1/(tau s + 1), the
#   designer's estimate of the plant's time constant (as a classical ES design uses the
#   plant's bandwidth to place its dither and filters). Measured sensitivity (20 seeds,
#   benchmarks/monte_carlo.py --lag-sensitivity): input_lag 0 and 0.05 never settle within
#   +-2 %, 0.2 settles slowly (median 11.95 s); y_loss 0.12-0.31 %.
# - dither 3 rad/s (phase lag 17 deg through the plant) instead of the default 30 rad/s (72 deg).
# - trust_radius 2 dither amplitudes (default 4): the larger Newton steps drive the lag into
#   a limit cycle around the optimum (measured, 20 seeds: never settles, final error 0.008).
# Measured (20 seeds): settle median 1.06 s, worst 2.65 s, y_loss 0.12 %.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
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
    model: quadratic
    output: newton
    forgetting: 0.05
    distance_forgetting: 0.3
    initial_covariance: 1000000.0
    trust_radius: 2.0
    input_lag: 0.1
controller:
  ros__parameters:
    gain: 10.0

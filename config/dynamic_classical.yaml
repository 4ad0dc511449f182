# Literal paper reading, classical ES on the dynamic plant: the paper gives no dynamic example;
# the VI-A numbers are used (k 0.08, wh 0.6, wl 0.8, S = 0.01 sin 3t, M = sin 3t).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.01]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: dynamic_plant
    estimator: demod_estimator
plant:
  ros__parameters:
    map: paper_scalar
    tau: 0.1
    noise_sigma: 0.05
    seed: 1
    duration: 20.0
estimator:
  ros__parameters:
    highpass_frequency: 0.6
    lowpass_frequency: 0.8
controller:
  ros__parameters:
    gain: 0.08

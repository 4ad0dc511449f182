# Literal paper reading, classical ES (VI-B): k [0.02, 0.01], wh 0.6, wl 0.8,
# S = [0.01 sin t, 0.01 sin 2t], M = [4.5 sin 5t, 11 sin 5t]: demodulating at 5 rad/s a
# dither at 1 and 2 rad/s averages to zero, so this scheme has no gradient information.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.1, 0.1]
    dither_amplitude: [0.01, 0.01]
    dither_frequency: [1.0, 2.0]
rlses_run:
  ros__parameters:
    plant: static_map_plant
    estimator: demod_estimator
plant:
  ros__parameters:
    map: paper_vector
    noise_sigma: 0.05
    seed: 1
    duration: 30.0
estimator:
  ros__parameters:
    highpass_frequency: 0.6
    lowpass_frequency: 0.8
    demod_amplitude: [4.5, 11.0]
    demod_frequency: [5.0, 5.0]
controller:
  ros__parameters:
    gain: [0.02, 0.01]

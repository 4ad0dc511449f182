# Literal paper reading, classical ES (VI-A, eqs. MISO, grad1, grad2): k 0.08,
# omega_h 0.6, omega_l 0.8, S = 0.01 sin 3t, M = sin 3t (amplitude 1, not section III's 2/a = 200).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.01]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: static_map_plant
    estimator: demod_estimator
plant:
  ros__parameters:
    map: paper_scalar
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

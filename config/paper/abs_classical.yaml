# Literal paper reading, classical ES on ABS (VI-C): a 0.01, omega 3, wh 0.6, wl 0.8, k 6;
# M = (2/a) sin 3t (section III; VI-C gives no M). Initial slip reference 0.05 (paper silent).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.05]
    dither_amplitude: [0.01]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: abs_wheel_plant
    estimator: demod_estimator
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
    highpass_frequency: 0.6
    lowpass_frequency: 0.8
controller:
  ros__parameters:
    gain: 6.0

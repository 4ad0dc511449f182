# Classical ES (section III, eqs. MISO, grad1, grad2) tuned for the fairest comparison:
# M = (2/a) sin(w t) (section III). Tuned by 'benchmarks/monte_carlo.py --tune-classical'
# (grid over k, a in {0.01, 0.02, 0.04}, w in {3, 7} rad/s, wh in {0.6, 2}, wl in {0.8, 2},
# 6 seeds, criterion: median settle time (ABS: slip settle); ties: final error).
# Best: k 0.01, a 0.02, w 7, wh 0.6, wl 2 (median slip settle 3.8 s on 6 seeds).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.05]
    dither_amplitude: [0.02]
    dither_frequency: [7.0]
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
    lowpass_frequency: 2.0
controller:
  ros__parameters:
    gain: 0.01

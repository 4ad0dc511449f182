# Classical ES (section III, eqs. MISO, grad1, grad2) tuned for the fairest comparison:
# M = (2/a) sin(w t) (section III; the paper's VI-A M = sin 3t and VI-B M at 5 rad/s are in
# config/paper/). Tuned by 'benchmarks/monte_carlo.py --tune-classical' (grid over the gain
# k, dither amplitude a in {0.01, 0.02, 0.04}, frequency w in {3, 7} rad/s, wh in {0.6, 2},
# wl in {0.8, 2}, 6 seeds, criterion: median settle time; ties: final error).
# Best: k 0.004, a 0.02, w 7, wh 2, wl 2 (median settle 5.5 s on 6 seeds).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
    dither_frequency: [7.0]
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
    highpass_frequency: 2.0
    lowpass_frequency: 2.0
controller:
  ros__parameters:
    gain: 0.004

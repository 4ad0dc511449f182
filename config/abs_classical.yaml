# Classical ES (section III, eqs. MISO, grad1, grad2) tuned for the fairest comparison: M = (2/a)
# sin(w t) (section III; the paper's own numbers are in config/paper/). Tuned by
# 'benchmarks/monte_carlo.py --tune-classical --studies abs' (grid: k = 0.02 * {0.5, 1, 2, 4, 8},
# dither amplitude a in {0.01, 0.02, 0.04}, frequency w in {3, 7, 20, 30} rad/s, wh in {0.6, 2, 6},
# wl in {0.8, 2, 4}: 540 points, seeds 1..6, criterion: median settle time of the slip estimate
# (theta_hat within +-5 % of lambda*, the paper's "slip ratio estimation"); ties: final error). A
# faster dither allows faster filters, the freedom the RLS design uses too.
# Best: k 0.02, a 0.01, w 20, wh 6, wl 4. Measured (20 seeds, benchmarks/monte_carlo.py --seeds
# 20): slip estimate settle median 0.51 s, worst 2.81 s; distance ratio 1.032; wheel slip within
# +-5 % of lambda* 52 % of the time after 1.5 s. docs/paper_reproduction.md, "Classical tuning".
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.05]
    dither_amplitude: [0.01]
    dither_frequency: [20.0]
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
    highpass_frequency: 6.0
    lowpass_frequency: 4.0
controller:
  ros__parameters:
    gain: 0.02

# Classical ES (section III, eqs. MISO, grad1, grad2) tuned for the fairest comparison:
# M = (2/a) sin(w t) (section III; the paper's own numbers are in config/paper/). Tuned by
# 'benchmarks/monte_carlo.py --tune-classical --studies abs' (grid: k = 0.02 * {0.5, 1, 2, 4,
# 8}, dither amplitude a in {0.01, 0.02, 0.04}, frequency w in {3, 7, 20, 30} rad/s, wh in
# {0.6, 2, 6}, wl in {0.8, 2, 4}: 540 points, 6 seeds, criterion: median settle time of the
# slip estimate (theta_hat within +-5 % of lambda*: the paper's "slip ratio estimation");
# ties: final error).
# Best: k 0.02, a 0.01, w 20, wh 6, wl 4 (median slip estimate settle 0.51 s on 6 seeds;
# 20 seeds: 0.51 s, distance ratio 1.032, wheel slip in band 52 % of the time).
# The first grid (w in {3, 7}, wh in {0.6, 2}, wl in {0.8, 2}, criterion the wheel's
# slip_settle_time) chose k 0.01, a 0.02, w 7, wh 0.6, wl 2: slip estimate 3.39 s,
# distance ratio 1.045. Tuned on the wheel slip with the new grid: k 0.08, a 0.02, w 30,
# wh 2, wl 4: slip estimate 1.36 s, distance ratio 1.026, in band 26 %.
# '--wide-grid' (w 30-60 rad/s, wh 6-12): best slip estimate 0.61 s on 6 seeds: not adopted.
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

# Classical ES (section III, eqs. MISO, grad1, grad2) tuned for the fairest comparison: M = (2/a)
# sin(w t) (section III; the paper's own numbers are in config/paper/). Tuned by
# 'benchmarks/monte_carlo.py --tune-classical' (grid: k = 0.002 * {0.5, 1, 2, 4, 8}, dither
# amplitude a in {0.01, 0.02, 0.04}, frequency w in {3, 7, 20, 30} rad/s, wh in {0.6, 2, 6}, wl in
# {0.8, 2, 4}: 540 points, seeds 1..6, criterion: median settle time; ties: final error). A faster
# dither allows faster filters, the freedom the RLS design uses too.
# Best: k 0.002, a 0.02, w 30, wh 6, wl 2. Measured (20 seeds, benchmarks/monte_carlo.py --seeds
# 20): settle median 2.46 s, worst never (outside the +-2 % band at the end of one run), y_loss
# 0.127 %. The search and what it found on the way: docs/paper_reproduction.md, "Classical tuning".
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
    dither_frequency: [30.0]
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
    highpass_frequency: 6.0
    lowpass_frequency: 2.0
controller:
  ros__parameters:
    gain: 0.002

# Classical ES (section III, eqs. MISO, grad1, grad2) tuned for the fairest comparison: M = (2/a)
# sin(w t) (section III; the paper's own numbers are in config/paper/). Tuned by
# 'benchmarks/monte_carlo.py --tune-classical' (grid: k = 0.002 * {0.5, 1, 2, 4, 8}, dither
# amplitude a in {0.01, 0.02, 0.04}, frequency w in {3, 7, 20, 30} rad/s (components w and 1.37 w),
# wh in {0.6, 2, 6}, wl in {0.8, 2, 4}: 540 points, seeds 1..6, criterion: median settle time;
# ties: final error). Its winner sat on the grid's edge; '--tune-classical --wide-grid' (w in {30,
# 45, 60}, wh in {6, 12}, wl in {2, 4, 8}) searched on. A faster dither allows faster filters, the
# freedom the RLS design uses too.
# Best: k 0.004, a 0.02, w [60, 82.2], wh 12, wl 2. Measured (20 seeds, benchmarks/monte_carlo.py
# --seeds 20): settle median 3.78 s, worst 23.9 s, y_loss 0.162 %. docs/paper_reproduction.md,
# "Classical tuning".
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.1, 0.1]
    dither_amplitude: [0.02, 0.02]
    dither_frequency: [60.0, 82.2]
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
    highpass_frequency: 12.0
    lowpass_frequency: 2.0
controller:
  ros__parameters:
    gain: [0.004, 0.004]

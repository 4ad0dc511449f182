# ABS wheel, wet road (paper VI-C): quarter car m 400 kg, R 0.3 m, I 1.7 kg m^2, B 0.01;
# sigma 0.1 m/s^2 on the measured dv/dt (all from the paper). The ES parameter is the slip
# reference of the slip controller; y is the friction coefficient estimated from noisy dv/dt.
# Paper silent, chosen: wet asphalt mu_max 0.80 at lambda* 0.131 (Burckhardt's wet-asphalt
# curve), v0 30 m/s, v_stop 1 m/s, initial slip reference 0.05, slip-controller rate 50 1/s.
# Paper's k = -0.01 and beta 0.95 belong to its literal scheme (config/paper/abs_rls.yaml;
# the negative sign comes from its traction-sign slip convention).
# The default design (scalar_rls.yaml) with four ABS-specific choices:
# - dither 0.005: the wheel slip must stay within +-5 % of lambda* (+-0.0066), so the dither
#   on the slip reference must be smaller than that band.
# - gain 20 1/s: the stop lasts under 4 s, the slip must reach lambda* in about 1 s.
# - dither 7 rad/s, trust_radius 2 (defaults 30 rad/s, 4): the wheel's slip loop (50 1/s)
#   lags a faster dither, and larger Newton steps make the slip estimate leave the band
#   again (the alternatives measured: docs/paper_reproduction.md).
# - forgetting 0.2 1/s (default 0.05): the whole stop lasts under 4 s, so the long memory
#   at rest that the default buys for the static maps is never reached.
# Measured (20 seeds, benchmarks/monte_carlo.py --seeds 20): distance_ratio median 1.034,
# worst 1.036; slip estimate within +-5 % of lambda* after 1.13 s (worst 3.76 s; the tuned
# classical: 0.51 s).
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.05]
    dither_amplitude: [0.005]
    dither_frequency: [7.0]
rlses_run:
  ros__parameters:
    plant: abs_wheel_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    road: wet
    v0: 30.0
    v_stop: 1.0
    noise_sigma: 0.1
    seed: 1
    duration: 10.0
estimator:
  ros__parameters:
    model: quadratic
    output: newton
    forgetting: 0.2
    distance_forgetting: 0.3
    initial_covariance: 1000000.0
    trust_radius: 2.0
controller:
  ros__parameters:
    gain: 20.0

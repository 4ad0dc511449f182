# ABS wheel, wet road (paper VI-C): quarter car m 400 kg, R 0.3 m, I 1.7 kg m^2, B 0.01;
# sigma 0.1 m/s^2 on the measured dv/dt (all from the paper). The ES parameter is the slip
# reference of the slip controller; y is the friction coefficient estimated from noisy dv/dt.
# Paper silent, chosen: wet asphalt mu_max 0.80 at lambda* 0.131 (Burckhardt's wet-asphalt
# curve), v0 30 m/s, v_stop 1 m/s, initial slip reference 0.05, slip-controller rate 50 1/s.
# Paper's k = -0.01 and beta 0.95 belong to its literal scheme (config/paper/abs_rls.yaml;
# the negative sign comes from its traction-sign slip convention).
# The default design (scalar_rls.yaml) with the ABS-specific choices (one set for every road):
# - dither 0.005: the wheel slip must stay within +-5 % of lambda* (+-0.0066), so the dither
#   on the slip reference must be smaller than that band.
# - gain 20 1/s: the stop lasts under 4 s, the slip must reach lambda* in about 1 s.
# - dither 7 rad/s, trust_radius 2 (defaults 30 rad/s, 4): the wheel's slip loop (50 1/s)
#   lags a faster dither; trust radius 4 stops shorter on dry and wet but lets the slip
#   estimate leave its band again (docs/paper_reproduction.md).
# - forgetting 0.2 1/s (default 0.05): the whole stop lasts under 4 s.
# - gradient_prior 25, curvature_prior 6.25e-4 (dither units): the priors the design had in
#   theta units (P0 = 1e6) at this dither amplitude; level_memory 1 s and short_forgetting
#   1 1/s: about a dither period (0.9 s), or the level absorbs the dither signal.
#   rate_memory 0 (default 0.3 s): no rate of the level here, as in the dynamic study; at
#   1.5 x level_memory it had no drift to follow and changed no road of tracking.py --set
#   tuning --seeds 10 (every ABS row as with 0).
# - jump_restart false (the default): a restart at a level jump (a road change moves the whole
#   map) shortens the road-change stops but lets the slip estimate re-enter its band within
#   1 s in fewer seeds (docs/paper_reproduction.md, "Tracking"); trust radius 16 with
#   input_lags [0.02] stops shorter on every road but doubles the slip estimate's settle time.
#   The dry road's 1.03 is out of reach from theta0 0.05: benchmarks/abs_oracle.py.
# start_significance 0: the start-up rule of the static maps is off here: a stop starts
# far from lambda* and the rule cost the roads (tracking.py, 10 seeds: snow 1.0091 ->
# 1.0202, snow -> wet within 1 s in 5 -> 1 of 10).
# Measured: docs/paper_reproduction.md.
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
    model: tracking
    forgetting: 0.2
    distance_forgetting: 0.3
    trust_radius: 2.0
    gradient_prior: 25.0
    curvature_prior: 0.000625
    level_memory: 1.0
    rate_memory: 0.0
    short_forgetting: 1.0
    start_significance: 0.0
controller:
  ros__parameters:
    gain: 20.0

# Dynamic plant (section II-B / IV-B): the scalar map of VI-A behind a first-order lag,
# x' = (u - x)/tau, tau = 0.1 s, y = h(x). The paper gives no dynamic example; this one
# keeps the VI-A map, theta0 and noise so the two studies compare.
# The default design of scalar_rls.yaml, with what the lag forces (one set for every
# dynamic plant):
# - input_lags [0.1]: the estimator regresses y on theta seen through 1/(tau s + 1), the
#   designer's estimate of the plant's time constant. A bank of lag models chosen by their
#   prediction error (input_lags [0, 0.03, 0.1, 0.3, 1]) was measured and does not pick the
#   right lag (the one-step prediction hardly depends on it at this dither): see
#   docs/paper_reproduction.md, "Tracking".
# - dither 3 rad/s (phase lag 17 deg through tau 0.1 s) instead of 30 rad/s (72 deg), and
#   with it level_memory 2 s and short_forgetting 0.5 1/s: the level and the short twin must
#   remember about a dither period (2.1 s), or the level absorbs the dither signal.
#   rate_memory 0 (default 0.3 s): no rate of the level here; at 1.5 x level_memory it had
#   no drift to follow and cost (tracking.py --set tuning --seeds 10: lag_tau_1's limit
#   cycle 0.085 -> 0.115 a, lag_tau_0.3's 0.34 -> 0.45 a).
# - trust_radius 2 dither amplitudes (default 4): the larger steps drive the lag into a
#   limit cycle around the optimum.
# Not met with these (or any) settings of this step law: settle <= 5 s for every tau in
#   [0.02, 1] s not told. The step is taken from the lagged centre, so the error decays at
#   most at 1/(2 tau) whatever the gain: tau >= 0.65 s cannot settle in 5 s even when told
#   tau (the bound and the oracle runs: docs/paper_reproduction.md, "Tracking"). Nor with
#   an online lag estimate: told 0.07 instead of 0.1 it never settles (the approach's
#   data misplaced by the lag error bias the model's optimum for its long memory), and the
#   dither's phase gives the lag that exactly only while theta_hat rests at the start
#   (benchmarks/lag_bound.py); a phase-selected bank and a residual-gradient step were
#   measured and not kept (same section). A curvature local along the path with the lag
#   chosen from the approach (benchmarks/local_curvature.py --design, a prototype outside
#   the core) reaches tau 0.02 and comes near tau 0.3, but costs this study's worst case and
#   a held-out case: not shipped (same section, "a curvature from the approach").
# start_significance 0: the start-up rule of the static maps (no kick at theta*) is off here: at
# this slow dither it slowed the lag cases (tracking.py, 10 seeds: tau 0.1 1.08 -> 1.19 s,
# worst 2.65 -> 16.2 s; tau 1 limit cycle worst 0.12 -> 24.6 a).
# Measured: docs/paper_reproduction.md.
/**:
  ros__parameters:
    sample_time: 0.01
    theta0: [0.01]
    dither_amplitude: [0.02]
    dither_frequency: [3.0]
rlses_run:
  ros__parameters:
    plant: dynamic_plant
    estimator: rls_estimator
plant:
  ros__parameters:
    map: paper_scalar
    tau: 0.1
    noise_sigma: 0.05
    seed: 1
    duration: 20.0
estimator:
  ros__parameters:
    model: tracking
    forgetting: 0.05
    distance_forgetting: 0.3
    trust_radius: 2.0
    input_lags: [0.1]
    level_memory: 2.0
    rate_memory: 0.0
    short_forgetting: 0.5
    start_significance: 0.0
controller:
  ros__parameters:
    gain: 10.0
